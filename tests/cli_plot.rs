//! `grainflow plot stats`: a run's stats.csv drawn as a PNG of the asked size, and bad
//! input (an unknown column, a field that is not a number) refused with the file, the line
//! and what is wrong.

mod common;
use common::grainflow;

/// Width and height of a PNG, from its IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let be = |k: usize| u32::from_be_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    (be(16), be(20))
}

#[test]
fn plot_stats_draws_a_runs_columns_and_names_bad_input() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/two_sphere_impact.toml"
    );
    let out = grainflow(&["run", scene, "--out", "run", "--quiet"], dir.path());
    common::check(&out, "grainflow run");
    let out = grainflow(
        &[
            "plot",
            "stats",
            "run/stats.csv",
            "--y",
            "ke_translational,contacts",
            "--size",
            "640x400",
            "-o",
            "ke.png",
        ],
        dir.path(),
    );
    common::check(&out, "grainflow plot stats");
    let png = std::fs::read(dir.path().join("ke.png")).expect("the chart");
    assert_eq!(png_size(&png), (640, 400));

    std::fs::write(dir.path().join("bad.csv"), "time,ke\n0,1\n0.1,oops\n").expect("write");
    let cases: [(&[&str], &str); 3] = [
        (
            &["plot", "stats", "run/stats.csv", "--y", "bin_mass"],
            "run/stats.csv: no column \"bin_mass\"; it has step, time, particles",
        ),
        (
            &["plot", "stats", "bad.csv", "--y", "ke"],
            "bad.csv:3: ke = \"oops\" is not a number",
        ),
        (
            &["plot", "stats", "missing.csv"],
            "missing.csv: cannot read it",
        ),
    ];
    for (args, want) in cases {
        let out = grainflow(args, dir.path());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(want), "{args:?}: {want:?} not in {err}");
    }
}

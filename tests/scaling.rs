//! `grainflow scaling`: every configuration runs, the final states are compared bit for
//! bit, and the table, `scaling.csv` and both charts are written; bad counts are refused.

mod common;
use common::{grainflow, pour_scene};

/// A temporary directory holding the pour scene, and the scene's path.
fn pour_in_temp_dir() -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = dir.path().join("pour.toml");
    std::fs::write(&scene, pour_scene("hooke", "none")).expect("write the scene");
    let scene = scene.to_string_lossy().into_owned();
    (dir, scene)
}

#[test]
fn scaling_runs_threads_and_workers_and_writes_the_table_and_charts() {
    let (dir, scene) = pour_in_temp_dir();
    let args = [
        "scaling",
        &scene,
        "--threads",
        "2,1",
        "--workers",
        "2",
        "--steps",
        "200",
        "--out",
        "sc",
    ];
    let out = grainflow(&args, dir.path());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("final states: identical in all 3 configurations"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(dir.path().join("sc/scaling.csv")).expect("csv");
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // Sorted: in-process 1 and 2 threads, then 2 workers; speed-ups relative to the first.
    let modes: Vec<(&str, &str)> = rows.iter().map(|r| (r[0], r[1])).collect();
    assert_eq!(
        modes,
        [("threads", "1"), ("threads", "2"), ("workers", "2")]
    );
    for r in &rows {
        let rate: f64 = r[3].parse().expect("rate");
        let speedup: f64 = r[4].parse().expect("speed-up");
        assert!(rate > 0.0 && speedup > 0.0, "{r:?}");
    }
    assert_eq!(rows[0][4], "1", "the first configuration is the reference");
    for chart in ["scaling.png", "scaling.svg"] {
        let len = std::fs::metadata(dir.path().join("sc").join(chart)).map_or(0, |m| m.len());
        assert!(len > 1000, "{chart}: {len} bytes");
    }
    let svg = std::fs::read_to_string(dir.path().join("sc/scaling.svg")).expect("svg");
    assert!(svg.contains("workers (1 thread each)") && svg.contains("ideal"));
}

#[test]
fn scaling_refuses_bad_counts() {
    let (dir, scene) = pour_in_temp_dir();
    for (extra, want) in [
        (&["--threads", "0", "--workers", "0"][..], "nothing to run"),
        (&["--threads", "5000"][..], "--threads 5000"),
        (&["--repeat", "0"][..], "--repeat 0"),
        (&["--threads", "x"][..], "--threads"),
    ] {
        let mut args = vec!["scaling", scene.as_str()];
        args.extend_from_slice(extra);
        let out = grainflow(&args, dir.path());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(want), "{extra:?}: {stderr}");
    }
}

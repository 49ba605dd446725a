//! Bad input through the command line: every malformed scene of `tests/bad_scenes/`
//! (each `NAME.toml` with the substring its message must contain in `NAME.expect`), a
//! missing file, a directory, bad `--set` overrides and bad flags. Each must make
//! `grainflow check` and `grainflow run` exit with code 2 and a message naming the file and
//! saying what is wrong — never a panic, never a zero exit status.

mod common;
use common::grainflow;

use std::path::{Path, PathBuf};

fn bad_scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes")
}

/// Checks one failing invocation; returns a description of what is wrong, if anything.
fn failure(args: &[&str], cwd: &Path, wants: &[&str]) -> Option<String> {
    let out = grainflow(args, cwd);
    let err = String::from_utf8_lossy(&out.stderr);
    let mut problems = Vec::new();
    if out.status.code() != Some(2) {
        problems.push(format!("exit status {:?}, not 2", out.status.code()));
    }
    if err.contains("panicked") {
        problems.push("panicked".to_string());
    }
    for want in wants {
        if !err.contains(want) {
            problems.push(format!("no {want:?} in the message"));
        }
    }
    (!problems.is_empty()).then(|| format!("{args:?}: {}\n    stderr: {err}", problems.join(", ")))
}

fn assert_fails(args: &[&str], cwd: &Path, wants: &[&str]) {
    if let Some(f) = failure(args, cwd, wants) {
        panic!("{f}");
    }
}

const GOOD: &str = "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.004, 0.004, 0.004]\n\n\
    [materials.glass]\ndensity = 2500.0\n\n\
    [[walls]]\ntype = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.004, 0.004, 0.004]\n\n\
    [[particles]]\ntype = \"lattice\"\nradius = 0.0005\nmin = [0.0, 0.0, 0.0]\n\
    count = [2, 2, 2]\n\n[time]\ndt_fraction = 0.1\nsteps = 10\n";

/// A temporary directory holding the valid scene `good.toml`.
fn good_scene() -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("good.toml");
    std::fs::write(&path, GOOD).expect("write scene");
    let path = path.to_str().expect("utf-8 path").to_string();
    (dir, path)
}

/// Control: the valid scene passes `check` (exit 0, "ok") and `run --no-output`.
#[test]
fn good_scene_is_accepted() {
    let (dir, path) = good_scene();
    let out = grainflow(&["check", &path], dir.path());
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("ok"));
    let out = grainflow(&["run", &path, "--no-output", "--quiet"], dir.path());
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!dir.path().join("out").exists(), "--no-output wrote output");
}

/// `check` says when a wall is removed, and when that is after the run's end.
#[test]
fn check_lists_the_walls_removed_and_when() {
    let (dir, path) = good_scene();
    let walls = |until: f64| {
        let set = format!("walls.0.until={until}");
        let out = grainflow(&["check", &path, "--set", &set], dir.path());
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert_eq!(out.status.code(), Some(0), "{stdout}");
        stdout
            .lines()
            .find(|l| l.starts_with("walls"))
            .unwrap_or_default()
            .to_string()
    };
    // The good scene runs 10 steps of well under a millisecond.
    assert_eq!(walls(1e-6), "walls      1; 'wall0' removed at 0.000001 s");
    assert_eq!(
        walls(5.0),
        "walls      1; 'wall0' removed at 5 s (after the run's end: never in this run)"
    );
}

/// Every scene of `tests/bad_scenes/`, through `check` and through `run`.
#[test]
fn every_bad_scene_is_refused_by_check_and_run() {
    let cwd = tempfile::tempdir().expect("temporary directory");
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(bad_scenes())
        .expect("tests/bad_scenes exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 20, "only {} bad scenes", scenes.len());
    let mut failures = Vec::new();
    for path in &scenes {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .expect("utf-8 file name");
        let expect = std::fs::read_to_string(path.with_extension("expect"))
            .unwrap_or_else(|_| panic!("{name} has no .expect sidecar"));
        let expect = expect.trim_end_matches(['\n', '\r']);
        let file = path.to_str().expect("utf-8 path");
        let wants = [name, expect];
        failures.extend(failure(&["check", file], cwd.path(), &wants));
        failures.extend(failure(
            &["run", file, "--no-output", "--quiet"],
            cwd.path(),
            &wants,
        ));
    }
    assert!(
        !cwd.path().join("out").exists(),
        "a refused run wrote output"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn missing_file_is_a_read_error() {
    let cwd = tempfile::tempdir().expect("temporary directory");
    let path = cwd.path().join("does_not_exist.toml");
    let path = path.to_str().expect("utf-8 path");
    let wants = [
        "does_not_exist.toml",
        "cannot read the scene file",
        "no such file",
    ];
    assert_fails(&["check", path], cwd.path(), &wants);
    assert_fails(&["run", path, "--no-output", "--quiet"], cwd.path(), &wants);
}

#[test]
fn directory_is_a_read_error() {
    let cwd = tempfile::tempdir().expect("temporary directory");
    let sub = cwd.path().join("scene_dir.toml");
    std::fs::create_dir(&sub).expect("create directory");
    let sub = sub.to_str().expect("utf-8 path");
    let wants = ["scene_dir.toml", "cannot read the scene file"];
    assert_fails(&["check", sub], cwd.path(), &wants);
    assert_fails(&["run", sub, "--no-output", "--quiet"], cwd.path(), &wants);
}

/// `--set` with an unknown key, a value out of range, a value of the wrong type, an index
/// that does not exist and no `=` at all.
#[test]
fn bad_overrides_are_refused() {
    let (dir, path) = good_scene();
    let cases: [(&str, &[&str]); 6] = [
        (
            "time.stpes=10",
            &["unknown key time.stpes", "did you mean time.steps"],
        ),
        (
            "materials.glass.restitution=1.3",
            &["restitution = 1.3", "must be in (0, 1]"],
        ),
        (
            "materials.glass.density=heavy",
            &["materials.glass.density", "heavy"],
        ),
        (
            "walls.3.material=glass",
            &["--set walls.3.material=glass", "index 3"],
        ),
        ("run", &["--set run", "expected key=value"]),
        ("contact.normal=hertzz", &["contact.normal", "hertzz"]),
    ];
    let mut failures = Vec::new();
    for (arg, wants) in cases {
        let mut all = vec!["good.toml"];
        all.extend_from_slice(wants);
        failures.extend(failure(&["check", &path, "--set", arg], dir.path(), &all));
        failures.extend(failure(
            &["run", &path, "--set", arg, "--no-output", "--quiet"],
            dir.path(),
            &all,
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Flags clap cannot parse: exit code 2 with clap's message naming the flag and the value.
#[test]
fn bad_flags_are_refused() {
    let (dir, path) = good_scene();
    // "-1" looks like a flag to clap, which then reports it as an unexpected argument.
    for (threads, want) in [
        ("garbage", "--threads"),
        ("1.5", "--threads"),
        ("", "--threads"),
        ("-1", "'-1'"),
    ] {
        assert_fails(
            &["run", &path, "--no-output", "--quiet", "--threads", threads],
            dir.path(),
            &[want],
        );
        assert_fails(&["check", &path, "--threads", threads], dir.path(), &[want]);
    }
    assert_fails(
        &["run", &path, "--threads", "garbage"],
        dir.path(),
        &["garbage"],
    );
    assert_fails(&["check"], dir.path(), &["SCENE"]);
    assert_fails(
        &["check", &path, "--no-such-flag"],
        dir.path(),
        &["--no-such-flag"],
    );
    assert_fails(&["frobnicate", &path], dir.path(), &["frobnicate"]);
    assert_fails(
        &["check", &path, "--log-level", "no_such_level=?"],
        dir.path(),
        &["--log-level"],
    );
}

/// A cluster coordinator's recovery flags out of range: refused before anything listens,
/// naming the flag and the allowed range.
#[test]
fn bad_recovery_flags_are_refused() {
    let (dir, path) = good_scene();
    let coordinator = |extra: &[&str]| {
        let mut args = vec!["coordinator", &path, "--listen", "127.0.0.1:0"];
        args.extend_from_slice(&["--workers", "2", "--max-recoveries", "1"]);
        args.extend_from_slice(extra);
        args.into_iter().map(String::from).collect::<Vec<_>>()
    };
    for (extra, want) in [
        (
            &["--min-workers", "3"][..],
            "--min-workers 3: expected 1 to --workers (2)",
        ),
        (
            &["--min-workers", "0"][..],
            "--min-workers 0: expected 1 to --workers (2)",
        ),
        (&["--regroup-timeout", "0"][..], "--regroup-timeout 0"),
        (&["--regroup-timeout", "inf"][..], "--regroup-timeout inf"),
    ] {
        let args = coordinator(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_fails(&args, dir.path(), &[want]);
    }
}

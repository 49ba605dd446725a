//! The command-line side of checkpoint tests: the scene, running `grainflow run` and
//! comparing output directories, for `tests/checkpoint.rs` and `tests/extend_run.rs`.
#![allow(dead_code)]

use std::path::Path;

use crate::common::{grainflow, pour_scene};

/// The pour scene (hand-offs between blocks, friction and rolling histories) run long
/// enough to be killed mid-way, with a checkpoint every 1000 of its 20 000 steps.
pub fn scene(dir: &Path) -> String {
    let text = pour_scene("hertz", "constant")
        .replace("steps = 3000", "steps = 20000")
        .replace(
            "[run]\nseed = 11",
            "[run]\nseed = 11\nblocks = [2, 2, 1]\n\n[output]\nvtk_every = 2500\nstats_every = 100\ncheckpoint_every = 1000",
        );
    assert!(
        text.contains("checkpoint_every"),
        "the scene was not rewritten"
    );
    // A drain in the middle of the floor, across the four blocks, and an inlet at the top:
    // what they removed and added, and the inlet's next batches, must survive checkpoints,
    // kills, recoveries and extensions too.
    let text = text
        + "\n[[sinks]]\nname = \"drain\"\nmin = [0.003, 0.003, -0.001]\nmax = [0.009, 0.009, 0.0006]\n"
        + "\n[[inlets]]\nname = \"feed\"\nmin = [0.0, 0.0, 0.013]\nmax = [0.012, 0.012, 0.016]\n"
        + "radius = 0.0005\ncount = 12\nevery = 0.01\nvelocity = [0.0, 0.0, -0.1]\n";
    let path = dir.join("pour.toml");
    std::fs::write(&path, text).expect("write the scene");
    path.to_string_lossy().into_owned()
}

/// `grainflow run SCENE -q --out OUT` with `extra` arguments.
pub fn run_args<'a>(scene: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["run", scene, "-q", "--out", out];
    args.extend_from_slice(extra);
    args
}

pub fn run_ok(args: &[&str], cwd: &Path) -> String {
    let out = grainflow(args, cwd);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{args:?} failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

pub fn run_err(args: &[&str], cwd: &Path) -> String {
    let out = grainflow(args, cwd);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    stderr
}

/// Every file of `dir` and `dir/frames` but the checkpoint, as (name, bytes), sorted.
pub fn output_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = Vec::new();
    for sub in [dir.to_path_buf(), dir.join("frames")] {
        for entry in std::fs::read_dir(&sub).expect("list the output") {
            let path = entry.expect("entry").path();
            let name = path
                .strip_prefix(dir)
                .expect("inside")
                .display()
                .to_string();
            if path.is_file() && !name.ends_with(".gfc") {
                files.push((name, std::fs::read(&path).expect("read")));
            }
        }
    }
    files.sort();
    files
}

/// Asserts that the output directories `want` and `got` hold the same files, byte for
/// byte, the checkpoint aside: a finished run of fixed steps with checkpoints (`got`)
/// keeps that of its last step, an adaptive one removes its own.
pub fn assert_same_output(cwd: &Path, scene: &str, want: &str, got: &str) {
    let (a, b) = (output_files(&cwd.join(want)), output_files(&cwd.join(got)));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "the same files in {got}");
    assert!(a.iter().any(|(n, _)| n == "final_state.csv"));
    assert!(a.iter().any(|(n, _)| n.ends_with(".vtp")));
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(x == y, "{name} differs between {want} and {got}");
    }
    let adaptive = std::fs::read_to_string(cwd.join(scene))
        .expect("read the scene")
        .contains("\"adaptive\"");
    let kept = cwd.join(got).join("checkpoint.gfc").exists();
    assert_eq!(
        kept, !adaptive,
        "{got}: checkpoint kept {kept}, adaptive {adaptive}"
    );
}

/// Copies the output directory `from` (its files and `frames/`) to `to`.
pub fn copy_output(from: &Path, to: &Path) {
    for sub in ["", "frames"] {
        std::fs::create_dir_all(to.join(sub)).expect("create the copy");
        for entry in std::fs::read_dir(from.join(sub)).expect("list") {
            let path = entry.expect("entry").path();
            if path.is_file() {
                let name = path.file_name().expect("a name");
                std::fs::copy(&path, to.join(sub).join(name)).expect("copy");
            }
        }
    }
}

//! Extending a finished run through the command line: a run with checkpoints keeps the
//! one of its last step, and `--resume` with a larger `time.steps` continues it to the
//! files of a run that went straight to the new end, in-process and on workers.

mod checkpoint_cli;
mod common;
use checkpoint_cli::{
    assert_same_output, copy_output, output_files, run_args, run_err, run_ok, scene,
};

/// A finished run keeps the checkpoint of its last step, from which `--resume` with a
/// larger `time.steps` continues it, in-process or on workers, to the files of a run that
/// went straight to the new end: its statistics, series and final state, byte for byte
/// (the first run's last frame, at a step its VTK interval does not ask for, removed).
#[test]
fn a_finished_run_extended_ends_as_a_straight_run_to_the_new_end() {
    let tmp = tempfile::tempdir().expect("temporary directory");
    let cwd = tmp.path();
    let scene = scene(cwd);
    let steps = |n: &'static str| ["--set", n];
    let straight = [
        &steps("time.steps=6000")[..],
        &["--threads", "2", "--set", "output.checkpoint_every=0"],
    ]
    .concat();
    run_ok(&run_args(&scene, "straight", &straight), cwd);

    // 3500 steps: checkpoints at 1000, 2000, 3000 and the last step; a frame at 3500.
    let first = run_ok(&run_args(&scene, "first", &steps("time.steps=3500")), cwd);
    assert!(
        first.contains("the last at step 3500") && first.contains("kept"),
        "{first}"
    );
    let last_frame = cwd.join("first/frames/step000003500_block00000.vtp");
    assert!(last_frame.exists(), "no last frame");
    copy_output(&cwd.join("first"), &cwd.join("on_workers"));

    // Continues the run in `dir` to 6000 steps with `how`, from the checkpoint of `from`.
    let extend = |dir: &str, how: &str, from: u64| {
        let longer = ["--set", "time.steps=6000", "--resume", how, "2"];
        let summary = run_ok(&run_args(&scene, dir, &longer), cwd);
        let resumed = format!("resumed from the checkpoint of step {from}");
        assert!(summary.contains(&resumed), "{summary}");
        assert_same_output(cwd, &scene, "straight", dir);
    };
    extend("first", "--threads", 3500);
    assert!(!last_frame.exists(), "the first run's last frame lingers");
    extend("on_workers", "--workers", 3500);
    // Resumed at its own end: a run of the last step alone, which keeps the checkpoint.
    extend("on_workers", "--workers", 6000);

    // Not back before the checkpoint; a fresh run may replace a finished run's.
    let shorter = [&steps("time.steps=5000")[..], &["--resume"]].concat();
    let refused = run_err(&run_args(&scene, "first", &shorter), cwd);
    assert!(refused.contains("past this run's end"), "{refused}");
    let fresh = run_ok(&run_args(&scene, "first", &steps("time.steps=2000")), cwd);
    assert!(fresh.contains("the last at step 2000"), "{fresh}");
    assert!(!fresh.contains("resumed"), "{fresh}");
    // Its directory holds its own pieces alone (the extended run's of 2500–6000 are gone).
    let pieces: Vec<String> = output_files(&cwd.join("first"))
        .into_iter()
        .map(|(name, _)| name)
        .filter(|name| name.ends_with(".vtp"))
        .collect();
    assert!(!pieces.is_empty());
    assert!(
        pieces.iter().all(|n| n.as_str() < "frames/step000002001"),
        "{pieces:?}"
    );

    // Output intervals left to their defaults follow time.steps: the continued run keeps
    // the first run's (VTK every 3000 / 50 = 60 steps, statistics every 30).
    let text = std::fs::read_to_string(&scene).expect("read the scene");
    let defaults = cwd.join("defaults.toml");
    let text: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with("vtk_every") && !l.starts_with("stats_every"))
        .collect();
    std::fs::write(&defaults, text.join("\n")).expect("write the scene");
    let defaults = defaults.to_string_lossy().into_owned();
    run_ok(
        &run_args(&defaults, "defaults", &steps("time.steps=3000")),
        cwd,
    );
    let longer = [&steps("time.steps=6000")[..], &["--resume"]].concat();
    run_ok(&run_args(&defaults, "defaults", &longer), cwd);
    let explicit = [
        "--set",
        "time.steps=6000",
        "--set",
        "output.vtk_every=60",
        "--set",
        "output.stats_every=30",
        "--set",
        "output.checkpoint_every=0",
    ];
    run_ok(&run_args(&defaults, "explicit", &explicit), cwd);
    let a = output_files(&cwd.join("defaults"));
    let b = output_files(&cwd.join("explicit"));
    assert_eq!(a.len(), b.len(), "the same files");
    assert!(
        a == b,
        "a run continued with default intervals keeps its first run's"
    );
}

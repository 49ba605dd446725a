//! Time-step stability: a scene whose step is 3 × the critical step is refused by the plan
//! (`grainflow::sim::plan`) and by `grainflow check`, naming the critical step; forced
//! with `--set time.force=true`, `grainflow run` stops within a few steps with the
//! divergence error (step and particle id) instead of running on with garbage; and the same
//! scene at half the critical step runs to the end.
//!
//! The scene: 4 × 4 × 4 touching glass spheres (r = 0.5 mm, ρ = 2500 kg/m³) on the floor of
//! a box under gravity, Hooke kn = 2000 N/m, e = 1, μ = 0 (no damping, no tangential
//! spring), so the critical step is the velocity-Verlet limit 2/ω0 of the lightest pair:
//! 2 sqrt(m*/kn) with m* = m/2, i.e. sqrt(2 m/kn) = 3.618e-5 s.

mod common;
use common::grainflow;

use std::path::{Path, PathBuf};
use std::process::Output;

use grainflow::scene;
use grainflow::sim::{self, RunOptions, SimError};

const RADIUS: f64 = 0.0005;
const DENSITY: f64 = 2500.0;
const KN: f64 = 2000.0;

/// sqrt(2 m / kn) (s), the analytic critical step of the scene.
fn critical_step() -> f64 {
    let m = DENSITY * 4.0 / 3.0 * std::f64::consts::PI * RADIUS.powi(3);
    2.0 * (0.5 * m / KN).sqrt()
}

fn scene_text(dt: f64, steps: u64) -> String {
    format!(
        "[domain]\nmin = [0.0, 0.0, 0.0]\nmax = [0.004, 0.004, 0.008]\n\n\
         [materials.glass]\ndensity = {DENSITY:?}\nkn = {KN:?}\nrestitution = 1.0\n\
         friction = 0.0\n\n\
         [[walls]]\ntype = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.004, 0.004, 0.008]\n\n\
         [[particles]]\ntype = \"lattice\"\nradius = {RADIUS:?}\nmin = [0.0, 0.0, 0.0]\n\
         count = [4, 4, 4]\n\n\
         [time]\ndt = {dt:?}\nsteps = {steps}\n\n[output]\nvtk_every = 0\n"
    )
}

/// Writes the scene at `dt` into a fresh temporary directory.
fn write_scene(dt: f64, steps: u64) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let path = dir.path().join("stability.toml");
    std::fs::write(&path, scene_text(dt, steps)).expect("write scene");
    (dir, path)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The number that follows `key` in `text` (`"at step 12: …"` → 12).
fn number_after(text: &str, key: &str) -> Option<u64> {
    let rest = &text[text.find(key)? + key.len()..];
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().ok()
}

/// (c) The plan refuses the step and reports the critical step, which matches
/// sqrt(2 m/kn) to rounding (1e-12 relative); forced, it plans the requested step.
#[test]
fn plan_refuses_a_step_three_times_critical() {
    let want = critical_step();
    let text = scene_text(3.0 * want, 100);
    let path = Path::new("stability.toml");
    let scene = scene::parse_str(&text, path, &[]).expect("valid scene");
    match sim::plan(&scene, 1) {
        Err(SimError::TimeStepTooLarge {
            dt,
            critical,
            reason,
        }) => {
            assert_eq!(dt, 3.0 * want);
            let err = (critical - want).abs() / want;
            eprintln!("critical step {critical:e} s vs sqrt(2 m/kn) = {want:e} s: {err:.2e}");
            assert!(err < 1e-12, "critical step {critical} vs {want}");
            assert!(
                reason.contains("hooke"),
                "reason does not name the law: {reason}"
            );
        }
        other => panic!("expected TimeStepTooLarge, got {other:?}"),
    }
    let forced =
        scene::parse_str(&text, path, &["time.force=true".to_string()]).expect("valid scene");
    let plan = sim::plan(&forced, 1).expect("a forced scene is planned");
    assert_eq!(plan.dt, 3.0 * want);
    assert!((plan.critical.dt - want).abs() < 1e-12 * want);
}

/// (a) `grainflow check` exits with code 2, without panicking, and its message names the
/// file and contains the critical step as the plan computed it (4 significant digits).
#[test]
fn check_refuses_a_step_three_times_critical() {
    let critical = critical_step();
    let (dir, path) = write_scene(3.0 * critical, 100);
    let path_str = path.to_str().expect("utf-8 path");
    let out = grainflow(&["check", path_str], dir.path());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("stability.toml"), "file not named: {err}");
    assert!(err.contains("exceeds the critical step"), "{err}");
    let shown = format!("{critical:.4e}");
    assert!(err.contains(&shown), "critical step {shown} not in: {err}");
    assert!(
        err.contains(&format!("{:.4e}", 3.0 * critical)),
        "dt not in: {err}"
    );
    assert!(err.contains("time.force"), "no hint how to override: {err}");
}

/// (b) Forced to run at 3 × the critical step for 100 000 steps, the run stops with the
/// divergence error: exit code 2, "diverged at step N: particle K" with N < 1000 (the
/// bottom layer's floor contacts grow by a factor ≈ (ω dt)² − 2 = 34 per step, so the
/// overlap passes 25 % of the radius within a handful of steps) and K a real id (< 64).
#[test]
fn forced_run_stops_with_divergence_error() {
    let (dir, path) = write_scene(3.0 * critical_step(), 100_000);
    let path_str = path.to_str().expect("utf-8 path");
    let out = grainflow(
        &[
            "run",
            path_str,
            "--set",
            "time.force=true",
            "--no-output",
            "--quiet",
            "--threads",
            "1",
        ],
        dir.path(),
    );
    let err = stderr(&out);
    eprintln!("{err}");
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("diverged"), "{err}");
    assert!(err.contains("stability.toml"), "file not named: {err}");
    let step = number_after(&err, "at step ").expect("a step number in the message");
    let particle = number_after(&err, "particle ").expect("a particle id in the message");
    assert!(step < 1000, "divergence detected only at step {step}");
    assert!(particle < 64, "particle {particle} does not exist");
    assert!(
        !dir.path().join("out").exists(),
        "--no-output wrote an output directory"
    );
}

/// Control for (b): at half the critical step the same scene settles for 2000 steps
/// without a divergence error, and its kinetic energy stays below the initial potential
/// energy budget (energy can only be exchanged, not created: e = 1, no friction).
#[test]
fn half_critical_step_runs_to_the_end() {
    let text = scene_text(0.5 * critical_step(), 2000);
    let scene = scene::parse_str(&text, Path::new("stability.toml"), &[]).expect("valid scene");
    let opts = RunOptions {
        threads: Some(1),
        progress: false,
        write_output: false,
        resume: None,
    };
    let s = sim::run(&scene, &opts).unwrap_or_else(|e| panic!("run failed: {e}"));
    let first = s.first_stats.expect("first stats");
    let last = s.last_stats.expect("last stats");
    let budget = first.kinetic() + first.totals.potential;
    let now = last.kinetic() + last.totals.potential;
    eprintln!("energy budget {budget:e} J, at the end KE + PE = {now:e} J");
    assert!(
        last.kinetic() < budget,
        "kinetic {:e} > budget {budget:e}",
        last.kinetic()
    );
    assert!(last.totals.max_overlap_ratio < 0.25);
}

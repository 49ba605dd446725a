//! Adaptive time steps (`time.dt = "adaptive"`): bitwise the same result whatever the blocks
//! and threads, fewer steps than the fixed critical-fraction step on the pour, and its
//! accuracy against the finest fixed-step run (reported, with `--nocapture`).

mod common;

use common::{first_difference, pour_scene};
use grainflow::scene;
use grainflow::sim::{self, RunOptions, RunSummary};
use grainflow::sweep::reference::rms_position_error;

/// Runs the determinism pour (600 Hertz–Mindlin spheres falling and settling) with `sets`.
fn run(sets: &[String], threads: usize) -> RunSummary {
    let path = std::path::Path::new("adaptive.toml");
    let text = pour_scene("hertz", "none");
    let scene = scene::parse_str(&text, path, sets).expect("scene");
    let opts = RunOptions {
        threads: Some(threads),
        progress: false,
        write_output: false,
        resume: None,
    };
    sim::run(&scene, &opts).unwrap_or_else(|e| panic!("run {sets:?}: {e}"))
}

fn sets(extra: &[&str]) -> Vec<String> {
    extra.iter().map(|s| s.to_string()).collect()
}

#[test]
fn adaptive_steps_give_the_same_bits_for_any_blocks_and_threads() {
    let base = ["time.dt=\"adaptive\"", "time.end=0.05"];
    let one = run(&sets(&[base[0], base[1], "run.blocks=[1,1,1]"]), 1);
    assert_eq!(one.particles, 600);
    // The step did adapt: the count differs from the fixed-fraction one.
    assert_ne!(
        one.steps, one.plan.steps,
        "the adaptive run kept the fixed step"
    );
    let last = one.last_stats.expect("the last step reports");
    assert!(
        (last.time - 0.05).abs() <= 1e-12,
        "the run ends at the end time, not at {}",
        last.time
    );
    for (blocks, threads) in [("[2,2,2]", 1), ("[2,2,2]", 2), ("[3,2,4]", 2)] {
        let b = format!("run.blocks={blocks}");
        let got = run(&sets(&[base[0], base[1], &b]), threads);
        assert!(
            got.handoffs > 100,
            "blocks {blocks}: only {} hand-offs, the test would prove little",
            got.handoffs
        );
        assert_eq!(got.steps, one.steps, "blocks {blocks}: step counts differ");
        let first = first_difference(&one.final_state, &got.final_state);
        assert!(
            first.is_none(),
            "blocks {blocks}, {threads} threads: particle {first:?} differs"
        );
    }
}

#[test]
fn adaptive_steps_are_fewer_than_fixed_fraction_steps_on_the_pour() {
    let end = "time.end=0.1";
    // The scene's fraction (0.15) for both; the reference at a quarter of it.
    let fixed = run(&sets(&[end]), 2);
    let adaptive = run(&sets(&[end, "time.dt=\"adaptive\""]), 2);
    let finest = run(&sets(&[end, "time.dt_fraction=0.0375"]), 2);
    let mean_radius = 0.0005;
    let potential = |s: &RunSummary| s.last_stats.as_ref().expect("stats").totals.potential;
    let kinetic = |s: &RunSummary| s.last_stats.as_ref().expect("stats").kinetic();
    let reference_potential = potential(&finest);
    for (name, s) in [("fixed 0.15", &fixed), ("adaptive 0.15", &adaptive)] {
        let rms = rms_position_error(&s.final_state, &finest.final_state, mean_radius)
            .expect("same particles");
        eprintln!(
            "{name}: {} steps, wall {:.2} s; against the fixed 0.0375 run ({} steps): final \
             potential energy {:+.3e} relative, kinetic {:.3e} J vs {:.3e} J, RMS position \
             difference {rms:.2} mean radii",
            s.steps,
            s.wall.as_secs_f64(),
            finest.steps,
            potential(s) / reference_potential - 1.0,
            kinetic(s),
            kinetic(&finest),
        );
    }
    assert!(
        adaptive.steps < fixed.steps,
        "adaptive {} steps, fixed {} steps",
        adaptive.steps,
        fixed.steps
    );
    // A settled pile either way: the packing height (potential energy) agrees with the
    // finest run to within 2 %, as the fixed step's does (the grains' exact places differ,
    // the pour is chaotic).
    for s in [&fixed, &adaptive] {
        let e = (potential(s) / reference_potential - 1.0).abs();
        assert!(e < 0.02, "potential energy off by {e:.3e}");
    }
}

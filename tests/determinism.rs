//! The determinism contract: the final state is bitwise identical whatever the number of
//! blocks and threads (and, in other test files, workers, placement and migrations).

mod common;

use common::{first_difference, pour_scene as scene_text};
use grainflow::output::FinalState;
use grainflow::scene;
use grainflow::sim::{self, RunOptions};

/// Every bit of a statistics row's sums (energies, counts, fastest particle, regions).
fn row_bits(s: &sim::RunSummary) -> Vec<u64> {
    let t = &s.last_stats.as_ref().expect("the last step reports").totals;
    let regions = t
        .regions
        .iter()
        .flat_map(|r| [r.count, r.mass.value().to_bits()]);
    let mut bits = vec![
        t.ke_translational.to_bits(),
        t.ke_rotational.to_bits(),
        t.potential.to_bits(),
        t.contacts,
        t.wall_contacts,
        t.max_overlap_ratio.to_bits(),
        t.fastest.0,
        t.fastest.1.to_bits(),
    ];
    bits.extend(regions);
    bits
}

fn run(text: &str, blocks: [u32; 3], threads: usize) -> (FinalState, u64, Vec<u64>) {
    let path = std::path::Path::new("determinism.toml");
    let sets = vec![format!(
        "run.blocks=[{},{},{}]",
        blocks[0], blocks[1], blocks[2]
    )];
    let scene = scene::parse_str(text, path, &sets).expect("scene");
    let opts = RunOptions {
        threads: Some(threads),
        ..RunOptions::default()
    };
    let s = sim::run(&scene, &opts).expect("run");
    let row = row_bits(&s);
    (s.final_state, s.handoffs, row)
}

fn assert_all_equal(text: &str) {
    let (reference, _, reference_row) = run(text, [1, 1, 1], 1);
    assert_eq!(reference.len(), 600);
    for (blocks, threads) in [
        ([2, 2, 2], 1),
        ([2, 2, 2], 2),
        ([3, 2, 4], 1),
        ([3, 2, 4], 2),
    ] {
        let (got, handoffs, row) = run(text, blocks, threads);
        // The statistics too: energies are summed exactly, not block by block.
        assert_eq!(
            row, reference_row,
            "blocks {blocks:?}, {threads} threads: the last statistics row differs"
        );
        assert!(
            handoffs > 100,
            "blocks {blocks:?}: only {handoffs} hand-offs, the test would prove little"
        );
        let first = first_difference(&reference, &got);
        assert!(
            first.is_none(),
            "blocks {blocks:?}, {threads} threads: particle {first:?} differs"
        );
    }
}

#[test]
fn hooke_with_friction_and_rolling_is_bitwise_independent_of_blocks_and_threads() {
    assert_all_equal(&scene_text("hooke", "epsd"));
}

#[test]
fn hertz_with_friction_and_constant_rolling_torque_is_bitwise_independent() {
    assert_all_equal(&scene_text("hertz", "constant"));
}

/// The baseline and AVX2 builds of the kernel (chosen at run time) give the same bits: the
/// binary is run twice, once forced to the baseline path, and the final states compared byte
/// for byte. (On a CPU without AVX2 both runs take the baseline path.)
#[test]
fn kernel_variants_give_identical_bits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("det.toml");
    std::fs::write(&scene, scene_text("hooke", "epsd")).expect("write scene");
    let run = |generic: bool, out: &str| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_grainflow"));
        cmd.arg("run")
            .arg(&scene)
            .args(["--quiet", "--threads", "2", "--out"])
            .arg(dir.path().join(out))
            .args(["--set", "time.steps=1500", "--set", "output.vtk_every=0"]);
        if generic {
            cmd.env("GRAINFLOW_KERNEL", "generic");
        } else {
            cmd.env_remove("GRAINFLOW_KERNEL");
        }
        let status = cmd.status().expect("run grainflow");
        assert!(status.success());
        std::fs::read(dir.path().join(out).join("final_state.csv")).expect("final state")
    };
    let generic = run(true, "generic");
    let dispatched = run(false, "dispatched");
    assert!(generic.len() > 1000);
    assert!(generic == dispatched, "kernel variants differ");
}

/// Blocks frozen mid-run with their pending halos, packed to bytes and resumed — what a
/// migration or a checkpoint does to them — continue bitwise as if nothing had happened,
/// including cuts right after the first step and right before the last.
#[test]
fn blocks_packed_and_resumed_mid_run_give_the_same_bits() {
    for (normal, rolling) in [("hooke", "epsd"), ("hertz", "constant")] {
        let text = scene_text(normal, rolling);
        let path = std::path::Path::new("determinism.toml");
        let sets = vec!["run.blocks=[3,2,4]".to_string()];
        let scene = scene::parse_str(&text, path, &sets).expect("scene");
        let opts = RunOptions {
            threads: Some(2),
            ..RunOptions::default()
        };
        let plain = sim::run(&scene, &opts).expect("plain run");
        let cuts = vec![1, 2, 777, 1500, 2999];
        let cut = sim::run_on(scene.clone(), &opts, sim::Executor::LocalSegments(cuts))
            .expect("segmented run");
        assert!(plain.handoffs > 100);
        assert_eq!(plain.handoffs, cut.handoffs, "{normal}: hand-offs differ");
        assert_eq!(plain.rebuilds, cut.rebuilds, "{normal}: rebuilds differ");
        let first = first_difference(&plain.final_state, &cut.final_state);
        assert!(
            first.is_none(),
            "{normal}: particle {first:?} differs after packing and resuming"
        );
    }
}

//! Distributed runs give the local executor's bits for any number of workers, threads and
//! placement; the reducer contract holds; statistics add up.

mod dist_common;

use dist_common::{
    assert_same_as_local, bits, grid, local_reference, reports_at, run_cluster, CellFault, Rng,
    Setup,
};
use grainflow_runtime::ActorId;

const W: usize = 7;
const H: usize = 5;
const STEPS: u64 = 40;

/// Placement of the `W × H` cells (ascending ids) by worker of each cell's row-major index.
fn placement(f: impl FnMut(usize) -> u32) -> Vec<u32> {
    (0..W * H).map(f).collect()
}

#[test]
fn one_worker_matches_local() {
    let ran = assert_same_as_local(
        W,
        H,
        Setup::new(1, 2, vec![0; W * H], STEPS),
        STEPS,
        "1 worker",
    );
    let stats = &ran.outcome.as_ref().expect("ok").stats;
    assert_eq!(stats.workers.len(), 1);
    assert!(
        stats.halo_bytes.iter().all(|&b| b == 0),
        "no halo traffic with one worker"
    );
}

#[test]
fn two_workers_uneven_placement_match_local() {
    // 7 actors (the first row) on worker 0, 28 on worker 1.
    let setup = Setup::new(2, 1, placement(|k| u32::from(k >= W)), STEPS);
    let ran = assert_same_as_local(W, H, setup, STEPS, "2 workers, 7 + 28");
    let stats = &ran.outcome.as_ref().expect("ok").stats;
    assert_eq!(stats.steps, STEPS);
    assert_eq!(stats.halo_bytes.len(), STEPS as usize);
    // 7 cells on each side of the row boundary exchange one message each way per step.
    assert!(
        stats.halo_bytes.iter().all(|&b| b > 0),
        "{:?}",
        stats.halo_bytes
    );
    assert_eq!(
        stats.workers.iter().map(|w| w.actors).collect::<Vec<_>>(),
        vec![7, 28]
    );
    for w in &stats.workers {
        assert!(w.compute > std::time::Duration::ZERO, "{w:?}");
        assert_eq!(w.actor_compute.len(), w.actors);
        // The network thread's CPU time, as the system counts it: it carried a frame each
        // way every step, and a thread cannot use more CPU than the run's wall time.
        if cfg!(unix) {
            let cpu = w
                .network_thread
                .expect("the network thread's CPU time on Unix");
            assert!(cpu > std::time::Duration::ZERO, "{w:?}");
            assert!(cpu <= stats.wall, "{cpu:?} of CPU in {:?}", stats.wall);
        }
    }
    assert!(stats.wall >= ran.elapsed / 2);
}

#[test]
fn three_workers_random_placement_two_threads_match_local() {
    let mut rng = Rng(0x5eed);
    let setup = Setup::new(3, 2, placement(|_| (rng.next_u64() % 3) as u32), STEPS);
    assert_same_as_local(W, H, setup, STEPS, "3 workers, random placement, 2 threads");
}

#[test]
fn interleaved_placement_with_an_idle_worker_matches_local() {
    // Checkerboard on workers 0 and 2 (every message crosses), worker 1 gets nothing.
    let setup = Setup::new(
        3,
        2,
        placement(|k| if (k % W + k / W) % 2 == 0 { 0 } else { 2 }),
        25,
    );
    let (want_cells, want_sums) = local_reference(grid(W, H), 0..25);
    let ran = run_cluster(grid(W, H), setup);
    let outcome = ran.outcome.as_ref().expect("healthy run");
    assert_eq!(bits(&outcome.actors), bits(&want_cells));
    let sums: Vec<u64> = ran.reduced.iter().map(|(_, _, s)| s.to_bits()).collect();
    assert_eq!(
        sums,
        want_sums.iter().map(|s| s.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(outcome.stats.workers[1].actors, 0);
}

#[test]
fn reducer_sees_every_step_once_in_order_with_reports_by_id() {
    let first = 5;
    let mut cells = grid(W, H);
    for c in &mut cells {
        c.steps_done = first;
    }
    let mut ids: Vec<ActorId> = cells.iter().map(|c| c.id).collect();
    ids.sort_unstable();
    let mut setup = Setup::new(2, 2, placement(|k| (k % 2) as u32), 0);
    setup.steps = first..35;
    let ran = run_cluster(cells, setup);
    assert!(ran.outcome.is_ok(), "{:?}", ran.outcome.err());
    let steps: Vec<u64> = ran.reduced.iter().map(|(s, _, _)| *s).collect();
    assert_eq!(
        steps,
        (first..35).collect::<Vec<_>>(),
        "every step once, in order"
    );
    for (step, got, _) in &ran.reduced {
        let want: Vec<ActorId> = ids
            .iter()
            .copied()
            .filter(|&id| reports_at(id, *step))
            .collect();
        assert_eq!(
            got, &want,
            "step {step}: reports not exactly the reporting cells, by id"
        );
    }
}

#[test]
fn an_empty_range_returns_the_actors_untouched() {
    let mut setup = Setup::new(2, 1, placement(|k| (k % 2) as u32), 0);
    setup.steps = 3..3;
    let ran = run_cluster(grid(W, H), setup);
    let outcome = ran.outcome.expect("healthy run");
    let mut want = grid(W, H);
    want.sort_by_key(|c| c.id);
    assert_eq!(outcome.actors, want);
    assert!(ran.reduced.is_empty());
}

#[test]
fn actors_ending_the_run_early_end_it_on_every_worker_in_any_segment() {
    // Every cell ends the run at step 25 of a run planned for 1000: in one segment; in
    // segments of 10 steps (the end falls inside the third); in segments of 13, or with
    // checkpoints every 13, where it is the last step of the second (the run ends there,
    // nothing is frozen at 26); and with checkpoints every 7 (at 7, 14 and 21 only).
    let end = 25;
    let (want, want_sums) = local_reference(grid(W, H), 0..end + 1);
    for (segment, every) in [(0, 0), (10, 0), (13, 0), (0, 13), (0, 7), (10, 13)] {
        let mut cells = grid(W, H);
        for c in &mut cells {
            c.fault = Some(CellFault::EndAt(end));
        }
        let mut setup = Setup::new(2, 1, placement(|k| u32::from(k % 2 == 1)), 1000);
        setup.segment = segment;
        setup.checkpoint_every = every;
        let segment = format!("{segment} (checkpoints every {every})");
        let ran = run_cluster(cells, setup);
        let outcome = ran
            .outcome
            .as_ref()
            .unwrap_or_else(|e| panic!("{segment}: {e}"));
        assert_eq!(bits(&outcome.actors), bits(&want), "segments of {segment}");
        assert_eq!(outcome.stats.steps, end + 1);
        let reduced: Vec<u64> = ran.reduced.iter().map(|(s, _, _)| *s).collect();
        assert_eq!(reduced, (0..=end).collect::<Vec<_>>());
        let sums: Vec<u64> = ran.reduced.iter().map(|(_, _, s)| s.to_bits()).collect();
        assert_eq!(
            sums,
            want_sums.iter().map(|s| s.to_bits()).collect::<Vec<_>>()
        );
        for result in &ran.workers {
            assert!(result.is_ok(), "segments of {segment}: {result:?}");
        }
        let saved: Vec<u64> = ran.checkpoints.iter().map(|(at, _)| *at).collect();
        let want_saved: Vec<u64> = match every {
            0 => Vec::new(),
            e => (1..).map(|k| k * e).take_while(|&at| at <= end).collect(),
        };
        assert_eq!(saved, want_saved, "checkpoints, segments of {segment}");
    }
}

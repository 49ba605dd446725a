//! Runs cut into segments, with actors migrating between workers at the boundaries, give
//! the local executor's bits; the boundary survives empty workers, fails cleanly when a
//! worker dies in it, and refuses stale or forged epochs and misrouted migrants.

mod dist_common;

use std::sync::{Arc, Mutex};
use std::time::Duration;

use dist_common::{assert_same_as_local, grid, run_cluster, Ran, Rng, Setup};
use grainflow_runtime::dist::{CoordFault, DistError, Fault, SegmentLoads};
use grainflow_runtime::{Actor, ActorId};

const W: usize = 7;
const H: usize = 5;
const N: usize = W * H;

/// Rows 0–1 on worker 0, the rest on worker 1.
fn halves() -> Vec<u32> {
    (0..N).map(|k| u32::from(k >= 2 * W)).collect()
}

/// Every placement the callback returned, by epoch (index 0: the initial one).
type History = Arc<Mutex<Vec<Vec<u32>>>>;

/// A rebalance callback that returns `choose(epoch to come, loads)`, checks what it is told
/// against what it chose before, and records its choices in the returned history.
fn recording(
    initial: Vec<u32>,
    workers: usize,
    mut choose: impl FnMut(u64, &SegmentLoads) -> Vec<u32> + Send + 'static,
) -> (grainflow_runtime::dist::Rebalance, History) {
    let history: History = Arc::new(Mutex::new(vec![initial]));
    let seen = history.clone();
    let callback = Box::new(move |loads: &SegmentLoads| {
        let mut h = seen.lock().expect("history");
        let current = h.last().cloned().expect("initial placement");
        assert_eq!(loads.epoch as usize, h.len() - 1, "epochs count up by one");
        assert_eq!(
            loads.placement, current,
            "the placement in force is the last chosen"
        );
        assert_eq!(loads.workers, workers);
        assert_eq!(loads.actors.len(), N, "loads of every actor");
        let ids: Vec<ActorId> = loads.actors.iter().map(|a| a.id).collect();
        let mut sorted = ids.clone();
        sorted.sort_unstable();
        assert_eq!(ids, sorted, "loads by ascending id");
        for (load, &w) in loads.actors.iter().zip(&current) {
            assert_eq!(load.worker, w, "actor {} ran on worker {w}", load.id);
        }
        let total: Duration = loads.actors.iter().map(|a| a.compute).sum();
        assert!(total > Duration::ZERO, "compute was measured");
        let next = choose(loads.epoch + 1, loads);
        h.push(next.clone());
        Some(next)
    });
    (callback, history)
}

/// Moves per epoch: `(epoch, actor index)` of every actor whose worker changed.
fn moves(history: &[Vec<u32>]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (e, pair) in history.windows(2).enumerate() {
        let changed = pair[0].iter().zip(&pair[1]).enumerate();
        out.extend(
            changed
                .filter(|(_, (a, b))| a != b)
                .map(|(k, _)| (e + 1, k)),
        );
    }
    out
}

/// Asserts that every actor migrated at least once, that some neighbours migrated in the
/// same epoch, and that the run counted exactly the moves asked for.
fn assert_heavy_migration(ran: &Ran, history: &History, what: &str) {
    let history = history.lock().expect("history").clone();
    let moved = moves(&history);
    for k in 0..N {
        assert!(
            moved.iter().any(|&(_, m)| m == k),
            "{what}: actor index {k} never migrated"
        );
    }
    let cells = grid(W, H);
    let mut ids: Vec<ActorId> = cells.iter().map(Actor::id).collect();
    ids.sort_unstable();
    let index = |id: ActorId| ids.binary_search(&id).expect("known id");
    let together = moved.iter().any(|&(e, k)| {
        let cell = cells.iter().find(|c| c.id == ids[k]).expect("cell");
        cell.neighbours
            .iter()
            .any(|&n| moved.contains(&(e, index(n))))
    });
    assert!(together, "{what}: no neighbours migrated in the same epoch");
    let stats = &ran.outcome.as_ref().expect("ok").stats;
    assert_eq!(stats.epochs as usize, history.len() - 1, "{what}: epochs");
    assert_eq!(stats.migrations as usize, moved.len(), "{what}: migrations");
}

#[test]
fn segments_without_rebalancing_match_local() {
    let mut setup = Setup::new(2, 2, halves(), 40);
    setup.segment = 7;
    let ran = assert_same_as_local(W, H, setup, 40, "2 workers, segments of 7");
    let stats = &ran.outcome.as_ref().expect("ok").stats;
    // Boundaries at 7, 14, 21, 28 and 35; the last segment is 35..40.
    assert_eq!((stats.epochs, stats.migrations), (5, 0));
    assert!(
        stats.halo_bytes.iter().all(|&b| b > 0),
        "halos cross every step, boundaries included: {:?}",
        stats.halo_bytes
    );
    assert_eq!(stats.workers.iter().map(|w| w.actors).sum::<usize>(), N);
}

#[test]
fn rotating_placements_match_local_on_2_and_3_workers() {
    for workers in [2usize, 3] {
        let initial: Vec<u32> = (0..N).map(|k| (k % workers) as u32).collect();
        let (rebalance, history) = recording(initial.clone(), workers, move |epoch, _| {
            (0..N)
                .map(|k| ((k as u64 + epoch) % workers as u64) as u32)
                .collect()
        });
        let mut setup = Setup::new(workers, 2, initial, 40);
        setup.segment = 7;
        setup.rebalance = Some(rebalance);
        let what = format!("{workers} workers, rotating every 7 steps");
        let ran = assert_same_as_local(W, H, setup, 40, &what);
        assert_heavy_migration(&ran, &history, &what);
        // Rotation moves every actor at every boundary.
        let stats = &ran.outcome.as_ref().expect("ok").stats;
        assert_eq!(stats.migrations, 5 * N as u64, "{what}");
    }
}

#[test]
fn random_placements_match_local_on_2_and_3_workers() {
    for (workers, seed) in [(2usize, 11u64), (3, 12)] {
        let mut rng = Rng(seed);
        let initial: Vec<u32> = (0..N).map(|_| (rng.next_u64() % 2) as u32).collect();
        let (rebalance, history) = recording(initial.clone(), workers, move |_, _| {
            (0..N)
                .map(|_| (rng.next_u64() % workers as u64) as u32)
                .collect()
        });
        let mut setup = Setup::new(workers, 2, initial, 50);
        setup.segment = 4;
        setup.rebalance = Some(rebalance);
        let what = format!("{workers} workers, random placements every 4 steps");
        let ran = assert_same_as_local(W, H, setup, 50, &what);
        assert_heavy_migration(&ran, &history, &what);
    }
}

#[test]
fn a_worker_left_empty_for_a_segment_is_refilled() {
    let initial: Vec<u32> = (0..N).map(|k| (k % 3) as u32).collect();
    let plan = [
        // Epoch 1: worker 2 empty.
        (0..N).map(|k| (k % 2) as u32).collect::<Vec<_>>(),
        // Epoch 2: everything on worker 2, workers 0 and 1 empty.
        vec![2; N],
        // Epoch 3: spread again.
        (0..N).map(|k| ((k / 5) % 3) as u32).collect(),
    ];
    let empties = Arc::new(Mutex::new(Vec::new()));
    let seen = empties.clone();
    let (rebalance, history) = recording(initial.clone(), 3, move |epoch, loads| {
        let mut per_worker = [0usize; 3];
        for a in &loads.actors {
            per_worker[a.worker as usize] += 1;
        }
        seen.lock().expect("empties").push(per_worker);
        plan.get(epoch as usize - 1)
            .cloned()
            .unwrap_or_else(|| loads.placement.clone())
    });
    let mut setup = Setup::new(3, 2, initial, 30);
    setup.segment = 6;
    setup.rebalance = Some(rebalance);
    let ran = assert_same_as_local(W, H, setup, 30, "3 workers, one left empty then refilled");
    let empties = empties.lock().expect("empties").clone();
    assert_eq!(
        empties[1],
        [18, 17, 0],
        "worker 2 ran nothing in segment 6..12"
    );
    assert_eq!(
        empties[2],
        [0, 0, N],
        "workers 0 and 1 ran nothing in 12..18"
    );
    assert!(empties[3].iter().all(|&c| c > 0), "{:?}", empties[3]);
    assert_eq!(history.lock().expect("history").len(), 5);
    let stats = &ran.outcome.as_ref().expect("ok").stats;
    assert!(stats.workers.iter().all(|w| w.actors > 0));
}

#[test]
fn a_worker_crashing_at_a_boundary_is_named_within_seconds() {
    for after in [6u64, 13] {
        let initial: Vec<u32> = (0..N).map(|k| (k % 2) as u32).collect();
        let (rebalance, _) = recording(initial.clone(), 2, |epoch, _| {
            (0..N).map(|k| ((k as u64 + epoch) % 2) as u32).collect()
        });
        let mut setup = Setup::new(2, 2, initial, 200);
        setup.segment = 7;
        setup.rebalance = Some(rebalance);
        setup.faults = vec![(1, Fault::Crash { after })];
        let ran = run_cluster(grid(W, H), setup);
        match &ran.outcome {
            Err(DistError::WorkerLost { worker: 1, .. }) => {}
            other => panic!("crash after {after}: expected worker 1 lost, got {other:?}"),
        }
        assert!(
            ran.elapsed < Duration::from_secs(10),
            "crash after {after}: took {:?}",
            ran.elapsed
        );
        assert!(ran.workers.iter().all(Result::is_err), "{:?}", ran.workers);
        assert!(
            ran.reduced.iter().all(|(s, _, _)| *s <= after),
            "crash after {after}: steps past the crash reduced"
        );
    }
}

#[test]
fn a_worker_crashing_in_the_middle_of_a_migration_is_named_within_seconds() {
    for workers in [2usize, 3] {
        let initial: Vec<u32> = (0..N).map(|k| (k % workers) as u32).collect();
        let (rebalance, _) = recording(initial.clone(), workers, move |epoch, _| {
            (0..N)
                .map(|k| ((k as u64 + epoch) % workers as u64) as u32)
                .collect()
        });
        let mut setup = Setup::new(workers, 2, initial, 200);
        setup.segment = 7;
        setup.rebalance = Some(rebalance);
        // Worker 1 sends its migrants of epoch 2 (at step 14), then dies.
        setup.faults = vec![(1, Fault::CrashInMigration { epoch: 2 })];
        let ran = run_cluster(grid(W, H), setup);
        match &ran.outcome {
            Err(DistError::WorkerLost {
                worker: 1, step, ..
            }) => assert_eq!(*step, 14, "lost at the boundary"),
            other => panic!("{workers} workers: expected worker 1 lost, got {other:?}"),
        }
        assert!(
            ran.elapsed < Duration::from_secs(10),
            "{workers} workers: took {:?}",
            ran.elapsed
        );
        assert!(ran.workers.iter().all(Result::is_err), "{:?}", ran.workers);
        let last = ran.reduced.last().map_or(0, |(s, _, _)| *s);
        assert_eq!(last, 13, "every step before the boundary, none after");
    }
}

/// Runs a rotating 2-worker run with `fault` injected into the coordinator and checks
/// that it fails with a protocol error blaming the coordinator, whose detail has `want`.
fn assert_coordinator_refused(fault: CoordFault, want: &str) {
    let initial: Vec<u32> = (0..N).map(|k| (k % 2) as u32).collect();
    let (rebalance, _) = recording(initial.clone(), 2, |epoch, _| {
        (0..N).map(|k| ((k as u64 + epoch) % 2) as u32).collect()
    });
    let mut setup = Setup::new(2, 1, initial, 60);
    setup.segment = 7;
    setup.rebalance = Some(rebalance);
    setup.coord_faults = vec![fault.clone()];
    let ran = run_cluster(grid(W, H), setup);
    match &ran.outcome {
        Err(DistError::Protocol { peer, detail }) => {
            assert_eq!(peer, "the coordinator", "{fault:?}: {detail}");
            assert!(
                detail.contains(want),
                "{fault:?}: {detail:?} lacks {want:?}"
            );
        }
        other => panic!("{fault:?}: expected a protocol error, got {other:?}"),
    }
    assert!(
        ran.elapsed < Duration::from_secs(10),
        "{fault:?}: took {:?}",
        ran.elapsed
    );
    assert!(ran.workers.iter().all(Result::is_err), "{:?}", ran.workers);
    let last = ran.reduced.last().map_or(0, |(s, _, _)| *s);
    assert!(last < 21, "{fault:?}: the run went on to step {last}");
}

#[test]
fn a_stale_epoch_is_a_protocol_error() {
    assert_coordinator_refused(CoordFault::StaleEpoch { at: 14 }, "epoch 1 where epoch 2");
}

#[test]
fn a_future_epoch_is_a_protocol_error() {
    assert_coordinator_refused(CoordFault::FutureEpoch { at: 7 }, "epoch 2 where epoch 1");
}

#[test]
fn an_unexpected_migrant_is_a_protocol_error() {
    assert_coordinator_refused(CoordFault::MisrouteMigrant { at: 7 }, "does not expect");
}

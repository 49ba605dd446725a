//! The local executor on healthy runs: determinism across thread counts, the reducer
//! contract, dataflow bounds, statistics and degenerate runs.

mod common;

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use common::{grid, reference, reports_at, within_timeout, Cell, Probe, Report};
use grainflow_runtime::exec::{ExecError, LocalExecutor, RunOutcome};
use grainflow_runtime::ActorId;

const W: usize = 7;
const H: usize = 5;

fn run(
    threads: usize,
    cells: Vec<Cell>,
    steps: std::ops::Range<u64>,
) -> (RunOutcome<Cell>, Vec<f64>) {
    let mut sums = Vec::new();
    let out = LocalExecutor::new(threads)
        .run(cells, steps, |_, reports: Vec<(ActorId, Report)>| {
            sums.push(reports.iter().fold(0.0, |acc, (_, (_, v))| acc + v));
            Ok(())
        })
        .expect("healthy run");
    (out, sums)
}

#[test]
fn same_bits_for_any_thread_count_and_equal_to_sequential_reference() {
    let steps = 60;
    let (want_values, want_sums) = reference(W, H, steps);
    for threads in [1, 2, 3, 8] {
        let (out, sums) = within_timeout(move || run(threads, grid(W, H), 0..steps));
        let values: Vec<u64> = out.actors.iter().map(|c| c.value.to_bits()).collect();
        let want: Vec<u64> = want_values.iter().map(|v| v.to_bits()).collect();
        assert_eq!(
            values, want,
            "{threads} threads: final values differ from the reference"
        );
        let sums: Vec<u64> = sums.iter().map(|v| v.to_bits()).collect();
        let want_sums: Vec<u64> = want_sums.iter().map(|v| v.to_bits()).collect();
        assert_eq!(sums, want_sums, "{threads} threads: reduced sums differ");
        assert!(out.actors.iter().all(|c| c.anomalies == 0 && c.starts == 1));
        assert!(out.actors.iter().all(|c| c.steps_done == steps));
    }
}

#[test]
fn actors_come_back_sorted_with_stats() {
    let (out, _) = within_timeout(|| run(3, grid(W, H), 0..10));
    let ids: Vec<ActorId> = out.actors.iter().map(|c| c.id).collect();
    let mut sorted = ids.clone();
    sorted.sort_unstable();
    assert_eq!(ids, sorted);
    let s = &out.stats;
    assert_eq!(s.threads, 3);
    assert_eq!(s.steps, 10);
    let stat_ids: Vec<ActorId> = s.actor_compute.iter().map(|(id, _)| *id).collect();
    assert_eq!(stat_ids, ids);
    let per_actor: Duration = s.actor_compute.iter().map(|(_, d)| *d).sum();
    assert!(s.compute > Duration::ZERO && per_actor <= s.compute);
    assert!(s.wall > Duration::ZERO);
    assert!((0.0..=1.0).contains(&s.busy_fraction()));
}

/// Time an actor sleeps inside its step is compute time off the CPU: the statistics count
/// all of it as compute, and all of it as off the CPU.
#[cfg(unix)]
#[test]
fn time_slept_inside_steps_is_compute_off_the_cpu() {
    let (steps, nap) = (20u64, Duration::from_millis(2));
    let mut cells = grid(3, 3);
    for c in &mut cells {
        c.nap_us = u64::try_from(nap.as_micros()).expect("small");
    }
    let napped = nap * u32::try_from(cells.len() as u64 * steps).expect("small");
    let (out, _) = within_timeout(move || run(2, cells, 0..steps));
    let s = &out.stats;
    let off = s.off_cpu.expect("thread CPU time on Unix");
    assert!(
        s.compute >= napped,
        "compute {:?} < {napped:?} slept",
        s.compute
    );
    // Off the CPU is part of the two threads' time that was not waiting.
    let threads = u32::try_from(s.threads).expect("small");
    assert!(
        off <= s.wall * threads - s.idle.min(s.wall * threads),
        "off the CPU {off:?} above the threads' busy time (wall {:?}, idle {:?})",
        s.wall,
        s.idle
    );
    // A sleep lasts at least what was asked and uses (next to) no CPU.
    assert!(
        off.as_secs_f64() >= 0.95 * napped.as_secs_f64(),
        "off the CPU {off:?}, slept {napped:?}"
    );
}

#[test]
fn more_threads_than_actors_are_not_spawned() {
    let (out, _) = within_timeout(|| run(8, grid(2, 1), 0..5));
    assert_eq!(out.stats.threads, 2);
    assert_eq!(LocalExecutor::new(3).threads(), 3);
    let auto = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(LocalExecutor::new(0).threads(), auto);
}

#[test]
fn reducer_sees_every_step_once_in_order_with_reports_by_id() {
    let first = 5;
    let mut cells = grid(W, H);
    for c in &mut cells {
        c.steps_done = first;
    }
    let ids: Vec<ActorId> = {
        let mut v: Vec<ActorId> = cells.iter().map(|c| c.id).collect();
        v.sort_unstable();
        v
    };
    let seen = within_timeout(move || {
        let mut seen: Vec<(u64, Vec<ActorId>, bool)> = Vec::new();
        LocalExecutor::new(3)
            .with_reducer_lag(4)
            .run(cells, first..45, |step, reports| {
                let tagged = reports.iter().all(|(_, (s, _))| *s == step);
                seen.push((step, reports.iter().map(|(id, _)| *id).collect(), tagged));
                Ok(())
            })
            .expect("healthy run");
        seen
    });
    let steps: Vec<u64> = seen.iter().map(|(s, _, _)| *s).collect();
    assert_eq!(steps, (first..45).collect::<Vec<_>>());
    for (step, got, tagged) in &seen {
        let want: Vec<ActorId> = ids
            .iter()
            .copied()
            .filter(|&id| reports_at(id, *step))
            .collect();
        assert_eq!(
            got, &want,
            "step {step}: reports not exactly the reporting cells, by id"
        );
        assert!(
            tagged,
            "step {step}: a report from another step was handed over"
        );
    }
}

#[test]
fn no_actor_runs_more_than_one_step_ahead_of_a_neighbour() {
    let mut cells = grid(W, H);
    let probe = Probe::new(cells.iter().map(|c| c.id).max().unwrap_or(0), 0);
    for c in &mut cells {
        // One very slow cell in a corner, the rest fast: a barrier-free executor lets the far
        // side run ahead, but never past a neighbour by more than a step.
        c.work = if c.id == 1 { 200_000 } else { 500 };
        c.probe = Some(Arc::clone(&probe));
    }
    let (out, _) = within_timeout(move || run(3, cells, 0..40));
    for c in &out.actors {
        assert!(
            c.max_gap <= 1,
            "cell {} saw a neighbour {} steps apart",
            c.id,
            c.max_gap
        );
        assert_eq!(c.anomalies, 0, "cell {} got a wrong inbox", c.id);
    }
}

#[test]
fn compute_stays_within_the_reducer_lag() {
    let lag = 3;
    let mut cells = grid(4, 3);
    let probe = Probe::new(cells.iter().map(|c| c.id).max().unwrap_or(0), 0);
    for c in &mut cells {
        c.work = 0;
        c.probe = Some(Arc::clone(&probe));
    }
    let reducer_probe = Arc::clone(&probe);
    let out = within_timeout(move || {
        LocalExecutor::new(2)
            .with_reducer_lag(lag)
            .run(cells, 0..30, |step, _| {
                std::thread::sleep(Duration::from_millis(2));
                reducer_probe.reduced_next.store(step + 1, Ordering::SeqCst);
                Ok(())
            })
            .expect("healthy run")
    });
    let lead = out.actors.iter().map(|c| c.max_reducer_lead).max();
    assert!(
        lead.is_some_and(|l| l < lag),
        "compute ran {lead:?} steps ahead of the reducer"
    );
    assert!(
        lead.is_some_and(|l| l > 0),
        "the slow reducer should let compute run ahead"
    );
}

#[test]
fn empty_range_returns_at_once_without_start() {
    let out = within_timeout(|| {
        LocalExecutor::new(2)
            .run(grid(3, 3), 7..7, |_, _| -> Result<(), _> {
                panic!("no step to reduce")
            })
            .expect("empty run")
    });
    assert_eq!(out.actors.len(), 9);
    assert!(out
        .actors
        .iter()
        .all(|c| c.starts == 0 && c.steps_done == 0));
    assert!(out.actors.windows(2).all(|w| w[0].id < w[1].id));
    assert_eq!(out.stats.steps, 0);
}

#[test]
fn no_actors_reduces_every_step_with_no_reports() {
    let mut steps = Vec::new();
    let out = LocalExecutor::new(2)
        .run(Vec::<Cell>::new(), 3..8, |step, reports| {
            assert!(reports.is_empty());
            steps.push(step);
            Ok(())
        })
        .expect("run without actors");
    assert!(out.actors.is_empty());
    assert_eq!(steps, vec![3, 4, 5, 6, 7]);
}

#[test]
fn resuming_from_packed_actors_gives_the_same_bits() {
    let (straight, _) = within_timeout(|| run(2, grid(W, H), 0..40));
    let (half, _) = within_timeout(|| run(3, grid(W, H), 0..17));
    let packed: Vec<Vec<u8>> = half
        .actors
        .iter()
        .map(|c| grainflow_runtime::pack(c).expect("pack"))
        .collect();
    let restored: Vec<Cell> = packed
        .iter()
        .map(|b| grainflow_runtime::unpack(b).expect("unpack"))
        .collect();
    assert_eq!(restored, half.actors, "pack/unpack round trip");
    let (resumed, _) = within_timeout(move || run(2, restored, 17..40));
    let a: Vec<u64> = straight.actors.iter().map(|c| c.value.to_bits()).collect();
    let b: Vec<u64> = resumed.actors.iter().map(|c| c.value.to_bits()).collect();
    assert_eq!(a, b);
    assert!(resumed.actors.iter().all(|c| c.anomalies == 0));
}

#[test]
fn isolated_actors_run_without_neighbours() {
    let mut cells = grid(3, 1);
    for c in &mut cells {
        c.neighbours.clear();
    }
    let (out, sums) = within_timeout(move || run(2, cells, 0..12));
    assert_eq!(sums.len(), 12);
    assert!(out.actors.iter().all(|c| c.steps_done == 12));
    // Without neighbours the diffusion is the identity.
    let (want, _) = reference(1, 1, 0);
    assert_eq!(out.actors[0].value.to_bits(), want[0].to_bits());
}

#[test]
fn error_type_displays_and_chains() {
    let e: ExecError<common::Diverged> = ExecError::Actor {
        actor: 4,
        step: 9,
        source: common::Diverged(4, 9),
    };
    assert_eq!(e.to_string(), "actor 4 failed at step 9");
    let source = std::error::Error::source(&e).map(ToString::to_string);
    assert_eq!(source.as_deref(), Some("cell 4 diverged at step 9"));
}

#[test]
fn actors_that_all_end_early_stop_the_run_there() {
    let end = 20;
    let mut cells = grid(W, H);
    for c in &mut cells {
        c.fault = Some(common::Fault::EndAt(end));
    }
    for threads in [1, 3] {
        let cells = cells.clone();
        let (out, sums) = within_timeout(move || run(threads, cells, 0..1_000));
        let (want_values, want_sums) = reference(W, H, end + 1);
        let values: Vec<u64> = out.actors.iter().map(|c| c.value.to_bits()).collect();
        let want: Vec<u64> = want_values.iter().map(|v| v.to_bits()).collect();
        assert_eq!(
            values, want,
            "{threads} threads: values after the early end"
        );
        assert_eq!(
            sums.len() as u64,
            end + 1,
            "the reducer saw steps 0..={end} only"
        );
        let sums: Vec<u64> = sums.iter().map(|v| v.to_bits()).collect();
        let want_sums: Vec<u64> = want_sums.iter().map(|v| v.to_bits()).collect();
        assert_eq!(sums, want_sums);
        assert!(out.actors.iter().all(|c| c.steps_done == end + 1));
        assert_eq!(out.stats.steps, end + 1);
    }
}

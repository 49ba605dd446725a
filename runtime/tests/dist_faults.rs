//! Failures end a distributed run quickly with an error that names the culprit: a crashed or
//! hung worker, a failing or panicking actor, a failing reducer. No hang, no panic.

mod dist_common;

use std::time::Duration;

use dist_common::{gid, grid, run_cluster, within_timeout, CellFault, Diverged, Setup};
use grainflow_runtime::dist::{run_coordinator, DistError, Fault};
use grainflow_runtime::net::ClusterCa;

const W: usize = 6;
const H: usize = 4;

/// Rows 0–1 on worker 0, rows 2–3 on worker 1.
fn halves() -> Vec<u32> {
    (0..W * H).map(|k| u32::from(k >= 2 * W)).collect()
}

#[test]
fn a_crashed_worker_is_named_within_seconds() {
    let mut setup = Setup::new(2, 1, halves(), 400);
    setup.faults = vec![(1, Fault::Crash { after: 10 })];
    let ran = run_cluster(grid(W, H), setup);
    match ran.outcome {
        Err(DistError::WorkerLost {
            worker: 1,
            step,
            reason,
        }) => {
            // Worker 0 cannot run more than a step or two past worker 1's last step.
            assert!(
                step <= 12,
                "lost at step {step}, but worker 1 crashed after step 10"
            );
            assert!(!reason.is_empty());
        }
        other => panic!("expected worker 1 lost, got {other:?}"),
    }
    assert!(
        ran.elapsed < Duration::from_secs(10),
        "took {:?}",
        ran.elapsed
    );
    assert!(ran.workers.iter().all(Result::is_err), "{:?}", ran.workers);
}

#[test]
fn a_silent_worker_is_named_after_the_failure_timeout() {
    let mut setup = Setup::new(2, 1, halves(), 400);
    setup.failure_timeout = Duration::from_secs(2);
    setup.faults = vec![(0, Fault::Freeze { after: 8 })];
    let ran = run_cluster(grid(W, H), setup);
    match &ran.outcome {
        Err(DistError::WorkerLost {
            worker: 0, reason, ..
        }) => {
            assert!(reason.contains("silent"), "{reason}");
        }
        other => panic!("expected worker 0 lost, got {other:?}"),
    }
    assert!(
        ran.elapsed < Duration::from_secs(10),
        "took {:?}",
        ran.elapsed
    );
    assert!(
        ran.elapsed >= Duration::from_secs(2),
        "declared lost too early"
    );
    assert!(ran.workers.iter().all(Result::is_err), "{:?}", ran.workers);
}

#[test]
fn an_actor_error_names_actor_and_step() {
    let culprit = gid(W, 4, 3);
    let mut cells = grid(W, H);
    for c in &mut cells {
        if c.id == culprit {
            c.fault = Some(CellFault::Error(7));
        }
    }
    let ran = run_cluster(cells, Setup::new(2, 2, halves(), 50));
    match ran.outcome {
        Err(DistError::Actor {
            actor,
            step: 7,
            message,
        }) => {
            assert_eq!(actor, culprit);
            assert_eq!(message, Diverged(culprit, 7).to_string());
        }
        other => panic!("expected actor {culprit} failing at step 7, got {other:?}"),
    }
    assert!(
        ran.elapsed < Duration::from_secs(10),
        "took {:?}",
        ran.elapsed
    );
    let steps: Vec<u64> = ran.reduced.iter().map(|(s, _, _)| *s).collect();
    assert!(
        steps.iter().all(|&s| s < 7),
        "step 7 or later reduced: {steps:?}"
    );
}

#[test]
fn an_actor_panic_is_caught_and_named() {
    let culprit = gid(W, 1, 0);
    let mut cells = grid(W, H);
    for c in &mut cells {
        if c.id == culprit {
            c.fault = Some(CellFault::Panic(12));
        }
    }
    let ran = run_cluster(cells, Setup::new(2, 1, halves(), 50));
    match ran.outcome {
        Err(DistError::Actor {
            actor,
            step: 12,
            message,
        }) => {
            assert_eq!(actor, culprit);
            assert!(
                message.contains("panicked") && message.contains("boom"),
                "{message}"
            );
        }
        other => panic!("expected actor {culprit} panicking at step 12, got {other:?}"),
    }
    assert!(
        ran.elapsed < Duration::from_secs(10),
        "took {:?}",
        ran.elapsed
    );
}

#[test]
fn a_reducer_error_stops_every_worker() {
    let outcome = within_timeout(|| {
        let ca = ClusterCa::ephemeral().expect("ca");
        let setup = Setup::new(2, 1, halves(), 60);
        let cfg = dist_common::coordinator_config(&ca, &setup);
        let coordinator = grainflow_runtime::dist::Coordinator::bind(cfg).expect("bind");
        let join = coordinator.local_addr();
        let (done, results) = std::sync::mpsc::channel();
        for k in 0..2 {
            let wc = dist_common::worker_config(&ca, join, 1, k);
            dist_common::spawn_worker(wc, Vec::new(), done.clone());
        }
        let outcome = coordinator.run(grid(W, H), |step, _| {
            if step == 9 {
                Err(Diverged(u32::MAX, step))
            } else {
                Ok(())
            }
        });
        let workers: Vec<_> = (0..2)
            .map(|_| {
                results
                    .recv_timeout(Duration::from_secs(20))
                    .expect("worker ends")
            })
            .collect();
        (outcome, workers)
    });
    match outcome.0 {
        Err(DistError::Reducer { step: 9, source }) => {
            assert_eq!(source.to_string(), Diverged(u32::MAX, 9).to_string());
        }
        other => panic!("expected the reducer failing at step 9, got {other:?}"),
    }
    for w in &outcome.1 {
        let err = w.as_ref().expect_err("workers are stopped");
        assert!(err.contains("stopped by the coordinator"), "{err}");
    }
}

#[test]
fn bad_configurations_are_refused_before_anything_runs() {
    let ca = ClusterCa::ephemeral().expect("ca");
    let mut setup = Setup::new(2, 1, vec![0; 3], 5);
    let err = run_coordinator(
        dist_common::coordinator_config(&ca, &setup),
        grid(W, H),
        |_, _| Ok(()),
    )
    .expect_err("placement too short");
    assert!(matches!(err, DistError::Config(_)), "{err}");
    setup.placement = vec![2; W * H];
    let err = run_coordinator(
        dist_common::coordinator_config(&ca, &setup),
        grid(W, H),
        |_, _| Ok(()),
    )
    .expect_err("worker 2 of 2");
    assert!(matches!(err, DistError::Config(_)), "{err}");
    let mut cells = grid(W, H);
    cells[0].neighbours.pop();
    setup.placement = vec![0; W * H];
    let err = run_coordinator(
        dist_common::coordinator_config(&ca, &setup),
        cells,
        |_, _| Ok(()),
    )
    .expect_err("asymmetric");
    assert!(matches!(err, DistError::Topology(_)), "{err}");
}

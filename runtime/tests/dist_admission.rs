//! Who may join a run: only holders of a cluster credential, on the same scene, up to the
//! configured count, within the join timeout.

mod dist_common;

use std::sync::mpsc;
use std::time::Duration;

use dist_common::{
    coordinator_config, grid, spawn_worker, within_timeout, worker_config, Setup, SCENE,
};
use grainflow_runtime::dist::{connect_worker, Coordinator, DistError, WorkerConfig};
use grainflow_runtime::net::{ClusterCa, HandshakeError};

const W: usize = 4;
const H: usize = 3;

/// Binds a coordinator for `workers` workers and runs it on a thread; returns its address
/// and the receiver of its result (as text).
fn coordinator(
    ca: &ClusterCa,
    workers: usize,
    join_timeout: Duration,
) -> (std::net::SocketAddr, mpsc::Receiver<Result<usize, String>>) {
    let setup = Setup::new(workers, 1, vec![0; W * H], 10);
    let mut cfg = coordinator_config(ca, &setup);
    cfg.join_timeout = join_timeout;
    let coordinator = Coordinator::bind(cfg).expect("bind");
    let addr = coordinator.local_addr();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let result = coordinator
            .run(grid(W, H), |_, _| Ok(()))
            .map(|outcome| outcome.actors.len())
            .map_err(|e| e.to_string());
        let _ = tx.send(result);
    });
    (addr, rx)
}

/// The configuration of worker 0 of a run on another scene than [`SCENE`].
fn other_scene_worker(ca: &ClusterCa, addr: std::net::SocketAddr) -> WorkerConfig {
    let mut cfg = worker_config(ca, addr, 1, 0);
    cfg.scene_hash = [0x99; 32];
    cfg
}

#[test]
fn a_credential_from_another_ca_cannot_join() {
    within_timeout(|| {
        let ca = ClusterCa::ephemeral().expect("ca");
        let rogue = ClusterCa::ephemeral().expect("rogue ca");
        let (addr, result) = coordinator(&ca, 1, Duration::from_secs(30));

        // A rogue credential that trusts the cluster CA: the coordinator refuses it.
        let mut cfg = worker_config(&ca, addr, 1, 0);
        cfg.credential = rogue.issue_ephemeral("worker-0").expect("credential");
        let err = connect_worker(cfg).expect_err("rogue credential admitted");
        assert!(
            matches!(err, DistError::Handshake(_) | DistError::Net(_)),
            "unexpected error: {err}"
        );
        // A node of another cluster altogether does not trust the coordinator either.
        let other = worker_config(&rogue, addr, 1, 1);
        let err = connect_worker(other).expect_err("foreign node admitted");
        assert!(
            matches!(err, DistError::Net(_) | DistError::Handshake(_)),
            "{err}"
        );

        // Neither took a place: a good worker still joins and the run completes.
        let (done, finished) = mpsc::channel();
        spawn_worker(worker_config(&ca, addr, 1, 2), Vec::new(), done);
        let got = result
            .recv_timeout(Duration::from_secs(30))
            .expect("coordinator ends");
        assert_eq!(got, Ok(W * H));
        let node = finished
            .recv_timeout(Duration::from_secs(10))
            .expect("worker ends");
        assert_eq!(node, Ok(0));
    });
}

#[test]
fn a_scene_hash_mismatch_is_refused() {
    within_timeout(|| {
        let ca = ClusterCa::ephemeral().expect("ca");
        let (addr, result) = coordinator(&ca, 1, Duration::from_secs(30));
        match connect_worker(other_scene_worker(&ca, addr)) {
            Err(DistError::Handshake(HandshakeError::Refused { reason })) => {
                assert!(reason.contains("scene hash mismatch"), "{reason}");
                assert!(reason.contains(&"99".repeat(32)), "{reason}");
            }
            other => panic!("expected a refusal, got {:?}", other.map(|(w, _)| w)),
        }
        let (done, finished) = mpsc::channel();
        spawn_worker(worker_config(&ca, addr, 1, 1), Vec::new(), done);
        assert_eq!(
            result.recv_timeout(Duration::from_secs(30)).expect("ends"),
            Ok(W * H)
        );
        assert_eq!(
            finished
                .recv_timeout(Duration::from_secs(10))
                .expect("ends"),
            Ok(0)
        );
        assert_eq!(SCENE, [0x5c; 32]);
    });
}

#[test]
fn missing_workers_time_out_and_the_joined_ones_are_stopped() {
    within_timeout(|| {
        let ca = ClusterCa::ephemeral().expect("ca");
        let began = std::time::Instant::now();
        let (addr, result) = coordinator(&ca, 2, Duration::from_secs(1));
        let (done, finished) = mpsc::channel();
        spawn_worker(worker_config(&ca, addr, 1, 0), Vec::new(), done);
        let err = result.recv_timeout(Duration::from_secs(10)).expect("ends");
        let err = err.expect_err("only one of two workers joined");
        assert!(err.contains("only 1 of 2 workers joined"), "{err}");
        assert!(
            err.contains("no other connection attempt was refused"),
            "{err}"
        );
        assert!(began.elapsed() < Duration::from_secs(5));
        let worker = finished
            .recv_timeout(Duration::from_secs(10))
            .expect("worker ends");
        let werr = worker.expect_err("the joined worker is stopped");
        assert!(werr.contains("stopped by the coordinator"), "{werr}");
    });
}

#[test]
fn a_join_timeout_says_why_connections_were_refused() {
    within_timeout(|| {
        let ca = ClusterCa::ephemeral().expect("ca");
        let (addr, result) = coordinator(&ca, 1, Duration::from_secs(2));
        // A worker on another scene: refused at the hello, which the coordinator remembers.
        assert!(
            connect_worker(other_scene_worker(&ca, addr)).is_err(),
            "a worker of another scene joined"
        );
        let err = result.recv_timeout(Duration::from_secs(10)).expect("ends");
        let err = err.expect_err("no worker joined");
        assert!(err.contains("only 0 of 1 workers joined"), "{err}");
        assert!(err.contains("1 connection attempt was refused"), "{err}");
        assert!(err.contains("scene hash mismatch"), "{err}");
    });
}

#[test]
fn workers_beyond_the_count_are_refused() {
    within_timeout(|| {
        let ca = ClusterCa::ephemeral().expect("ca");
        let setup = Setup::new(1, 1, vec![0; W * H], 10);
        let coordinator = Coordinator::bind(coordinator_config(&ca, &setup)).expect("bind");
        let addr = coordinator.local_addr();
        let (done, finished) = mpsc::channel();
        spawn_worker(worker_config(&ca, addr, 1, 0), Vec::new(), done);
        let mut extra = None;
        let outcome = coordinator.run(grid(W, H), |step, _| {
            if step == 0 {
                // The run is full and under way: one more worker is turned away.
                let late = connect_worker(worker_config(&ca, addr, 1, 1));
                extra = Some(late.map(|(w, _)| w.node()).map_err(|e| e.to_string()));
            }
            Ok(())
        });
        assert_eq!(outcome.expect("the run completes").actors.len(), W * H);
        let extra = extra
            .expect("reducer ran")
            .expect_err("a second worker joined");
        assert!(extra.contains("all its workers"), "{extra}");
        assert_eq!(
            finished
                .recv_timeout(Duration::from_secs(10))
                .expect("ends"),
            Ok(0)
        );
    });
}

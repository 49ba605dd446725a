//! A lost peer link during the run's end: a failure only if `Finish` does not follow.

use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::{NetEvent, WorkerNet, PEER_LOSS_GRACE};
use crate::dist::error::DistError;
use crate::dist::protocol::{Failure, ToCoordinator};

/// A worker's shell state, with the driver's event queue and the coordinator's messages.
fn shell() -> (
    Arc<WorkerNet>,
    mpsc::Receiver<NetEvent>,
    tokio::sync::mpsc::UnboundedReceiver<ToCoordinator>,
) {
    let (events, driver) = mpsc::channel();
    let (ctl, coordinator) = tokio::sync::mpsc::unbounded_channel();
    (
        Arc::new(WorkerNet::new([7; 32], events, ctl)),
        driver,
        coordinator,
    )
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("a test runtime")
}

// The grace is long enough for the test below to fall well inside it.
const _: () = assert!(PEER_LOSS_GRACE.as_millis() >= 300);

#[test]
fn a_peer_link_lost_just_before_finish_is_no_failure() {
    let (net, driver, mut coordinator) = shell();
    let finishing = net.clone();
    runtime().block_on(async move {
        let lost = tokio::spawn(async move { net.fail_peer(1, "refused".into()).await });
        // Well after the loss, well inside the grace.
        tokio::time::sleep(Duration::from_millis(100)).await;
        finishing.finish();
        lost.await.expect("fail_peer ran");
    });
    let events: Vec<NetEvent> = driver.try_iter().collect();
    assert!(
        matches!(events.as_slice(), [NetEvent::Finish]),
        "the driver hears only Finish: {events:?}"
    );
    assert!(coordinator.try_recv().is_err(), "nothing reported");
}

#[test]
fn a_peer_link_lost_without_finish_fails_after_the_grace() {
    let (net, driver, mut coordinator) = shell();
    let began = Instant::now();
    runtime().block_on(net.fail_peer(1, "reset".into()));
    let waited = began.elapsed();
    assert!(waited >= PEER_LOSS_GRACE, "failed after {waited:?}");
    assert!(
        waited < PEER_LOSS_GRACE + Duration::from_secs(5),
        "{waited:?}"
    );
    match driver.try_recv() {
        Ok(NetEvent::Failed(DistError::WorkerLost {
            worker: 1, reason, ..
        })) => {
            assert!(reason.contains("reset"), "{reason}")
        }
        other => panic!("expected the loss of worker 1, got {other:?}"),
    }
    match coordinator.try_recv() {
        Ok(ToCoordinator::Failed(Failure::PeerLost { peer: 1, .. })) => {}
        other => panic!("expected a report of peer 1's loss, got {other:?}"),
    }
}

#[test]
fn a_peer_link_lost_after_finish_is_no_failure_at_once() {
    let (net, driver, _coordinator) = shell();
    net.finish();
    let began = Instant::now();
    runtime().block_on(net.fail_peer(1, "closed".into()));
    assert!(began.elapsed() < PEER_LOSS_GRACE, "no wait once finished");
    let events: Vec<NetEvent> = driver.try_iter().collect();
    assert!(
        matches!(events.as_slice(), [NetEvent::Finish]),
        "{events:?}"
    );
}

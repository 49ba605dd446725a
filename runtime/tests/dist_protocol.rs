//! Malformed or out-of-protocol halo frames from a peer close that connection and fail the
//! run with a protocol error naming the sender; nothing panics. The toy message's decoder
//! survives arbitrary bytes.

mod dist_common;

use std::time::Duration;

use dist_common::{gid, grid, run_cluster, Halo, Setup};
use grainflow_runtime::dist::wire::HaloWriter;
use grainflow_runtime::dist::{DistError, Fault, WireMessage};
use proptest::prelude::*;

const W: usize = 6;
const H: usize = 4;

/// Rows 0–1 on worker 0, rows 2–3 on worker 1.
fn halves() -> Vec<u32> {
    (0..W * H).map(|k| u32::from(k >= 2 * W)).collect()
}

/// Runs with worker 0 sending `payload` as a halo frame to worker 1 after step 5, and
/// checks that the run fails with a protocol error blaming worker 0 whose detail contains
/// `want`.
fn assert_refused(payload: Vec<u8>, want: &str) {
    let mut setup = Setup::new(2, 1, halves(), 300);
    setup.faults = vec![(0, Fault::Halo { after: 5, payload })];
    let ran = run_cluster(grid(W, H), setup);
    match &ran.outcome {
        Err(DistError::Protocol { peer, detail }) => {
            assert_eq!(peer, "worker 0");
            assert!(
                detail.contains("worker 1 refused data from worker 0"),
                "{detail}"
            );
            assert!(detail.contains(want), "{detail:?} should contain {want:?}");
        }
        other => panic!("expected a protocol error, got {other:?}"),
    }
    assert!(
        ran.elapsed < Duration::from_secs(10),
        "took {:?}",
        ran.elapsed
    );
    assert!(ran.workers.iter().all(Result::is_err), "{:?}", ran.workers);
}

#[test]
fn a_truncated_halo_frame_fails_the_run() {
    assert_refused(vec![1, 2, 3], "malformed halo frame");
}

#[test]
fn an_entry_running_past_the_end_fails_the_run() {
    let mut payload = 7u64.to_le_bytes().to_vec();
    payload.extend_from_slice(&gid(W, 0, 1).to_le_bytes());
    payload.extend_from_slice(&gid(W, 0, 2).to_le_bytes());
    payload.extend_from_slice(&u32::MAX.to_le_bytes());
    payload.extend_from_slice(&[0; 16]);
    assert_refused(payload, "truncated");
}

#[test]
fn a_message_between_non_neighbours_fails_the_run() {
    let mut frame = HaloWriter::new(7);
    let mut bytes = Vec::new();
    Halo {
        step: 7,
        values: vec![0.0; 4],
    }
    .encode(&mut bytes);
    // Cell (0, 0) on worker 0 is not a neighbour of (5, 3) on worker 1; a frame from
    // worker 0 carries as many messages as there are boundary pairs (6).
    for _ in 0..6 {
        frame
            .push(gid(W, 0, 0), gid(W, 5, 3), &bytes)
            .expect("push");
    }
    assert_refused(frame.finish(), "not its neighbour");
}

#[test]
fn a_frame_with_the_wrong_message_count_fails_the_run() {
    let mut frame = HaloWriter::new(7);
    let mut bytes = Vec::new();
    Halo {
        step: 7,
        values: vec![0.0; 4],
    }
    .encode(&mut bytes);
    frame
        .push(gid(W, 0, 1), gid(W, 0, 2), &bytes)
        .expect("push");
    assert_refused(frame.finish(), "1 messages, 6 expected");
}

#[test]
fn an_undecodable_message_fails_the_run() {
    let mut frame = HaloWriter::new(7);
    for x in 0..W {
        frame
            .push(gid(W, x, 1), gid(W, x, 2), &[0xff; 5])
            .expect("push");
    }
    assert_refused(frame.finish(), "message from");
}

#[test]
fn a_replayed_step_fails_the_run() {
    // Messages for step 2, long consumed, in an otherwise well-formed frame.
    let mut frame = HaloWriter::new(2);
    let mut bytes = Vec::new();
    Halo {
        step: 2,
        values: vec![0.0; 4],
    }
    .encode(&mut bytes);
    for x in 0..W {
        frame
            .push(gid(W, x, 1), gid(W, x, 2), &bytes)
            .expect("push");
    }
    assert_refused(frame.finish(), "outside the steps");
}

proptest! {
    #[test]
    fn toy_message_round_trips(step in any::<u64>(), values in proptest::collection::vec(any::<f64>(), 0..8)) {
        let m = Halo { step, values };
        let mut bytes = Vec::new();
        m.encode(&mut bytes);
        let back = Halo::decode(&bytes).unwrap();
        prop_assert_eq!(back.step, m.step);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(&back.values), bits(&m.values));
    }

    #[test]
    fn toy_message_decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..100)) {
        let _ = Halo::decode(&bytes);
    }
}

//! The messages between the coordinator and its workers, and how they become frames.
//!
//! Each direction has one enum, [`ToWorker`] and [`ToCoordinator`]. Small variants travel in
//! `FrameKind::Control` frames through [`crate::net::control`] (bincode, 1 MiB cap); bulky
//! ones (the job, actor snapshots, per-step reports, final states) in `FrameKind::Snapshot`
//! frames through [`crate::pack`] (bincode, capped by the frame limit). [`encode_to_worker`]
//! and [`encode_to_coordinator`] pick the kind; [`decode_to_worker`] and
//! [`decode_to_coordinator`] check that the variant matches the kind it came in, so a peer
//! cannot smuggle a bulky message past the control cap. Halo frames never go to the
//! coordinator.
//!
//! A run, as seen on one worker's control stream (the first stream of its connection to
//! the coordinator, opened by the handshake):
//!
//! ```text
//! worker                         coordinator
//!   Join { listen }        ->
//!                          <-    Welcome { node, heartbeat, failure_timeout }
//!                                 (once every worker has joined:)
//!                          <-    Assign(Assignment), Job(bytes), Actor(bytes) × n
//!   Ready                  ->     (its actors unpacked, its scheduler set up)
//!                          <-    Start                 (once every worker is ready)
//!                          <-    Horizon(step) …
//!   Steps([StepReport]) …  ->     (each step once all its actors did it, in order, a few
//!                                  steps per message)
//!   Final(FinalReport), Actor(bytes) × n ->
//!                          <-    Finish                (once every worker sent Final)
//! ```
//!
//! A run cut into segments (`Assignment::segment` steps each, the last one possibly
//! shorter) repeats the middle part at every segment boundary `at` but the last, where
//! actors may migrate between workers:
//!
//! ```text
//! worker                         coordinator
//!   Steps(..) … up to step at-1 ->
//!   SegmentDone(at, loads)  ->    (its actors frozen at `at`, each with its complete
//!                                  inbox for `at`: halos for `at` crossed as usual)
//!                          <-    Epoch(e, at, table)   (once every worker is done: the
//!                                  rebalance callback picked the new table)
//!   Migrant(e, a, ..) × out ->    (each actor that leaves it, with its inbox)
//!                          <-    Migrant(e, a, ..) × in (relayed from their old workers)
//!   Installed(e)            ->    (all its migrants in, next segment set up, new peers
//!                                  registered)
//!                          <-    Start                 (once every worker installed)
//! ```
//!
//! A boundary that is a checkpoint (`EpochTable::save`; the run is cut at every multiple of
//! `Assignment::checkpoint_every` too) adds one step to the epoch change: each worker first
//! sends a copy of every actor it froze (`Saved`, with its inbox, as a migrant), and the
//! coordinator hands the whole set to its checkpoint callback once every worker installed
//! the next segment, before it starts it. A run resumed from a checkpoint
//! (`Assignment::resume`) receives its actors as migrants of epoch 0 instead of `Actor`s.
//!
//! Epochs count from 0 (the initial placement) and grow by one per boundary; a worker
//! takes only the epoch after its own at the step it froze at, and only the migrants the
//! old and new tables send it; the coordinator relays only migrants of the current epoch
//! that leave their sender for another worker. Anything else is a protocol error. Since
//! no worker starts the next segment before every worker installed it, no halo of the new
//! epoch reaches a worker still in the old one; and since every actor froze with its
//! complete inbox, no halo of the old epoch is still in flight. The coordinator relays
//! migrants but still carries no halo traffic.
//!
//! Either side sends `Heartbeat` every `heartbeat` of silence; a side that hears nothing for
//! `failure_timeout` declares the other lost. A worker that fails sends `Failed`; the
//! coordinator stops the others with `Stop`.

use std::net::SocketAddr;
use std::ops::Range;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::actor::ActorId;
use crate::net::{control, Frame, FrameKind};

use super::stats::WorkerStats;

/// Node id a worker announces before the coordinator has given it one, and the
/// coordinator's own node id.
pub const UNASSIGNED_NODE: u32 = u32::MAX;

/// What a worker needs to run its share: placement, peers and the run's extent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// This worker's id (its index in `listen`).
    pub node: u32,
    /// Steps of the run.
    pub steps: Range<u64>,
    /// Steps below this may start before the first `Horizon` message.
    pub horizon: u64,
    /// Version of the location table (0: the initial placement).
    pub epoch: u64,
    /// Every actor of the run and the worker that runs it, by ascending actor id.
    pub table: Vec<(ActorId, u32)>,
    /// Where each worker accepts connections from its peers, by worker id.
    pub listen: Vec<SocketAddr>,
    /// How many `Actor` messages follow the job.
    pub actors: u32,
    /// Steps per load-balancing window (0: no migration).
    pub segment: u64,
    /// Steps between checkpoints (0: none): the run is also cut at their multiples, where
    /// every worker sends the coordinator a copy of each of its frozen actors.
    pub checkpoint_every: u64,
    /// The actors are resumed from a checkpoint: they come as `Migrant`s of epoch 0, frozen
    /// at `steps.start` with their inboxes for it, instead of `Actor`s.
    pub resume: bool,
}

/// A worker's actors all reached the end of a segment and are frozen there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentDone {
    /// The segment's end step (where its actors are frozen).
    pub end: u64,
    /// Compute time of each of its actors over the segment, by ascending id.
    pub actor_compute: Vec<(ActorId, Duration)>,
}

/// A new location table, from a segment boundary on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochTable {
    /// The table's version: the previous one plus one.
    pub epoch: u64,
    /// The step the actors are frozen at (the boundary).
    pub at: u64,
    /// Every actor of the run and the worker that runs it from `at`, by ascending id.
    pub table: Vec<(ActorId, u32)>,
    /// The boundary is a checkpoint: every worker sends a copy of each actor it froze
    /// (`Saved`) before anything else of the epoch change.
    pub save: bool,
}

/// A frozen actor moving to another worker at an epoch change, or a copy of one saved at a
/// checkpoint, or one resumed from a checkpoint at the start of a run.
///
/// The state is packed with [`crate::pack`]; the inbox uses the halo payload layout of
/// [`super::wire`] (step `at`, one entry per neighbour, `to` the actor), since actor
/// messages cross the network through [`super::WireMessage`], not serde.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Migrant {
    /// The epoch it moves in.
    pub epoch: u64,
    /// The actor's id.
    pub actor: ActorId,
    /// Its packed state.
    #[serde(with = "serde_bytes")]
    pub state: Vec<u8>,
    /// Its inbox for the boundary step, as a halo payload.
    #[serde(with = "serde_bytes")]
    pub inbox: Vec<u8>,
}

/// Most steps a worker gathers into one `Steps` message.
pub const STEPS_PER_MESSAGE: usize = 8;

/// One step completed by every actor of a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepReport {
    /// The step.
    pub step: u64,
    /// The reports of the actors that made one, packed with [`crate::pack`], by id.
    pub reports: Vec<(ActorId, Vec<u8>)>,
    /// The actors ended the run with this step ([`crate::StepOutput::finished`]).
    pub ends_run: bool,
}

/// A worker's last word after its actors completed the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinalReport {
    /// How many `Actor` messages (final snapshots) follow.
    pub actors: u32,
    /// Where the worker's time went.
    pub stats: WorkerStats,
}

/// Why a worker failed, as it reports it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Failure {
    /// One of its actors failed, panicked or broke the step contract.
    Actor {
        /// The actor.
        actor: ActorId,
        /// The step it was running.
        step: u64,
        /// What happened.
        message: String,
    },
    /// A peer worker sent it malformed or out-of-protocol data.
    Protocol {
        /// The offending peer ([`UNASSIGNED_NODE`]: the coordinator).
        peer: u32,
        /// What was wrong.
        detail: String,
    },
    /// Its connection with a peer worker failed.
    PeerLost {
        /// The peer.
        peer: u32,
        /// Why.
        reason: String,
    },
    /// It could not set up or run its share (bad snapshot, bad placement, network).
    Internal {
        /// What went wrong.
        detail: String,
    },
}

/// Messages from the coordinator to a worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ToWorker {
    /// The worker's id and the liveness rules, right after it joined.
    Welcome {
        /// The worker's id, in join order from 0.
        node: u32,
        /// Send a heartbeat after this much silence.
        heartbeat: Duration,
        /// Declare the coordinator lost after this much silence.
        failure_timeout: Duration,
    },
    /// The worker's share of the run (bulk).
    Assign(Assignment),
    /// The opaque job description (bulk).
    Job(#[serde(with = "serde_bytes")] Vec<u8>),
    /// One of the worker's actors, packed (bulk).
    Actor(#[serde(with = "serde_bytes")] Vec<u8>),
    /// Every worker is ready: run.
    Start,
    /// Steps below this may start (the reducer has caught up).
    Horizon(u64),
    /// The location table of the next segment (bulk).
    Epoch(EpochTable),
    /// An actor that comes to this worker, relayed from its old one (bulk).
    Migrant(Migrant),
    /// The run failed elsewhere: stop, send nothing more.
    Stop {
        /// Why the run stopped.
        reason: String,
    },
    /// Every worker finished: close the connections and return.
    Finish,
    /// Still here.
    Heartbeat,
}

/// Messages from a worker to the coordinator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ToCoordinator {
    /// A new worker and the address its peers reach it at.
    Join {
        /// Its peer endpoint's address (an unspecified IP means: the one seen by the
        /// coordinator).
        listen: SocketAddr,
    },
    /// Actors unpacked, ready to start.
    Ready,
    /// Consecutive steps done by all its actors, in order (bulk). A worker gathers the
    /// steps without reports (up to [`STEPS_PER_MESSAGE`]) into one message, so the
    /// control stream carries far fewer messages than steps.
    Steps(Vec<StepReport>),
    /// All steps done; final snapshots follow (bulk).
    Final(FinalReport),
    /// One final actor snapshot, packed (bulk).
    Actor(#[serde(with = "serde_bytes")] Vec<u8>),
    /// Its actors are frozen at the end of a segment (bulk).
    SegmentDone(SegmentDone),
    /// An actor that leaves it at the current epoch change (bulk).
    Migrant(Migrant),
    /// A copy of one of its frozen actors, at a checkpoint boundary (bulk).
    Saved(Migrant),
    /// Its migrants arrived and the next segment is set up, for this epoch.
    Installed(u64),
    /// It failed and stops.
    Failed(Failure),
    /// Still here.
    Heartbeat,
}

/// Why a frame is not a valid protocol message.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// The payload does not decode.
    #[error("undecodable {kind:?} frame: {detail}")]
    Undecodable {
        /// The frame's kind.
        kind: FrameKind,
        /// The decoder's complaint.
        detail: String,
    },
    /// The frame's kind is not one this stream carries, or does not match the message.
    #[error("unexpected {0:?} frame")]
    Kind(FrameKind),
    /// The message could not be encoded.
    #[error("cannot encode a message: {0}")]
    Encode(String),
}

/// Messages that travel in bulk (`Snapshot`) frames.
trait Bulky {
    fn is_bulk(&self) -> bool;
}

impl Bulky for ToWorker {
    fn is_bulk(&self) -> bool {
        matches!(
            self,
            Self::Assign(_) | Self::Job(_) | Self::Actor(_) | Self::Epoch(_) | Self::Migrant(_)
        )
    }
}

impl Bulky for ToCoordinator {
    fn is_bulk(&self) -> bool {
        matches!(
            self,
            Self::Steps(_)
                | Self::Final(_)
                | Self::Actor(_)
                | Self::SegmentDone(_)
                | Self::Migrant(_)
                | Self::Saved(_)
        )
    }
}

fn encode_any<T: Serialize + Bulky>(message: &T) -> Result<(FrameKind, Vec<u8>), CodecError> {
    if message.is_bulk() {
        let bytes = crate::pack(message).map_err(|e| CodecError::Encode(e.to_string()))?;
        Ok((FrameKind::Snapshot, bytes))
    } else {
        let bytes = control::encode(message).map_err(|e| CodecError::Encode(e.to_string()))?;
        Ok((FrameKind::Control, bytes))
    }
}

fn decode_any<T: serde::de::DeserializeOwned + Bulky>(frame: &Frame) -> Result<T, CodecError> {
    let undecodable = |detail: String| CodecError::Undecodable {
        kind: frame.kind,
        detail,
    };
    let (message, bulk): (T, bool) = match frame.kind {
        FrameKind::Control => (
            control::decode(&frame.payload).map_err(|e| undecodable(e.to_string()))?,
            false,
        ),
        FrameKind::Snapshot => (
            crate::unpack(&frame.payload).map_err(|e| undecodable(e.to_string()))?,
            true,
        ),
        other => return Err(CodecError::Kind(other)),
    };
    if message.is_bulk() != bulk {
        return Err(CodecError::Kind(frame.kind));
    }
    Ok(message)
}

/// The frame kind and payload of a message to a worker.
pub fn encode_to_worker(message: &ToWorker) -> Result<(FrameKind, Vec<u8>), CodecError> {
    encode_any(message)
}

/// The frame kind and payload of a message to the coordinator.
pub fn encode_to_coordinator(message: &ToCoordinator) -> Result<(FrameKind, Vec<u8>), CodecError> {
    encode_any(message)
}

/// A message to a worker from a received frame; malformed input is an error, never a panic.
pub fn decode_to_worker(frame: &Frame) -> Result<ToWorker, CodecError> {
    decode_any(frame)
}

/// A message to the coordinator from a received frame; malformed input is an error.
pub fn decode_to_coordinator(frame: &Frame) -> Result<ToCoordinator, CodecError> {
    decode_any(frame)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame((kind, payload): (FrameKind, Vec<u8>)) -> Frame {
        Frame {
            kind,
            payload: payload.into(),
        }
    }

    #[test]
    fn messages_round_trip_in_their_kind() {
        let assign = ToWorker::Assign(Assignment {
            node: 1,
            steps: 3..9,
            horizon: 259,
            epoch: 0,
            table: vec![(1, 0), (4, 1)],
            listen: vec!["127.0.0.1:4000".parse().unwrap(); 2],
            actors: 1,
            segment: 7,
            checkpoint_every: 5,
            resume: true,
        });
        let (kind, bytes) = encode_to_worker(&assign).unwrap();
        assert_eq!(kind, FrameKind::Snapshot);
        assert_eq!(decode_to_worker(&frame((kind, bytes))).unwrap(), assign);
        let stop = ToWorker::Stop {
            reason: "worker 2 lost".into(),
        };
        let (kind, bytes) = encode_to_worker(&stop).unwrap();
        assert_eq!(kind, FrameKind::Control);
        assert_eq!(decode_to_worker(&frame((kind, bytes))).unwrap(), stop);
        let failed = ToCoordinator::Failed(Failure::PeerLost {
            peer: 3,
            reason: "timeout".into(),
        });
        let encoded = frame(encode_to_coordinator(&failed).unwrap());
        assert_eq!(decode_to_coordinator(&encoded).unwrap(), failed);
        let migrant = Migrant {
            epoch: 3,
            actor: 7,
            state: vec![1, 2],
            inbox: vec![3],
        };
        let (kind, bytes) =
            encode_to_coordinator(&ToCoordinator::Migrant(migrant.clone())).unwrap();
        assert_eq!(kind, FrameKind::Snapshot);
        let back = decode_to_coordinator(&frame((kind, bytes))).unwrap();
        assert_eq!(back, ToCoordinator::Migrant(migrant));
        let (kind, _) = encode_to_coordinator(&ToCoordinator::Installed(3)).unwrap();
        assert_eq!(kind, FrameKind::Control);
    }

    #[test]
    fn a_bulky_message_in_a_control_frame_is_refused() {
        let (_, bytes) = encode_to_worker(&ToWorker::Job(vec![1, 2, 3])).unwrap();
        let wrong = Frame {
            kind: FrameKind::Control,
            payload: bytes.into(),
        };
        assert!(decode_to_worker(&wrong).is_err());
        let halo = Frame {
            kind: FrameKind::Halo,
            payload: Default::default(),
        };
        assert!(matches!(
            decode_to_coordinator(&halo),
            Err(CodecError::Kind(FrameKind::Halo))
        ));
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(
            bulk in any::<bool>(),
            payload in proptest::collection::vec(any::<u8>(), 0..200),
        ) {
            let kind = if bulk { FrameKind::Snapshot } else { FrameKind::Control };
            let f = Frame { kind, payload: payload.into() };
            let _ = decode_to_worker(&f);
            let _ = decode_to_coordinator(&f);
        }
    }
}

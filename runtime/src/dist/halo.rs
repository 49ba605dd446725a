//! A worker's halo traffic on the compute side: batching outgoing messages into one frame
//! per peer worker and step ([`Batcher`]), and delivering incoming frames into the
//! scheduler ([`Inbound`]).
//!
//! Outgoing: a compute thread that finishes a step encodes its messages for remote
//! neighbours, each into its own entry buffer ([`encode_entry`]), and adds them to the open
//! batch of each destination worker for that step. A batch is complete when every local
//! actor with a neighbour on that worker has contributed; its entries are then ordered by
//! `(from, to)` and queued for the network thread as the pieces of one frame (the step, then
//! the entries), which quinn takes without the payload being copied into one buffer. The
//! queue per peer is bounded ([`HALO_QUEUE`] frames): by the dataflow rule a worker cannot
//! produce frames for a peer more than about two steps ahead of it, so the bound is never
//! the limit in practice, and the network thread awaits QUIC's flow control before taking
//! the next frame, so send buffers stay bounded.
//!
//! Incoming: the network thread cuts a frame up ([`super::wire::parse_halo`]) and hands the
//! entries to [`Inbound::deliver`], which checks that the frame holds exactly one message for
//! every neighbour pair between the two workers, decodes each message and delivers it with
//! the scheduler's checks (neighbour, step window, no duplicate).

use std::collections::{BTreeMap, HashMap};
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Instant;

use tokio::sync::mpsc::Sender;

use crate::actor::{Actor, ActorId};
use crate::exec::{Outlet, Shared};

use super::wire::{encode_entry, HaloEntry, WireMessage, HALO_HEADER_BYTES};

/// A halo frame's payload as its pieces (the step, then the entries), laid end to end on
/// the wire.
pub(crate) type FramePieces = Vec<Vec<u8>>;

/// Frames queued per peer before a compute thread waits for the network thread.
pub(crate) const HALO_QUEUE: usize = 4;

/// One peer worker as seen by the batcher.
pub(crate) struct PeerOut {
    /// The peer's worker id.
    pub(crate) node: u32,
    /// Local actors with at least one neighbour on that peer.
    pub(crate) contributors: usize,
    /// Where complete frames go (to the peer's writer task), as the pieces of their payload.
    pub(crate) frames: Sender<FramePieces>,
}

/// An open batch: contributions still missing and the encoded messages so far.
struct Batch {
    left: usize,
    entries: Vec<(ActorId, ActorId, Vec<u8>)>,
}

/// Everything the batcher's lock guards.
struct Open {
    /// Per peer (same order as `peers`): open batches by step.
    batches: Vec<BTreeMap<u64, Batch>>,
    /// Payload bytes sent per step, from the run's first step.
    bytes: Vec<u64>,
}

/// The outlet of a worker's scheduler: batches remote messages per peer and step.
pub(crate) struct Batcher<M> {
    first: u64,
    /// Steps of the run (the most `Open::bytes` counts).
    steps: u64,
    peers: Vec<PeerOut>,
    index: HashMap<u32, usize>,
    open: Mutex<Open>,
    /// Nanoseconds spent encoding and batching.
    nanos: AtomicU64,
    _message: PhantomData<fn(M) -> M>,
}

impl<M> Batcher<M> {
    /// A batcher for a run of `steps` steps from `first`, sending to `peers`.
    pub(crate) fn new(first: u64, steps: u64, peers: Vec<PeerOut>) -> Self {
        let index = peers.iter().enumerate().map(|(k, p)| (p.node, k)).collect();
        let open = Open {
            batches: peers.iter().map(|_| BTreeMap::new()).collect(),
            // Grown as steps complete: a run its actors end early may be planned far longer.
            bytes: Vec::new(),
        };
        Self {
            first,
            steps,
            peers,
            index,
            open: Mutex::new(open),
            nanos: AtomicU64::new(0),
            _message: PhantomData,
        }
    }

    /// Halo payload bytes sent per step, and the time spent batching.
    pub(crate) fn totals(&self) -> (Vec<u64>, std::time::Duration) {
        let open = self.open.lock().unwrap_or_else(PoisonError::into_inner);
        let nanos = self.nanos.load(Ordering::Relaxed);
        (open.bytes.clone(), std::time::Duration::from_nanos(nanos))
    }

    /// A sender to the first peer's queue (fault injection).
    pub(crate) fn first_peer(&self) -> Option<(u32, Sender<FramePieces>)> {
        self.peers.first().map(|p| (p.node, p.frames.clone()))
    }
}

impl<M: WireMessage> Outlet<M> for Batcher<M> {
    fn send(&self, from: ActorId, step: u64, messages: Vec<(u32, ActorId, M)>) {
        let began = Instant::now();
        let mut encoded: Vec<(usize, ActorId, Vec<u8>)> = Vec::with_capacity(messages.len());
        for (node, to, message) in messages {
            let Some(&k) = self.index.get(&node) else {
                unreachable!("grainflow-runtime bug: message for worker {node}, not a peer")
            };
            match encode_entry(from, to, &message) {
                Ok(bytes) => encoded.push((k, to, bytes)),
                Err(err) => {
                    // The receiver will see the frame short of this message and fail the run.
                    tracing::error!(from, to, "halo message dropped: {err}");
                }
            }
        }
        encoded.sort_by_key(|(k, to, _)| (*k, *to));
        let mut complete = Vec::new();
        {
            let mut open = self.open.lock().unwrap_or_else(PoisonError::into_inner);
            let mut last = None;
            for (k, to, bytes) in encoded {
                let contributors = self.peers[k].contributors;
                let batch = open.batches[k].entry(step).or_insert_with(|| Batch {
                    left: contributors,
                    entries: Vec::new(),
                });
                batch.entries.push((from, to, bytes));
                if last != Some(k) {
                    // One contribution per peer per call (the list is sorted by peer).
                    batch.left -= 1;
                    last = Some(k);
                }
            }
            for k in 0..self.peers.len() {
                if open.batches[k].get(&step).is_some_and(|b| b.left == 0) {
                    if let Some(batch) = open.batches[k].remove(&step) {
                        let size: usize = batch.entries.iter().map(|(_, _, b)| b.len()).sum();
                        let offset = step - self.first;
                        if let Some(s) =
                            usize::try_from(offset).ok().filter(|_| offset < self.steps)
                        {
                            if open.bytes.len() <= s {
                                open.bytes.resize(s + 1, 0);
                            }
                            open.bytes[s] += (HALO_HEADER_BYTES + size) as u64;
                        }
                        complete.push((k, batch));
                    }
                }
            }
        }
        for (k, mut batch) in complete {
            batch.entries.sort_by_key(|(from, to, _)| (*from, *to));
            let mut pieces = Vec::with_capacity(batch.entries.len() + 1);
            pieces.push(step.to_le_bytes().to_vec());
            pieces.extend(batch.entries.into_iter().map(|(_, _, bytes)| bytes));
            // An error means the network thread is gone: the run is stopping anyway.
            let _ = self.peers[k].frames.blocking_send(pieces);
        }
        let spent = u64::try_from(began.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.nanos.fetch_add(spent, Ordering::Relaxed);
    }
}

/// What the network thread calls into on a worker, whatever the actor type.
pub(crate) trait HaloSink: Send + Sync {
    /// Delivers the entries of one halo frame for `step` from worker `peer`.
    fn deliver(&self, peer: u32, step: u64, entries: &[HaloEntry<'_>]) -> Result<(), String>;
    /// Lets steps below `horizon` start.
    fn advance_horizon(&self, horizon: u64);
    /// Stops the compute threads (the run failed).
    fn halt(&self);
}

/// The worker's [`HaloSink`]: decodes messages and feeds the scheduler.
pub(crate) struct Inbound<A: Actor> {
    /// The worker's scheduler.
    pub(crate) shared: Arc<Shared<A>>,
    /// Per peer: how many messages one frame from it carries (neighbour pairs).
    pub(crate) expected: HashMap<u32, usize>,
}

impl<A: Actor> HaloSink for Inbound<A>
where
    A::Message: WireMessage,
{
    fn deliver(&self, peer: u32, step: u64, entries: &[HaloEntry<'_>]) -> Result<(), String> {
        let Some(&want) = self.expected.get(&peer) else {
            return Err(format!(
                "halo frame from worker {peer}, which has no neighbour here"
            ));
        };
        if entries.len() != want {
            return Err(format!(
                "halo frame for step {step} with {} messages, {want} expected",
                entries.len()
            ));
        }
        for e in entries {
            let message = A::Message::decode(e.bytes).map_err(|err| {
                format!("message from {} to {} for step {step}: {err}", e.from, e.to)
            })?;
            self.shared
                .deliver_remote(peer, e.from, e.to, step, message)?;
        }
        Ok(())
    }

    fn advance_horizon(&self, horizon: u64) {
        self.shared.advance_horizon(horizon);
    }

    fn halt(&self) {
        self.shared.halt();
    }
}

//! A worker's segments: setting up one segment's scheduler and halo plumbing, and the
//! segment boundary (freezing, sending and receiving migrants, the new location table).
//!
//! A run cut into segments runs each one as its own [`Shared`] with its own [`Batcher`]
//! and [`Inbound`] sink. Connections to peers outlive segments: the frame queue of a peer
//! (its `Sender`) is kept in [`RunState::links`] from the first segment that links the two
//! workers to the end of the run, and a segment that links them for the first time hands
//! the queue's receiving end to the network thread, which dials or accepts the peer.
//!
//! At a boundary `at`, the worker waits (bounded) until every actor holds its complete
//! inbox for `at` (halos for `at` cross as usual), freezes them, reports `SegmentDone`,
//! takes the coordinator's next epoch, sends the actors that leave it and waits for those
//! that come (see [`super::protocol`] for the flow and its checks).

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::sync::mpsc::TryRecvError;
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tokio::sync::mpsc::{Receiver, Sender};

use crate::actor::{Actor, ActorId, Inbox};
use crate::exec::{Link, Shared, Topology};

use super::error::DistError;
use super::halo::{Batcher, FramePieces, Inbound, PeerOut, HALO_QUEUE};
use super::protocol::{
    Assignment, EpochTable, Failure, Migrant, SegmentDone, ToCoordinator, UNASSIGNED_NODE,
};
use super::wire::{parse_halo, HaloWriter, WireMessage};
use super::worker::{exec_error, Fault, Worker};
use super::worker_shell::{NetEvent, ShellCmd};

/// The least a worker waits, after its compute pool ended, for the halos of a segment's
/// end step (a peer may still be computing its last step); see [`boundary_wait`].
pub(crate) const MIN_BOUNDARY_WAIT: Duration = Duration::from_secs(10);

/// How long a worker waits for the halos of a segment's end step: ten failure timeouts, at
/// least [`MIN_BOUNDARY_WAIT`]. A lost peer is detected sooner, by the network thread.
pub(crate) fn boundary_wait(failure_timeout: Duration) -> Duration {
    failure_timeout.saturating_mul(10).max(MIN_BOUNDARY_WAIT)
}

/// Where a run is cut into segments: load-balancing windows of `segment` steps from the
/// run's first step `origin`, and checkpoints at every multiple of `checkpoint` (0: none of
/// either kind). A run over `..end` that writes checkpoints also cuts at `end - 1`, before
/// its last step (which only completes the velocities): the checkpoint there is the one a
/// finished run keeps, from which a longer run continues.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Cuts {
    /// The run's first step, where windows start.
    pub origin: u64,
    /// Steps per load-balancing window (0: no windows).
    pub segment: u64,
    /// Steps between checkpoints (0: no checkpoints).
    pub checkpoint: u64,
}

impl Cuts {
    /// The end of the segment starting at `start` of a run ending at `end`: the next cut of
    /// either kind, or `end`.
    pub fn next(&self, start: u64, end: u64) -> u64 {
        let window = match self.segment {
            0 => end,
            w => {
                let k = start.saturating_sub(self.origin) / w + 1;
                self.origin.saturating_add(k.saturating_mul(w))
            }
        };
        window
            .min(next_checkpoint(start, self.checkpoint, end))
            .min(end)
            .max(start)
    }

    /// Whether the boundary at `at` ends a load-balancing window.
    pub fn is_window(&self, at: u64) -> bool {
        self.segment > 0 && at > self.origin && (at - self.origin) % self.segment == 0
    }

    /// Whether the boundary at `at`, in a run ending at `end`, is a checkpoint.
    pub fn is_checkpoint(&self, at: u64, end: u64) -> bool {
        self.checkpoint > 0 && at > 0 && at < end && (at % self.checkpoint == 0 || at + 1 == end)
    }
}

/// The first checkpoint step after `at` for checkpoints every `every` steps (0: none) in a
/// run ending at `end`: the next multiple of `every`, else the run's last step `end - 1`
/// (where a finished run's checkpoint is taken), else `end`.
pub fn next_checkpoint(at: u64, every: u64, end: u64) -> u64 {
    if every == 0 {
        return end;
    }
    let last = end.saturating_sub(1);
    if at >= last {
        return end;
    }
    (at / every)
        .saturating_add(1)
        .saturating_mul(every)
        .min(last)
}

/// What a worker keeps across the segments of a run.
pub(crate) struct RunState {
    /// The current epoch of the location table.
    pub(crate) epoch: u64,
    /// The current location table, by ascending actor id.
    pub(crate) table: Vec<(ActorId, u32)>,
    /// Frame queues of the peers linked so far (kept until the run ends).
    pub(crate) links: BTreeMap<u32, Sender<FramePieces>>,
    /// The worker's emulated slowdown factor (see `WorkerConfig::slowdown`).
    pub(crate) slowdown: f64,
}

impl RunState {
    /// The state at the start of a run.
    pub(crate) fn new(a: &Assignment) -> Self {
        Self {
            epoch: a.epoch,
            table: a.table.clone(),
            links: BTreeMap::new(),
            slowdown: 1.0,
        }
    }

    /// The worker of actor `id` in the current table.
    pub(crate) fn locate(&self, id: ActorId) -> Option<u32> {
        locate(&self.table, id)
    }
}

/// The worker of `id` in `table` (sorted by id).
fn locate(table: &[(ActorId, u32)], id: ActorId) -> Option<u32> {
    let k = table.binary_search_by_key(&id, |(a, _)| *a).ok()?;
    Some(table[k].1)
}

/// One segment's scheduler and halo plumbing on a worker.
pub(crate) struct SegmentRun<A: Actor> {
    /// The scheduler.
    pub(crate) shared: Arc<Shared<A>>,
    /// The outlet of remote messages.
    pub(crate) batcher: Batcher<A::Message>,
    /// Where the network thread delivers halo frames.
    pub(crate) sink: Arc<Inbound<A>>,
    /// Queues of peers linked for the first time (to hand to the network thread).
    pub(crate) new_peers: Vec<(u32, Receiver<FramePieces>)>,
    /// Number of local actors.
    pub(crate) count: usize,
}

/// Sets up the segment `steps` of worker `node` for `actors` (sorted by id; with their
/// inboxes for `steps.start` when resuming), placed by `run.table`. `last`: the run ends
/// with this segment (no halos for its end step).
pub(crate) fn build_segment<A>(
    node: u32,
    actors: Vec<A>,
    inboxes: Option<Vec<Inbox<A::Message>>>,
    steps: Range<u64>,
    horizon: u64,
    last: bool,
    run: &mut RunState,
) -> Result<SegmentRun<A>, DistError>
where
    A: Actor,
    A::Message: WireMessage,
{
    let topo =
        Topology::partial(&actors, node, |id| run.locate(id)).map_err(DistError::Topology)?;
    let count = topo.len();
    // Per peer: neighbour pairs (messages per frame) and local actors that contribute.
    let mut pairs: BTreeMap<u32, (usize, usize)> = BTreeMap::new();
    // An empty run exchanges nothing: no peer links then.
    let linked = if steps.is_empty() { 0 } else { count };
    for i in 0..linked {
        let mut seen = Vec::new();
        for link in topo.links(i) {
            if let Link::Remote { node } = *link {
                let entry = pairs.entry(node).or_default();
                entry.0 += 1;
                if !seen.contains(&node) {
                    seen.push(node);
                    entry.1 += 1;
                }
            }
        }
    }
    let mut outs = Vec::new();
    let mut new_peers = Vec::new();
    for (&peer, &(_, contributors)) in &pairs {
        let frames = match run.links.get(&peer) {
            Some(frames) => frames.clone(),
            None => {
                let (frames, queue) = tokio::sync::mpsc::channel(HALO_QUEUE);
                run.links.insert(peer, frames.clone());
                new_peers.push((peer, queue));
                frames
            }
        };
        outs.push(PeerOut {
            node: peer,
            contributors,
            frames,
        });
    }
    // One more step of halo bytes when the segment sends those of its end step.
    let span = steps.end.saturating_sub(steps.start) + u64::from(!last);
    let batcher = Batcher::<A::Message>::new(steps.start, span, outs);
    let shared = match inboxes {
        None => Shared::new(actors, topo, steps, horizon),
        Some(inboxes) => Shared::resume(actors, inboxes, topo, steps, horizon)
            .map_err(|detail| DistError::Topology(format!("resuming a segment: {detail}")))?,
    };
    // Actors may end the run in any segment (adaptive steps): the worker then finishes
    // instead of freezing them.
    let shared = if last { shared } else { shared.into_segment() };
    let shared = shared.allowing_early_end();
    let shared = Arc::new(shared.with_slowdown(run.slowdown));
    let expected = pairs.iter().map(|(&n, &(p, _))| (n, p)).collect();
    let sink = Arc::new(Inbound {
        shared: shared.clone(),
        expected,
    });
    Ok(SegmentRun {
        shared,
        batcher,
        sink,
        new_peers,
        count,
    })
}

/// Frozen actors, each with its inbox, by ascending id.
type FrozenList<A> = Vec<(A, Inbox<<A as Actor>::Message>)>;

/// Frozen actors and their inboxes, by ascending id.
type Thawed<A> = (Vec<A>, Vec<Inbox<<A as Actor>::Message>>);

impl Worker {
    /// A protocol violation by the coordinator (a stale epoch, an unexpected migrant):
    /// reported to it, and returned.
    pub(crate) fn coordinator_error(&self, detail: String) -> DistError {
        let detail = format!("worker {}: {detail}", self.node());
        self.net.report(Failure::Protocol {
            peer: UNASSIGNED_NODE,
            detail: detail.clone(),
        });
        DistError::Protocol {
            peer: "the coordinator".into(),
            detail,
        }
    }

    /// Waits until every actor of the segment that ended at `end` holds its complete
    /// inbox for `end`, freezes them and reports `SegmentDone`. Returns the actors with
    /// their inboxes, by ascending id.
    pub(crate) fn freeze_segment<A: Actor>(
        &self,
        shared: &Shared<A>,
        end: u64,
    ) -> Result<FrozenList<A>, DistError> {
        let wait = boundary_wait(self.net.failure_timeout());
        let deadline = Instant::now() + wait;
        while !shared.wait_next_inboxes(Duration::from_millis(50)) {
            if shared.is_closed() {
                // The network thread halted the run: its failure is on the way.
                return Err(self.next_event().err().unwrap_or_else(|| {
                    DistError::Shell("compute halted without a failure".into())
                }));
            }
            match self.events.try_recv() {
                Ok(NetEvent::Failed(err)) => return Err(err),
                Ok(other) => {
                    let detail = format!("sent {other:?} before the segment ending at {end}");
                    return Err(self.coordinator_error(detail));
                }
                Err(TryRecvError::Empty) => {}
                Err(TryRecvError::Disconnected) => {
                    return Err(DistError::Shell("the network thread stopped".into()))
                }
            }
            if Instant::now() >= deadline {
                return Err(DistError::Worker {
                    worker: self.node(),
                    detail: format!(
                        "the halos for step {end} were still incomplete after {:.1} s",
                        wait.as_secs_f64()
                    ),
                });
            }
        }
        let (frozen, actor_compute) = shared.finish_frozen().map_err(exec_error)?;
        let mut actors = Vec::with_capacity(frozen.len());
        for (actor, inbox) in frozen {
            let Some(inbox) = inbox else {
                let detail = format!("actor {} froze without its inbox for {end}", actor.id());
                return Err(DistError::Topology(detail));
            };
            actors.push((actor, inbox));
        }
        self.send(ToCoordinator::SegmentDone(SegmentDone {
            end,
            actor_compute,
        }))?;
        Ok(actors)
    }

    /// The epoch change at step `at`: takes the next location table, sends the actors that
    /// leave this worker to the coordinator, and receives those that come. Returns the
    /// actors of the next segment with their inboxes for `at`, by ascending id; `None` if
    /// the coordinator finished the run instead (its actors ended it within the segment, on
    /// other workers, while this one held none).
    pub(crate) fn migrate<A>(
        &self,
        frozen: FrozenList<A>,
        at: u64,
        run: &mut RunState,
    ) -> Result<Option<Thawed<A>>, DistError>
    where
        A: Actor,
        A::Message: WireMessage,
    {
        let next = match self.next_event()? {
            NetEvent::Epoch(next) => next,
            // The other workers' actors ended the run in the segment (this worker ran none).
            NetEvent::Finish if frozen.is_empty() => return Ok(None),
            other => {
                let detail = format!("sent {other:?} where the epoch table for {at} was due");
                return Err(self.coordinator_error(detail));
            }
        };
        self.check_epoch(&next, at, run)
            .map_err(|detail| self.coordinator_error(detail))?;
        let (node, epoch) = (self.node(), next.epoch);
        if next.save {
            // A checkpoint: a copy of every frozen actor first, the leaving ones included.
            for (actor, inbox) in &frozen {
                self.send(ToCoordinator::Saved(to_migrant(epoch, at, actor, inbox)?))?;
            }
        }
        let mut actors = Vec::with_capacity(frozen.len());
        let mut left = 0usize;
        for (actor, inbox) in frozen {
            if locate(&next.table, actor.id()) == Some(node) {
                actors.push((actor, inbox));
                continue;
            }
            let migrant = to_migrant(epoch, at, &actor, &inbox)?;
            self.send(ToCoordinator::Migrant(migrant))?;
            left += 1;
        }
        if self.faults.contains(&Fault::CrashInMigration { epoch }) {
            tracing::warn!(worker = node, epoch, "injecting a crash in a migration");
            let _ = self.cmds.send(ShellCmd::Crash);
            return Err(DistError::Shell("crashed by fault injection".into()));
        }
        let mut expected: BTreeSet<ActorId> = next
            .table
            .iter()
            .filter(|&&(id, w)| w == node && run.locate(id) != Some(node))
            .map(|&(id, _)| id)
            .collect();
        tracing::debug!(
            worker = node,
            epoch,
            at,
            leaving = left,
            coming = expected.len(),
            "epoch change"
        );
        while !expected.is_empty() {
            let migrant = match self.next_event()? {
                NetEvent::Migrant(m) => m,
                other => {
                    let detail = format!("sent {other:?} while {} migrants were due", {
                        expected.len()
                    });
                    return Err(self.coordinator_error(detail));
                }
            };
            if migrant.epoch != epoch {
                let detail = format!(
                    "migrant of actor {} for epoch {}, during epoch {epoch}",
                    migrant.actor, migrant.epoch
                );
                return Err(self.coordinator_error(detail));
            }
            if !expected.remove(&migrant.actor) {
                let detail = format!(
                    "migrant for actor {}, which worker {node} does not expect in epoch {epoch}",
                    migrant.actor
                );
                return Err(self.coordinator_error(detail));
            }
            let arrived = thaw::<A>(&migrant, at).map_err(|detail| {
                self.coordinator_error(format!("migrant for actor {}: {detail}", migrant.actor))
            })?;
            actors.push(arrived);
        }
        run.epoch = epoch;
        run.table = next.table;
        actors.sort_by_key(|(a, _)| a.id());
        Ok(Some(actors.into_iter().unzip()))
    }

    /// Checks a new location table against the current one: the next epoch, at the step
    /// this worker froze at, for the same actors, on workers of the run.
    fn check_epoch(&self, next: &EpochTable, at: u64, run: &RunState) -> Result<(), String> {
        if next.epoch != run.epoch.saturating_add(1) {
            return Err(format!(
                "epoch {} where epoch {} was due (stale or forged)",
                next.epoch,
                run.epoch.saturating_add(1)
            ));
        }
        if next.at != at {
            return Err(format!(
                "epoch {} at step {}, but the segment ended at {at}",
                next.epoch, next.at
            ));
        }
        let same_ids = next.table.len() == run.table.len()
            && next.table.iter().zip(&run.table).all(|(n, o)| n.0 == o.0);
        if !same_ids {
            return Err(format!("epoch {} has a table of other actors", next.epoch));
        }
        let workers = self.assignment.listen.len();
        if let Some(&(id, w)) = next.table.iter().find(|(_, w)| *w as usize >= workers) {
            return Err(format!(
                "epoch {} places actor {id} on worker {w} of {workers}",
                next.epoch
            ));
        }
        Ok(())
    }
}

/// An actor frozen at step `at` with its `inbox` for it, as a migrant of `epoch`.
pub(crate) fn to_migrant<A>(
    epoch: u64,
    at: u64,
    actor: &A,
    inbox: &Inbox<A::Message>,
) -> Result<Migrant, DistError>
where
    A: Actor,
    A::Message: WireMessage,
{
    let id = actor.id();
    let mut writer = HaloWriter::new(at);
    let mut bytes = Vec::new();
    for (from, message) in inbox {
        bytes.clear();
        message.encode(&mut bytes);
        writer
            .push(*from, id, &bytes)
            .map_err(|e| DistError::Topology(format!("actor {id}'s inbox: {e}")))?;
    }
    Ok(Migrant {
        epoch,
        actor: id,
        state: crate::pack(actor)?,
        inbox: writer.finish(),
    })
}

/// A migrant's actor and inbox, checked: its state decodes to the actor it claims, and its
/// inbox is for step `at` and addressed to it (the scheduler checks senders on resume).
pub(crate) fn thaw<A>(migrant: &Migrant, at: u64) -> Result<(A, Inbox<A::Message>), String>
where
    A: Actor,
    A::Message: WireMessage,
{
    let actor: A = crate::unpack(&migrant.state).map_err(|e| e.to_string())?;
    if actor.id() != migrant.actor {
        return Err(format!("the state is that of actor {}", actor.id()));
    }
    let (step, entries) = parse_halo(&migrant.inbox).map_err(|e| format!("inbox: {e}"))?;
    if step != at {
        return Err(format!("inbox for step {step}, not {at}"));
    }
    let mut inbox = Vec::with_capacity(entries.len());
    for e in entries {
        if e.to != migrant.actor {
            return Err(format!("inbox holds a message for actor {}", e.to));
        }
        let message = A::Message::decode(e.bytes)
            .map_err(|err| format!("inbox message from {}: {err}", e.from))?;
        inbox.push((e.from, message));
    }
    Ok((actor, inbox))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_cover_the_run() {
        let windows = |segment| Cuts {
            origin: 0,
            segment,
            checkpoint: 0,
        };
        assert_eq!(windows(0).next(0, 40), 40);
        assert_eq!(windows(7).next(0, 40), 7);
        assert_eq!(windows(7).next(35, 40), 40);
        assert_eq!(windows(7).next(40, 40), 40);
        assert_eq!(windows(7).next(5, 5), 5);
    }

    #[test]
    fn checkpoints_and_windows_interleave() {
        let cuts = Cuts {
            origin: 3,
            segment: 10,
            checkpoint: 6,
        };
        let mut at = 3;
        let mut ends = Vec::new();
        while at < 40 {
            at = cuts.next(at, 40);
            ends.push(at);
        }
        // Windows at 13, 23, 33; checkpoints at 6, 12, …, 36 and 39 (the last step).
        assert_eq!(ends, [6, 12, 13, 18, 23, 24, 30, 33, 36, 39, 40]);
        let windows: Vec<u64> = ends
            .iter()
            .copied()
            .filter(|&e| cuts.is_window(e))
            .collect();
        assert_eq!(windows, [13, 23, 33]);
        let saved: Vec<u64> = ends
            .iter()
            .copied()
            .filter(|&e| cuts.is_checkpoint(e, 40))
            .collect();
        assert_eq!(saved, [6, 12, 18, 24, 30, 36, 39]);
        assert!(cuts.is_checkpoint(36, 37), "the run's last step");
        assert!(!cuts.is_checkpoint(37, 37), "the run's end");
        assert!(!cuts.is_checkpoint(0, 37), "the run's start");
        assert_eq!(next_checkpoint(30, 6, 37), 36);
        assert_eq!(next_checkpoint(36, 6, 37), 37);
        assert_eq!(next_checkpoint(29, 6, 37), 30);
        assert_eq!(
            next_checkpoint(31, 6, 35),
            34,
            "the last step before the multiple"
        );
        assert_eq!(next_checkpoint(0, 0, 35), 35, "no checkpoints");
        assert_eq!(next_checkpoint(0, 6, 1), 1, "a run of its last step only");
    }
}

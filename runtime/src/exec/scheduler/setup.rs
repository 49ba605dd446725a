//! Setting up a run's shared state: fresh actors (every `start` queued) or frozen ones
//! resumed with their inboxes, and the options of a run (slowdown, segment).

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::ops::Range;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use super::{ExecError, Link, Mailbox, Phase, Shared, Slot, State, Topology, START};
use crate::actor::{Actor, Inbox};

impl<A: Actor> Shared<A> {
    /// Sets up a run of `actors` (sorted by id, validated as `topo`) over `steps` (not empty),
    /// with every `start` queued and steps below `horizon` allowed.
    pub(crate) fn new(actors: Vec<A>, topo: Topology, steps: Range<u64>, horizon: u64) -> Self {
        Self::with_inboxes(actors, None, topo, steps, horizon)
    }

    /// Sets up a run that resumes frozen actors: `inboxes[i]` is actor `i`'s complete inbox
    /// for `steps.start` (checked: one message from each neighbour), so no `start` runs.
    pub(crate) fn resume(
        actors: Vec<A>,
        inboxes: Vec<Inbox<A::Message>>,
        topo: Topology,
        steps: Range<u64>,
        horizon: u64,
    ) -> Result<Self, String> {
        if inboxes.len() != actors.len() {
            return Err(format!(
                "{} inboxes for {} actors",
                inboxes.len(),
                actors.len()
            ));
        }
        let shared = Self::with_inboxes(actors, Some(inboxes), topo, steps, horizon);
        let mut state = shared.lock();
        if let Some(f) = state.failure.take() {
            return Err(match f.error {
                ExecError::Topology(detail) => detail,
                other => other.to_string(),
            });
        }
        drop(state);
        Ok(shared)
    }

    fn with_inboxes(
        actors: Vec<A>,
        inboxes: Option<Vec<Inbox<A::Message>>>,
        topo: Topology,
        steps: Range<u64>,
        horizon: u64,
    ) -> Self {
        let interior: Vec<u8> = (0..actors.len())
            .map(|i| {
                let remote = topo
                    .links(i)
                    .iter()
                    .any(|l| matches!(l, Link::Remote { .. }));
                u8::from(!remote)
            })
            .collect();
        let slots = actors
            .into_iter()
            .enumerate()
            .map(|(i, actor)| Slot {
                actor: Some(actor),
                next: steps.start,
                phase: Phase::Queued,
                mailbox: Mailbox::new(topo.neighbours(i).len()),
                compute: Duration::ZERO,
            })
            .collect::<Vec<_>>();
        let resuming = inboxes.is_some();
        let ready = if resuming {
            BinaryHeap::new()
        } else {
            (0..slots.len())
                .map(|i| Reverse((steps.start, START, interior[i], i)))
                .collect()
        };
        let mut state = State {
            slots,
            interior,
            ready,
            parked: Vec::new(),
            horizon,
            finished: 0,
            ended: None,
            ran_on: None,
            stop: false,
            closed: false,
            failure: None,
        };
        for (i, inbox) in inboxes.into_iter().flatten().enumerate() {
            let senders = topo.neighbours(i);
            let id = topo.id(i);
            let slot = &mut state.slots[i];
            slot.phase = Phase::Waiting;
            for (from, message) in inbox {
                let delivered = senders
                    .binary_search(&from)
                    .map_err(|_| format!("not a neighbour of {id}"))
                    .and_then(|k| slot.mailbox.deliver(steps.start, k, message));
                if let Err(detail) = delivered {
                    let detail = format!("inbox of actor {id}: message from {from}: {detail}");
                    state.record((0, 0), ExecError::Topology(detail));
                    break;
                }
            }
            if !state.stop && !state.slots[i].mailbox.is_complete(steps.start) {
                let detail = format!(
                    "inbox of actor {id} for step {} lacks a neighbour's message",
                    steps.start
                );
                state.record((0, 0), ExecError::Topology(detail));
            }
            if !state.stop {
                state.make_ready(i, steps.end);
            }
        }
        Self {
            state: Mutex::new(state),
            work: Condvar::new(),
            topo,
            steps,
            segment: false,
            slowdown: 1.0,
            may_end_early: false,
        }
    }

    /// Stretches every actor call to `factor` (≥ 1) times its duration by sleeping after it,
    /// counted as compute (and, being a sleep, as compute off the CPU): an emulated slower
    /// node. Results do not change.
    pub(crate) fn with_slowdown(mut self, factor: f64) -> Self {
        self.slowdown = if factor.is_finite() {
            factor.max(1.0)
        } else {
            1.0
        };
        self
    }

    /// Makes this run a segment of a longer one (before it starts): messages between this
    /// node and others for the step after the run are exchanged too (see
    /// [`Shared::wait_next_inboxes`]), so that [`Shared::finish_frozen`] finds every inbox
    /// for that step complete.
    pub(crate) fn into_segment(mut self) -> Self {
        self.segment = true;
        self
    }
}

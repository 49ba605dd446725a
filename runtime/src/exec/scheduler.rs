//! The shared scheduling state of a local run and the compute threads' loop.
//!
//! One mutex guards all bookkeeping (actor slots, mailboxes, the ready queue); no actor code
//! ever runs while it is held, so holding it costs a few moves per message. A compute thread
//! pops the most urgent ready task, releases the lock, runs `start` or `step` under
//! `catch_unwind`, checks the outbox, then re-takes the lock to deliver the messages, mark the
//! receivers that became ready, and report the completion to the calling thread.
//!
//! Priority: the ready queue is a min-heap on `(step, kind, interior, index)`, so the lowest
//! step runs first (laggards catch up); `start` tasks precede every step; within a step,
//! actors with remote neighbours run before interior ones, so that their halos leave for
//! the other nodes early and travel while the interior computes; then the lowest id.
//!
//! Remote neighbours (a distributed worker runs part of the actors): messages for them are
//! handed, outside the lock, to an [`Outlet`]; messages from them come in through
//! [`Shared::deliver_remote`], which checks them against the receiver's step window.
//!
//! Stop: any failure (or the calling thread leaving, even by unwinding) sets `stop` and wakes
//! every thread; a thread finishes the actor call it is in, then exits at its next look at
//! the queue. Threads never block on anything but the condition variable, so no stop hangs.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::Sender;
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

mod early_end;
mod freeze;
mod setup;

use super::error::ExecError;
use super::mailbox::Mailbox;
use super::stats::ThreadStats;
use super::topology::{Link, Topology};
use crate::actor::{Actor, ActorId, Inbox};
use crate::thread_cpu::current_thread_cpu;

/// Where compute threads hand the messages of a step that are for actors on other nodes.
pub(crate) trait Outlet<M>: Sync {
    /// Takes the messages actor `from` produced for `step` that go to other nodes, as
    /// `(node, receiver, message)`. Called outside the scheduler's lock, at most once per
    /// actor and step, and only with a non-empty list.
    fn send(&self, from: ActorId, step: u64, messages: Vec<(u32, ActorId, M)>);
}

/// The outlet of a run without remote neighbours: never called.
pub(crate) struct NoRemote;

impl<M> Outlet<M> for NoRemote {
    fn send(&self, _: ActorId, _: u64, _: Vec<(u32, ActorId, M)>) {}
}

/// Queue kind of a `start` task (sorts before steps of the same number).
const START: u8 = 0;
/// Queue kind of a `step` task.
const STEP: u8 = 1;

/// One actor's completion of one step.
#[derive(Debug)]
pub(crate) struct Completion<R> {
    /// The step completed.
    pub(crate) step: u64,
    /// The actor's id.
    pub(crate) actor: ActorId,
    /// The actor's report for that step, if any.
    pub(crate) report: Option<R>,
    /// The actor ended the run with this step ([`crate::StepOutput::finished`]).
    pub(crate) last: bool,
}

/// What compute threads tell the calling thread.
#[derive(Debug)]
pub(crate) enum Event<R> {
    /// Actors completed steps. Completions are batched per thread (flushed every
    /// [`COMPLETION_BATCH`] completions, and when the thread waits with a report or a last
    /// step among them or for longer than [`COMPLETION_HOLD`]), so the calling thread is
    /// woken every few steps rather than once per actor-step.
    Completed(Vec<Completion<R>>),
    /// A failure was recorded and the run is stopping.
    Stopped,
}

/// Completions a compute thread buffers before it hands them to the calling thread.
const COMPLETION_BATCH: usize = 64;

/// Longest a compute thread, once idle, holds completions without a report (see `work`)
/// back from the calling thread. Short against the reducer's lag, so compute parked at the
/// horizon resumes soon; long against the usual wait for a halo.
const COMPLETION_HOLD: Duration = Duration::from_millis(5);

/// Compute time of each actor, by ascending id.
pub(crate) type ActorTimes = Vec<(ActorId, Duration)>;

/// Actors after a run, by ascending id, with their inbox for the step after it.
pub(crate) type FrozenActors<A> = Vec<(A, Option<Inbox<<A as Actor>::Message>>)>;

/// Where an actor is in its life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// In the ready queue (initially: its `start`).
    Queued,
    /// A compute thread holds it.
    Running,
    /// Waiting for messages of its next step.
    Waiting,
    /// Ready, but its next step is beyond the reducer horizon.
    Parked,
    /// Ran its last step.
    Done,
}

/// One actor's place in the run.
struct Slot<A: Actor> {
    /// The state, absent while a compute thread runs it.
    actor: Option<A>,
    /// The next step it runs (after `start`: the first step of the run).
    next: u64,
    phase: Phase,
    mailbox: Mailbox<A::Message>,
    /// Time spent in its `start` and `step`.
    compute: Duration,
}

/// A recorded failure and its rank `(step, actor id)`; reducers rank as id `u64::MAX`.
struct Failure<E> {
    rank: (u64, u64),
    error: ExecError<E>,
}

/// Everything the mutex guards.
struct State<A: Actor> {
    slots: Vec<Slot<A>>,
    /// Per actor: 0 if it has a remote neighbour (runs first within a step), else 1.
    interior: Vec<u8>,
    ready: BinaryHeap<Reverse<(u64, u8, u8, usize)>>,
    parked: Vec<usize>,
    /// Steps `< horizon` may start (bounds how far compute runs ahead of the reducer).
    horizon: u64,
    /// Actors that ran their last step.
    finished: usize,
    /// The step at which actors ended the run early, once one did.
    ended: Option<u64>,
    /// The highest step some actor completed without ending the run.
    ran_on: Option<u64>,
    stop: bool,
    /// Set by [`Shared::halt`], a failure or [`Shared::finish_frozen`]: remote messages are
    /// ignored from then on. (`stop` alone also comes from the compute pool ending, after
    /// which a segment still receives the messages for its end step.)
    closed: bool,
    failure: Option<Failure<A::Error>>,
}

impl<A: Actor> State<A> {
    /// Queues (or parks) actor `i` if it waits for a step whose inbox is complete; returns
    /// whether it was queued.
    fn make_ready(&mut self, i: usize, end: u64) -> bool {
        let slot = &mut self.slots[i];
        if slot.phase != Phase::Waiting || slot.next >= end || !slot.mailbox.is_complete(slot.next)
        {
            return false;
        }
        if slot.next >= self.horizon {
            slot.phase = Phase::Parked;
            self.parked.push(i);
            return false;
        }
        slot.phase = Phase::Queued;
        self.ready
            .push(Reverse((slot.next, STEP, self.interior[i], i)));
        true
    }

    /// Keeps the lowest-ranked failure and stops the run.
    fn record(&mut self, rank: (u64, u64), error: ExecError<A::Error>) {
        let lower = match &self.failure {
            Some(f) => rank < f.rank,
            None => true,
        };
        if lower {
            self.failure = Some(Failure { rank, error });
        }
        self.stop = true;
        self.closed = true;
    }
}

/// The state shared by the compute threads and the calling thread of one run.
pub(crate) struct Shared<A: Actor> {
    state: Mutex<State<A>>,
    work: Condvar,
    topo: Topology,
    steps: Range<u64>,
    /// A segment of a longer run: messages for remote neighbours for `steps.end` are sent,
    /// and accepted from them, so that every actor's inbox for that step completes.
    segment: bool,
    /// Every actor call is stretched to this many times its duration (emulated slow node).
    slowdown: f64,
    /// Actors may end the run before `steps.end`.
    may_end_early: bool,
}

/// Sets `stop` when dropped, so that leaving a thread (normally or by unwinding) never leaves
/// the others waiting.
pub(crate) struct StopOnDrop<'a, A: Actor>(pub(crate) &'a Shared<A>);

impl<A: Actor> Drop for StopOnDrop<'_, A> {
    fn drop(&mut self) {
        self.0.lock().stop = true;
        self.0.work.notify_all();
    }
}

/// Text of a panic payload.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic payload is not a string".to_owned()
    }
}

impl<A: Actor> Shared<A> {
    /// Locks the state. A poisoned lock is recovered: actor code never runs under it, so a
    /// panic while it is held is a runtime bug that propagates on its own (through the
    /// thread's join), and recovering lets the other threads see `stop` and exit.
    fn lock(&self) -> MutexGuard<'_, State<A>> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Records a failure (keeping the lowest-ranked one) and stops the run.
    pub(crate) fn fail(&self, rank: (u64, u64), error: ExecError<A::Error>) {
        self.lock().record(rank, error);
        self.work.notify_all();
    }

    /// Lets steps below `horizon` start, queueing the actors that were parked on it.
    pub(crate) fn advance_horizon(&self, horizon: u64) {
        let end = self.steps.end;
        let mut state = self.lock();
        if state.stop {
            return;
        }
        state.horizon = horizon;
        let mut woken = 0;
        for i in std::mem::take(&mut state.parked) {
            state.slots[i].phase = Phase::Waiting;
            woken += usize::from(state.make_ready(i, end));
        }
        drop(state);
        for _ in 0..woken {
            self.work.notify_one();
        }
    }

    /// Stops the run without recording a failure (the caller knows why): compute threads
    /// finish the actor call they are in and exit.
    pub(crate) fn halt(&self) {
        let mut state = self.lock();
        state.stop = true;
        state.closed = true;
        drop(state);
        self.work.notify_all();
    }

    /// Delivers a message from `from`, an actor on node `node`, to local actor `to` for
    /// `step`. Fails (and changes nothing) unless `from` is a neighbour of `to` placed on
    /// `node`, and `step` is one `to` can still receive for: its next step or the one after,
    /// before the end of the run (in a segment: up to its end step included).
    pub(crate) fn deliver_remote(
        &self,
        node: u32,
        from: ActorId,
        to: ActorId,
        step: u64,
        message: A::Message,
    ) -> Result<(), String> {
        let end = self.steps.end;
        let limit = end.saturating_add(u64::from(self.segment));
        let Some(i) = self.topo.index_of(to) else {
            return Err(format!("message for actor {to}, which does not run here"));
        };
        let position = self.topo.neighbours(i).binary_search(&from).ok();
        let Some(k) = position.filter(|&k| self.topo.links(i)[k] == Link::Remote { node }) else {
            return Err(format!(
                "message from actor {from} to {to}, which is not its neighbour on node {node}"
            ));
        };
        let mut state = self.lock();
        if state.closed || (state.stop && !self.segment) {
            // The run is over here; what still comes in no longer matters.
            return Ok(());
        }
        let slot = &mut state.slots[i];
        let live = slot.next..slot.next.saturating_add(2).min(limit);
        if (slot.phase == Phase::Done && !self.segment) || !live.contains(&step) {
            return Err(format!(
                "message from {from} to {to} for step {step}, outside the steps {to} can receive ({live:?})"
            ));
        }
        slot.mailbox
            .deliver(step, k, message)
            .map_err(|detail| format!("message from {from} to {to}: {detail}"))?;
        if state.make_ready(i, end) {
            drop(state);
            self.work.notify_one();
        } else if step == end {
            // Someone may wait for the inboxes of the next segment.
            drop(state);
            self.work.notify_all();
        }
        Ok(())
    }

    /// The compute threads' loop: runs ready tasks until every actor is done or the run stops.
    /// Messages for remote neighbours go to `outlet`.
    pub(crate) fn work(
        &self,
        events: Sender<Event<A::Report>>,
        outlet: &dyn Outlet<A::Message>,
    ) -> ThreadStats {
        let _stop = StopOnDrop(self);
        let (start, end) = (self.steps.start, self.steps.end);
        let mut stats = ThreadStats::new();
        // The CPU clock is read at the ends of the loop only (it is a system call, too dear
        // for every block step of a small block): what the thread did not spend waiting for
        // work, it spent on the CPU or off it.
        let (span, cpu_at_start) = (Instant::now(), current_thread_cpu());
        let mut done: Vec<Completion<A::Report>> = Vec::new();
        // When the completions in `done` must be handed over at the latest, once this thread
        // went idle holding them (cleared whenever they are handed over).
        let mut hand_over_by: Option<Instant> = None;
        let flush = |done: &mut Vec<Completion<A::Report>>| {
            if !done.is_empty() {
                let _ = events.send(Event::Completed(std::mem::take(done)));
            }
        };
        let mut state = self.lock();
        loop {
            if state.stop || state.finished == self.topo.len() {
                flush(&mut done);
                let busy = span.elapsed().saturating_sub(stats.idle);
                stats.off_cpu = cpu_at_start
                    .zip(current_thread_cpu())
                    .map(|(b, a)| busy.saturating_sub(a.saturating_sub(b)));
                return stats;
            }
            let Some(Reverse((step, kind, _, i))) = state.ready.pop() else {
                let waiting = Instant::now();
                let urgent = done.iter().any(|c| c.last || c.report.is_some());
                if done.is_empty() || urgent {
                    flush(&mut done);
                    hand_over_by = None;
                    state = self
                        .work
                        .wait(state)
                        .unwrap_or_else(PoisonError::into_inner);
                } else {
                    // Plain completions wait for the batch to fill while this thread is
                    // only briefly idle (the usual wait for a halo): the calling thread is
                    // then woken every few steps, not at every wait of every thread. The
                    // deadline holds across wake-ups that bring this thread no task.
                    let by = *hand_over_by.get_or_insert(waiting + COMPLETION_HOLD);
                    let (guard, _) = self
                        .work
                        .wait_timeout(state, by.saturating_duration_since(waiting))
                        .unwrap_or_else(PoisonError::into_inner);
                    state = guard;
                    if Instant::now() >= by {
                        flush(&mut done);
                        hand_over_by = None;
                    }
                }
                stats.idle += waiting.elapsed();
                continue;
            };
            let slot = &mut state.slots[i];
            slot.phase = Phase::Running;
            let actor = slot.actor.take();
            let inbox = if kind == START {
                Some(Vec::new())
            } else {
                slot.mailbox.take(step, self.topo.neighbours(i))
            };
            drop(state);
            let (Some(mut actor), Some(inbox)) = (actor, inbox) else {
                unreachable!("grainflow-runtime bug: actor {i} queued without state or inbox")
            };

            let id = self.topo.id(i);
            let rank = (step, u64::from(id));
            let began = Instant::now();
            let ran = catch_unwind(AssertUnwindSafe(|| {
                if kind == START {
                    actor.start().map(|outbox| (outbox, None, false))
                } else {
                    actor
                        .step(step, inbox)
                        .map(|out| (out.outbox, out.report, out.finished))
                }
            }));
            if self.slowdown > 1.0 {
                std::thread::sleep(began.elapsed().mul_f64(self.slowdown - 1.0));
            }
            let spent = began.elapsed();
            stats.compute += spent;
            let routed = match ran {
                Ok(Ok((outbox, report, last))) => match self.topo.route(i, outbox) {
                    Ok(messages) => Ok((messages, report, last)),
                    Err(detail) => Err(ExecError::Protocol {
                        actor: id,
                        step,
                        detail,
                    }),
                },
                Ok(Err(source)) => Err(ExecError::Actor {
                    actor: id,
                    step,
                    source,
                }),
                Err(payload) => {
                    let message = panic_message(payload.as_ref());
                    // The state may be torn; a panic in its destructor must not kill us.
                    let _ = catch_unwind(AssertUnwindSafe(move || drop(actor)));
                    self.fail(
                        rank,
                        ExecError::Panic {
                            actor: id,
                            step,
                            message,
                        },
                    );
                    let _ = events.send(Event::Stopped);
                    state = self.lock();
                    continue;
                }
            };
            let (messages, report, last) = match routed {
                Ok(done) => done,
                Err(error) => {
                    self.fail(rank, error);
                    let _ = events.send(Event::Stopped);
                    state = self.lock();
                    continue;
                }
            };
            // Messages are for the step after this one (`start` produces the first step's).
            // Those for the step after the run stay in local mailboxes: they are the frozen
            // actors' inboxes (see `finish_frozen`); remote ones are sent only in a segment.
            let next = if kind == START { start } else { step + 1 };

            // Local messages go straight into the receivers' mailboxes (no intermediate
            // list: every move of a message is a copy of the whole struct); remote ones are
            // set aside and handed over after the lock is released.
            let mut remote = Vec::new();
            let neighbours = self.topo.neighbours(i);
            state = self.lock();
            if kind == STEP {
                self.check_end(&mut state, (rank, id), step, last);
            }
            // An actor that ended the run sends nothing more.
            let messages = if last { Vec::new() } else { messages };
            let mut woken = 0;
            for ((message, link), &to) in
                messages.into_iter().zip(self.topo.links(i)).zip(neighbours)
            {
                let (j, back) = match *link {
                    Link::Local { index, back } => (index, back),
                    Link::Remote { node } if next < end || self.segment => {
                        remote.push((node, to, message));
                        continue;
                    }
                    Link::Remote { .. } => continue,
                };
                if let Err(detail) = state.slots[j].mailbox.deliver(next, back, message) {
                    let to = self.topo.id(j);
                    let detail = format!("delivering to {to}: {detail}");
                    state.record(
                        rank,
                        ExecError::Protocol {
                            actor: id,
                            step,
                            detail,
                        },
                    );
                    break;
                }
                woken += usize::from(state.make_ready(j, end));
            }
            if state.stop {
                self.work.notify_all();
                let _ = events.send(Event::Stopped);
                continue;
            }
            let slot = &mut state.slots[i];
            slot.actor = Some(actor);
            slot.compute += spent;
            slot.next = next;
            slot.phase = Phase::Waiting;
            if next >= end || last {
                slot.phase = Phase::Done;
                state.finished += 1;
                if state.finished == self.topo.len() {
                    self.work.notify_all();
                }
            } else {
                woken += usize::from(state.make_ready(i, end));
            }
            // This thread takes one of the queued tasks itself.
            for _ in 1..woken {
                self.work.notify_one();
            }
            if !remote.is_empty() {
                // Only now, once this actor's state has moved to its next step: a remote
                // neighbour's answer then always finds it within its step window.
                drop(state);
                outlet.send(id, next, remote);
                state = self.lock();
            }
            if kind == STEP {
                done.push(Completion {
                    step,
                    actor: id,
                    report,
                    last,
                });
                if done.len() >= COMPLETION_BATCH {
                    flush(&mut done);
                    hand_over_by = None;
                }
            }
        }
    }
}

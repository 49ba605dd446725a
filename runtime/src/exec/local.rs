//! The in-process dataflow executor: [`LocalExecutor`].
//!
//! A run spawns a fixed pool of compute threads (scoped to the run) that execute actors'
//! `start` and `step` as their inboxes complete (see the `scheduler` module for readiness,
//! priority and stop). The calling thread never computes: it collects step completions and
//! reports from a channel and calls the reducer for each step, in order, once every actor
//! has completed it. Compute threads never wait for the reducer, except that a step may start
//! only within [`LocalExecutor::reducer_lag`] steps of the oldest step not yet reduced, so
//! unreduced reports stay bounded.

use std::collections::VecDeque;
use std::ops::Range;
use std::sync::mpsc::Receiver;
use std::thread;
use std::time::{Duration, Instant};

use super::error::ExecError;
use super::pool::run_pool;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use super::scheduler::{Completion, Event, FrozenActors, NoRemote, Shared};
use super::stats::ExecStats;
use super::topology::Topology;
use crate::actor::{Actor, ActorId, Inbox};

/// One step's reports, by actor id.
type Reports<R> = Vec<(ActorId, R)>;

/// What a run leaves: the actors with their inboxes for the run's end, the statistics, and
/// the step the actors ended the run with, if they did.
type Executed<A> = (FrozenActors<A>, ExecStats, Option<u64>);

/// Default bound on how many steps compute may run ahead of the reducer.
///
/// Large enough that a reducer doing occasional slow work (writing an output frame) does not
/// stall compute, small enough that pending reports stay a few hundred steps' worth.
pub const DEFAULT_REDUCER_LAG: u64 = 256;

/// Runs actors on a fixed pool of compute threads inside this process.
///
/// Use it for the in-process mode (one process, many blocks) and as the reference that
/// distributed runs must match bit for bit: since each step is a pure function of the actor's
/// state and its id-sorted inbox, results do not depend on the number of threads or on the
/// order in which ready actors happen to run.
#[derive(Debug, Clone)]
pub struct LocalExecutor {
    threads: usize,
    reducer_lag: u64,
}

/// An actor stopped between two steps, with the messages its neighbours sent it for the
/// next one: what a run hands to a later one (on this node or another, after packing) so
/// that continuing is bitwise the same as never having stopped. Migration and checkpoints
/// are built on it.
#[derive(Serialize, Deserialize)]
#[serde(bound(
    serialize = "A: Serialize, A::Message: Serialize",
    deserialize = "A: DeserializeOwned, A::Message: DeserializeOwned"
))]
pub struct Frozen<A: Actor> {
    /// The actor's state after its last step.
    pub actor: A,
    /// The step it runs next.
    pub step: u64,
    /// Its inbox for `step`, sorted by sender id: one message from each neighbour.
    pub inbox: Inbox<A::Message>,
}

/// The result of a run that froze its actors ([`LocalExecutor::run_frozen`],
/// [`LocalExecutor::resume`]).
pub struct Segment<A: Actor> {
    /// The actors frozen at the end of the run, by ascending id.
    pub frozen: Vec<Frozen<A>>,
    /// Where the time went.
    pub stats: ExecStats,
}

/// Where a run's actors start: fresh, or frozen (by a checkpoint, a migration) at its
/// first step with their inboxes for it.
pub enum Start<A: Actor> {
    /// Actors not stepped yet, starting at the run's first step.
    Fresh(Vec<A>),
    /// Actors frozen at the run's first step with their inboxes for it (from a checkpoint).
    Resume(Vec<Frozen<A>>),
}

/// How a segment that its actors may end early came out ([`LocalExecutor::run_segment`]).
#[derive(Debug)]
pub enum SegmentEnd<A: Actor> {
    /// Every actor ran the whole segment and is frozen at its end.
    Frozen(Segment<A>),
    /// The actors ended the run within the segment, all with the same step; its
    /// [`ExecStats::steps`] counts the steps run.
    Ended(RunOutcome<A>),
}

impl<A: Actor + std::fmt::Debug> std::fmt::Debug for Frozen<A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frozen")
            .field("actor", &self.actor)
            .field("step", &self.step)
            .field(
                "inbox_from",
                &self.inbox.iter().map(|(id, _)| *id).collect::<Vec<_>>(),
            )
            .finish()
    }
}

impl<A: Actor + std::fmt::Debug> std::fmt::Debug for Segment<A> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Segment")
            .field("frozen", &self.frozen)
            .field("stats", &self.stats)
            .finish()
    }
}

/// The result of a complete run.
#[derive(Debug)]
pub struct RunOutcome<A> {
    /// The actors after the last step, by ascending id.
    pub actors: Vec<A>,
    /// Where the time went.
    pub stats: ExecStats,
}

impl LocalExecutor {
    /// An executor with `threads` compute threads; `threads == 0` means
    /// [`std::thread::available_parallelism`] (1 if that is unknown).
    pub fn new(threads: usize) -> Self {
        let threads = if threads == 0 {
            thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        Self {
            threads,
            reducer_lag: DEFAULT_REDUCER_LAG,
        }
    }

    /// Bounds how many steps compute may run ahead of the reducer: step `n` starts only once
    /// every step up to `n - steps` has been reduced (at least 1; default
    /// [`DEFAULT_REDUCER_LAG`]).
    pub fn with_reducer_lag(mut self, steps: u64) -> Self {
        self.reducer_lag = steps.max(1);
        self
    }

    /// The number of compute threads a run uses (at most; a run with fewer actors uses one
    /// thread per actor).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The bound on how many steps compute may run ahead of the reducer.
    pub fn reducer_lag(&self) -> u64 {
        self.reducer_lag
    }

    /// Runs every actor through steps `steps.start .. steps.end` (calling `Actor::start` on
    /// each first, which produces the messages for step `steps.start`), then returns the
    /// actors sorted by ascending id.
    ///
    /// An actor runs step `n` as soon as it holds one step-`n` message from each neighbour;
    /// its inbox is sorted by sender id, and messages for steps at or past `steps.end` are
    /// dropped. `reduce(step, reports)` is called on the calling thread for every step in
    /// increasing order, exactly once, when all actors have completed it, with that step's
    /// reports sorted by actor id (possibly none). The actors may end the run earlier, all
    /// at the same step ([`crate::StepOutput::finished`]); the reducer then stops with that
    /// step and [`ExecStats::steps`] counts the steps run.
    ///
    /// The topology is validated first ([`ExecError::Topology`]), even for an empty range,
    /// which then returns at once without calling `start`. With no actors every step is
    /// trivially complete, so the reducer is called for each step with no reports.
    ///
    /// # Errors
    ///
    /// The first failure (lowest `(step, actor id)` seen) stops the run: an actor's error
    /// ([`ExecError::Actor`]), a panic in `start` or `step` ([`ExecError::Panic`]), an outbox
    /// without exactly one message per neighbour ([`ExecError::Protocol`]) or the reducer's
    /// error ([`ExecError::Reducer`]). Actor calls already under way finish; nothing new
    /// starts, and the actors are dropped.
    pub fn run<A, F>(
        &self,
        actors: Vec<A>,
        steps: Range<u64>,
        reduce: F,
    ) -> Result<RunOutcome<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        let (frozen, stats, _) = self.execute(actors, None, steps, true, reduce)?;
        let actors = frozen.into_iter().map(|(a, _)| a).collect();
        Ok(RunOutcome { actors, stats })
    }

    /// Like [`LocalExecutor::run`], but returns the actors [`Frozen`] at `steps.end`, with
    /// the messages their neighbours sent them for that step, so that
    /// [`LocalExecutor::resume`] can continue the run later — after the actors were packed,
    /// moved or stored — bitwise as if it had never stopped. `steps` must not be empty.
    ///
    /// # Errors
    ///
    /// Those of [`LocalExecutor::run`]; [`ExecError::Topology`] for an empty range.
    pub fn run_frozen<A, F>(
        &self,
        actors: Vec<A>,
        steps: Range<u64>,
        reduce: F,
    ) -> Result<Segment<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        match self.segment(actors, None, steps, false, reduce)? {
            SegmentEnd::Frozen(segment) => Ok(segment),
            SegmentEnd::Ended(_) => unreachable!("grainflow-runtime bug: a segment ended early"),
        }
    }

    /// Continues frozen actors (each frozen at `steps.start`) through `steps`, without
    /// calling `start`, and freezes them again at `steps.end`. With the same reducer calls,
    /// `resume(run_frozen(a, 0..s), s..n)` gives bitwise the actors of `run_frozen(a, 0..n)`.
    ///
    /// # Errors
    ///
    /// Those of [`LocalExecutor::run`]; [`ExecError::Topology`] if an actor was frozen at
    /// another step or its inbox does not hold exactly one message from each neighbour.
    pub fn resume<A, F>(
        &self,
        frozen: Vec<Frozen<A>>,
        steps: Range<u64>,
        reduce: F,
    ) -> Result<Segment<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        match self.resume_segment(frozen, steps, false, reduce)? {
            SegmentEnd::Frozen(segment) => Ok(segment),
            SegmentEnd::Ended(_) => unreachable!("grainflow-runtime bug: a segment ended early"),
        }
    }

    /// Runs a segment like [`LocalExecutor::run_frozen`] (from fresh actors) or
    /// [`LocalExecutor::resume`] (from frozen ones), but the actors may end the run within
    /// it, all at the same step, as they may in [`LocalExecutor::run`]: a run whose length
    /// the actors decide (adaptive steps), cut into segments for checkpoints. An end on
    /// the segment's last step is an end, not a freeze.
    ///
    /// # Errors
    ///
    /// Those of [`LocalExecutor::run_frozen`] and [`LocalExecutor::resume`].
    pub fn run_segment<A, F>(
        &self,
        start: Start<A>,
        steps: Range<u64>,
        reduce: F,
    ) -> Result<SegmentEnd<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        match start {
            Start::Fresh(actors) => self.segment(actors, None, steps, true, reduce),
            Start::Resume(frozen) => self.resume_segment(frozen, steps, true, reduce),
        }
    }

    /// [`LocalExecutor::resume`], letting the actors end the run if `may_end`.
    fn resume_segment<A, F>(
        &self,
        frozen: Vec<Frozen<A>>,
        steps: Range<u64>,
        may_end: bool,
        reduce: F,
    ) -> Result<SegmentEnd<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        if let Some(f) = frozen.iter().find(|f| f.step != steps.start) {
            return Err(ExecError::Topology(format!(
                "actor {} was frozen at step {}, not at step {}",
                f.actor.id(),
                f.step,
                steps.start
            )));
        }
        if steps.is_empty() {
            return Ok(SegmentEnd::Frozen(Segment {
                frozen,
                stats: ExecStats::default(),
            }));
        }
        let mut frozen = frozen;
        frozen.sort_by_key(|f| f.actor.id());
        let (actors, inboxes) = frozen.into_iter().map(|f| (f.actor, f.inbox)).unzip();
        self.segment(actors, Some(inboxes), steps, may_end, reduce)
    }

    /// Runs a segment (from `start`, or resumed from `inboxes`) and freezes the actors at
    /// its end, unless they ended the run within it (only if `may_end`).
    fn segment<A, F>(
        &self,
        actors: Vec<A>,
        inboxes: Option<Vec<Inbox<A::Message>>>,
        steps: Range<u64>,
        may_end: bool,
        reduce: F,
    ) -> Result<SegmentEnd<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        if steps.is_empty() {
            return Err(ExecError::Topology(
                "an empty range of steps has no messages to freeze".into(),
            ));
        }
        let end = steps.end;
        let (out, stats, ended) = self.execute(actors, inboxes, steps, may_end, reduce)?;
        if ended.is_some() {
            let actors = out.into_iter().map(|(a, _)| a).collect();
            return Ok(SegmentEnd::Ended(RunOutcome { actors, stats }));
        }
        Ok(SegmentEnd::Frozen(Segment {
            frozen: freeze(out, end)?,
            stats,
        }))
    }

    /// The common part of a run: validates, starts (or resumes from `inboxes`), steps
    /// (letting the actors end it early if `early_end`), reduces and returns the actors by
    /// ascending id with their inboxes for `steps.end`, and the step the actors ended the
    /// run with, if they did.
    fn execute<A, F>(
        &self,
        actors: Vec<A>,
        inboxes: Option<Vec<Inbox<A::Message>>>,
        steps: Range<u64>,
        early_end: bool,
        mut reduce: F,
    ) -> Result<Executed<A>, ExecError<A::Error>>
    where
        A: Actor,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        let began = Instant::now();
        let mut actors = actors;
        actors.sort_by_key(Actor::id);
        let topo = Topology::new(&actors).map_err(ExecError::Topology)?;
        let trivial = |actors: Vec<A>| {
            let actor_compute = actors.iter().map(|a| (a.id(), Duration::ZERO)).collect();
            let stats = ExecStats {
                wall: began.elapsed(),
                steps: steps.end.saturating_sub(steps.start),
                actor_compute,
                // Nothing ran: no time off the CPU.
                off_cpu: Some(Duration::ZERO),
                ..ExecStats::default()
            };
            (actors.into_iter().map(|a| (a, None)).collect(), stats, None)
        };
        if steps.is_empty() {
            return Ok(trivial(actors));
        }
        if actors.is_empty() {
            for step in steps.clone() {
                reduce(step, Vec::new()).map_err(|source| ExecError::Reducer { step, source })?;
            }
            return Ok(trivial(actors));
        }

        let threads = self.threads.min(actors.len());
        let actor_count = actors.len();
        let horizon = steps.start.saturating_add(self.reducer_lag);
        let shared = match inboxes {
            None => Shared::new(actors, topo, steps.clone(), horizon),
            Some(inboxes) => Shared::resume(actors, inboxes, topo, steps.clone(), horizon)
                .map_err(ExecError::Topology)?,
        };
        let shared = if early_end {
            shared.allowing_early_end()
        } else {
            shared
        };
        tracing::debug!(
            actors = actor_count,
            threads,
            first = steps.start,
            end = steps.end,
            "local run"
        );
        let (reduced_to, totals, used) = run_pool(&shared, threads, &NoRemote, |received| {
            drive_reducer(
                &shared,
                received,
                steps.clone(),
                actor_count,
                self.reducer_lag,
                &mut reduce,
            )
        });
        let ended = shared.ended();
        let (frozen, actor_compute) = shared.finish_frozen()?;
        let stats = ExecStats {
            wall: began.elapsed(),
            compute: totals.compute,
            idle: totals.idle,
            off_cpu: totals.off_cpu,
            threads: used,
            steps: reduced_to - steps.start,
            actor_compute,
        };
        tracing::debug!(
            wall_s = stats.wall.as_secs_f64(),
            busy = stats.busy_fraction(),
            "local run done"
        );
        Ok((frozen, stats, ended))
    }
}

/// The actors of a finished run, frozen at `step` (every inbox complete in a local run).
fn freeze<A: Actor>(
    actors: FrozenActors<A>,
    step: u64,
) -> Result<Vec<Frozen<A>>, ExecError<A::Error>> {
    actors
        .into_iter()
        .map(|(actor, inbox)| match inbox {
            Some(inbox) => Ok(Frozen { actor, step, inbox }),
            None => Err(ExecError::Topology(format!(
                "actor {} has no complete inbox for step {step}",
                actor.id()
            ))),
        })
        .collect()
}

/// The calling thread's part of a run: gathers completions per step and reduces each step
/// once all `actors` completed it, in order, advancing the compute horizon as it goes.
/// Returns the end of the steps reduced (`steps.end`, or the step after the one the actors
/// ended the run with) when every step is reduced or the run stopped.
fn drive_reducer<A, F>(
    shared: &Shared<A>,
    received: &Receiver<Event<A::Report>>,
    steps: Range<u64>,
    actors: usize,
    lag: u64,
    reduce: &mut F,
) -> u64
where
    A: Actor,
    F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
{
    // `pending[k]`: actors yet to complete step `base + k`, and the reports so far.
    let mut pending: VecDeque<(usize, Reports<A::Report>)> = VecDeque::new();
    let mut base = steps.start;
    let mut end = steps.end;
    while base < end {
        let Ok(Event::Completed(batch)) = received.recv() else {
            // A failure was recorded, or every compute thread is gone.
            return base;
        };
        for Completion {
            step,
            actor,
            report,
            last,
        } in batch
        {
            if last {
                end = end.min(step + 1);
            }
            // Each actor completes each step once, so an unreduced step is never behind
            // `base`, and the horizon keeps it within `lag` steps of it.
            let Some(offset) = step.checked_sub(base).and_then(|k| usize::try_from(k).ok()) else {
                unreachable!("grainflow-runtime bug: completion of step {step} already reduced")
            };
            while pending.len() <= offset {
                pending.push_back((actors, Vec::new()));
            }
            let entry = &mut pending[offset];
            entry.0 -= 1;
            if let Some(report) = report {
                entry.1.push((actor, report));
            }
        }
        let mut advanced = false;
        while pending.front().is_some_and(|(left, _)| *left == 0) {
            let Some((_, mut reports)) = pending.pop_front() else {
                break;
            };
            reports.sort_by_key(|(id, _)| *id);
            if let Err(source) = reduce(base, reports) {
                let error = ExecError::Reducer { step: base, source };
                shared.fail((base, u64::MAX), error);
                return base;
            }
            base += 1;
            advanced = true;
        }
        if advanced {
            shared.advance_horizon(base.saturating_add(lag));
        }
    }
    base
}

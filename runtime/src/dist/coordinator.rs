//! The coordinator: admits workers, hands out the actors, reduces steps, gathers results.
//!
//! [`run_coordinator`] (or [`Coordinator::bind`] then [`Coordinator::run`], to learn the
//! address when listening on port 0) runs on the calling thread, which — as with
//! [`crate::exec::LocalExecutor`] — never computes actor steps: it validates the topology,
//! packs the actors for their workers, then waits on the network thread's events, calling
//! the reducer for each step in order once every actor completed it, and unpacks the final
//! states at the end. It carries no halo traffic.
//!
//! A run cut into segments ([`CoordinatorConfig::segment`]) also drives each segment
//! boundary (see `epochs`): it gathers the workers' loads, asks the rebalance callback for
//! the next placement, sends the new epoch's table, relays the migrants and starts the next
//! segment once every worker installed it.
//!
//! A checkpoint step is a segment boundary too: every worker also sends a copy of each actor
//! it froze there, and once all have installed the next segment the coordinator hands the
//! whole frozen set to the run's checkpoint callback (see `saving`) before starting it. A
//! run may also start from such a set ([`Start::Resume`]).
//!
//! Failures: the first failure event (a worker's report, a lost or silent worker, malformed
//! data, the reducer's error) opens a short grace period in which other reports of the same
//! incident are gathered; the most telling one wins (see `failure` for the ranking), every
//! worker is told to stop, and the run returns that error.

use std::net::SocketAddr;
use std::ops::Range;
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

use serde::{de::DeserializeOwned, Serialize};
use tokio::sync::mpsc::UnboundedSender;

use crate::actor::{Actor, ActorId};
use crate::exec::{Topology, DEFAULT_REDUCER_LAG};
use crate::net::{CaCertificate, NodeCredential};

use super::coord_shell::{spawn_hub, CoordCmd, CoordEvent, HubConfig, Plan};
use super::epochs::{CoordFault, Epochs, Rebalance, SegmentLoads};
use super::error::DistError;
use super::progress::Progress;
use super::protocol::ToWorker;
use super::segment::Cuts;
use super::shell::{runtime, LINGER};
use super::stats::{DistOutcome, DistStats, WorkerStats};
use super::wire::WireMessage;

mod failure;
mod saving;

use failure::Candidate;
use saving::Saving;
pub use saving::{OnCheckpoint, Start};

/// How long, after a first failure, the coordinator gathers other reports of it.
pub const FAILURE_GRACE: Duration = Duration::from_millis(300);

/// How a coordinator runs a distributed run.
pub struct CoordinatorConfig {
    /// Where workers join (port 0 picks a free port; see [`Coordinator::local_addr`]).
    pub listen: SocketAddr,
    /// Number of workers of the run.
    pub workers: usize,
    /// The worker (0-based, in join order) of each actor, in ascending actor-id order.
    pub placement: Vec<u32>,
    /// Steps of the run.
    pub steps: Range<u64>,
    /// Opaque job description sent to every worker (for grainflow, the scene text).
    pub job: Vec<u8>,
    /// Hash of the run's scene; workers with another are refused.
    pub scene_hash: [u8; 32],
    /// The coordinator's credential, signed by the cluster CA.
    pub credential: NodeCredential,
    /// The cluster CA, the only trust anchor.
    pub ca: CaCertificate,
    /// How long to wait for all workers to join.
    pub join_timeout: Duration,
    /// Silence after which a worker (or, on a worker, the coordinator) is presumed lost;
    /// heartbeats go every quarter of it.
    pub failure_timeout: Duration,
    /// Steps per load-balancing window: the run is cut into segments of this many steps
    /// (the last one possibly shorter), at whose boundaries actors may migrate. 0: none.
    pub segment: u64,
    /// Steps between checkpoints: the run is also cut at every multiple of this step (never
    /// at its last step, see [`super::Cuts`]), where the coordinator gathers every frozen
    /// actor for the checkpoint callback of [`Coordinator::run_from`]. 0: none.
    pub checkpoint_every: u64,
    /// Picks the placement of the next segment at each boundary, from the segment's
    /// measured loads; `None` keeps the placement.
    pub rebalance: Option<Rebalance>,
}

impl std::fmt::Debug for CoordinatorConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoordinatorConfig")
            .field("listen", &self.listen)
            .field("workers", &self.workers)
            .field("placement", &self.placement)
            .field("steps", &self.steps)
            .field("job_bytes", &self.job.len())
            .field("join_timeout", &self.join_timeout)
            .field("failure_timeout", &self.failure_timeout)
            .field("segment", &self.segment)
            .field("checkpoint_every", &self.checkpoint_every)
            .field("rebalance", &self.rebalance.is_some())
            .finish_non_exhaustive()
    }
}

/// A bound coordinator, ready to [`run`](Coordinator::run).
pub struct Coordinator {
    runtime: Option<tokio::runtime::Runtime>,
    addr: SocketAddr,
    cmds: UnboundedSender<CoordCmd>,
    events: Receiver<CoordEvent>,
    cfg: CoordinatorConfig,
    began: Instant,
    faults: Vec<CoordFault>,
}

impl std::fmt::Debug for Coordinator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Coordinator")
            .field("addr", &self.addr)
            .field("workers", &self.cfg.workers)
            .finish_non_exhaustive()
    }
}

/// Runs a distributed run: [`Coordinator::bind`] then [`Coordinator::run`].
///
/// `reduce(step, reports)` is called on the calling thread for every step in increasing
/// order, exactly once, when all actors have completed it, with that step's reports sorted
/// by actor id — the contract of [`crate::exec::LocalExecutor::run`], whose results a
/// distributed run reproduces bit for bit whatever the placement.
pub fn run_coordinator<A, F>(
    cfg: CoordinatorConfig,
    actors: Vec<A>,
    reduce: F,
) -> Result<DistOutcome<A>, DistError>
where
    A: Actor,
    A::Message: WireMessage,
    A::Report: Serialize + DeserializeOwned,
    F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
{
    Coordinator::bind(cfg)?.run(actors, reduce)
}

impl Coordinator {
    /// Binds the coordinator's endpoint and starts its network thread. Workers may connect
    /// from now on; they are admitted once [`Coordinator::run`] is called.
    pub fn bind(cfg: CoordinatorConfig) -> Result<Self, DistError> {
        if cfg.workers == 0 {
            return Err(DistError::Config("a run needs at least one worker".into()));
        }
        let rt = runtime().map_err(|e| DistError::Shell(format!("cannot start: {e}")))?;
        let (events_tx, events) = mpsc::channel();
        let (cmds, cmds_rx) = tokio::sync::mpsc::unbounded_channel();
        let hub = HubConfig {
            listen: cfg.listen,
            credential: &cfg.credential,
            ca: &cfg.ca,
            scene_hash: cfg.scene_hash,
            workers: cfg.workers,
            join_timeout: cfg.join_timeout,
            failure_timeout: cfg.failure_timeout,
        };
        let addr = spawn_hub(&rt, hub, events_tx, cmds_rx)?;
        Ok(Self {
            runtime: Some(rt),
            addr,
            cmds,
            events,
            cfg,
            began: Instant::now(),
            faults: Vec::new(),
        })
    }

    /// The address workers join at.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Arms a misbehaviour to inject during [`Coordinator::run`] (tests of the workers'
    /// checks of the migration protocol).
    pub fn inject_fault(&mut self, fault: CoordFault) {
        self.faults.push(fault);
    }

    /// Runs `actors` on the workers as [`run_coordinator`] describes.
    ///
    /// # Errors
    ///
    /// [`DistError::Config`] or [`DistError::Topology`] before anything runs;
    /// [`DistError::JoinTimeout`] if workers are missing; then the first failure of the
    /// run: [`DistError::Actor`], [`DistError::Reducer`], [`DistError::Protocol`],
    /// [`DistError::Worker`] or [`DistError::WorkerLost`]. Every worker is told to stop.
    pub fn run<A, F>(self, actors: Vec<A>, reduce: F) -> Result<DistOutcome<A>, DistError>
    where
        A: Actor,
        A::Message: WireMessage,
        A::Report: Serialize + DeserializeOwned,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        self.run_from(Start::Fresh(actors), reduce, None)
    }

    /// Runs the actors of `start` (fresh, or frozen at the run's first step by a
    /// checkpoint) as [`Coordinator::run`] does, calling `on_checkpoint` at every
    /// checkpoint boundary ([`CoordinatorConfig::checkpoint_every`]) with every actor
    /// frozen there. The placement applies to resumed actors as to fresh ones.
    ///
    /// # Errors
    ///
    /// Those of [`Coordinator::run`]; [`DistError::Config`] if a resumed actor is frozen
    /// at another step than the run's first.
    pub fn run_from<A, F>(
        mut self,
        start: Start<A>,
        mut reduce: F,
        mut on_checkpoint: Option<OnCheckpoint<'_, A>>,
    ) -> Result<DistOutcome<A>, DistError>
    where
        A: Actor,
        A::Message: WireMessage,
        A::Report: Serialize + DeserializeOwned,
        F: FnMut(u64, Vec<(ActorId, A::Report)>) -> Result<(), A::Error>,
    {
        let workers = self.cfg.workers;
        let resume = matches!(start, Start::Resume(_));
        let (actors, messages) = saving::hand_out(start, self.cfg.steps.start)?;
        let placement = std::mem::take(&mut self.cfg.placement);
        if placement.len() != actors.len() {
            return Err(DistError::Config(format!(
                "placement names {} workers for {} actors",
                placement.len(),
                actors.len()
            )));
        }
        if let Some(bad) = placement.iter().find(|&&w| w as usize >= workers) {
            return Err(DistError::Config(format!(
                "placement names worker {bad}, but the run has {workers} workers"
            )));
        }
        Topology::new(&actors).map_err(DistError::Topology)?;
        let table: Vec<(ActorId, u32)> = actors
            .iter()
            .map(Actor::id)
            .zip(placement.iter().copied())
            .collect();
        let mut packed: Vec<Vec<ToWorker>> = (0..workers).map(|_| Vec::new()).collect();
        for (message, &w) in messages.into_iter().zip(&placement) {
            packed[w as usize].push(message);
        }
        let total = actors.len();
        drop(actors);
        let steps = self.cfg.steps.clone();
        let lag = DEFAULT_REDUCER_LAG;
        let plan = Plan {
            job: std::mem::take(&mut self.cfg.job),
            actors: packed,
            table: table.clone(),
            steps: steps.clone(),
            horizon: steps.start.saturating_add(lag),
            segment: self.cfg.segment,
            checkpoint_every: self.cfg.checkpoint_every,
            resume,
        };
        self.command(CoordCmd::Begin(plan))?;

        let cuts = Cuts {
            origin: steps.start,
            segment: self.cfg.segment,
            checkpoint: self.cfg.checkpoint_every,
        };
        let mut epochs = Epochs::new(table, workers, steps.clone(), cuts);
        let mut saving = Saving::<A>::new();
        // The loads of the current window's segments so far, when checkpoints cut it.
        let mut window: Option<SegmentLoads> = None;
        let mut rebalance = self.cfg.rebalance.take();
        let mut progress: Progress<A::Report> = Progress::new(steps.clone(), total, lag + 2);
        let mut next = vec![steps.start; workers];
        let mut ready = vec![false; workers];
        let mut finals: Vec<Option<(WorkerStats, Vec<A>)>> = (0..workers).map(|_| None).collect();
        let mut horizon = steps.start.saturating_add(lag);
        let mut started: Option<Instant> = None;
        // Where the actors ended the run, if before `steps.end`.
        let mut run_end: Option<u64> = None;
        let mut stepping = Duration::ZERO;
        if total == 0 {
            // Every step is trivially complete, as in a local run.
            while let Some((step, reports)) = progress.poll_complete() {
                if let Err(source) = reduce(step, reports) {
                    let source = Box::new(source);
                    let failed = Candidate {
                        rank: (0, step, u64::MAX, 0),
                        error: DistError::Reducer { step, source },
                    };
                    return Err(self.fail(failed));
                }
            }
        }
        let protocol = |w: u32, detail: String| DistError::Protocol {
            peer: format!("worker {w}"),
            detail,
        };
        let failure = 'events: loop {
            let Ok(event) = self.events.recv() else {
                break self.candidate(DistError::Shell("the network thread stopped".into()), 0);
            };
            match event {
                CoordEvent::Joined { worker, listen } => {
                    tracing::info!(worker, %listen, "worker joined");
                }
                CoordEvent::Ready(w) => {
                    if std::mem::replace(&mut ready[w as usize], true) {
                        break self.candidate(protocol(w, "ready twice".into()), 0);
                    }
                    if ready.iter().all(|&r| r) {
                        tracing::info!(workers, "every worker is ready: starting");
                        self.command(CoordCmd::Start)?;
                        started = Some(Instant::now());
                    }
                }
                CoordEvent::Steps(w, batch) => {
                    let (k, count) = (w as usize, epochs.count(w));
                    for report in batch {
                        let in_segment = epochs.is_running() && report.step < epochs.current().end;
                        if report.step != next[k] || count == 0 || !in_segment {
                            let detail = format!("reported step {} out of turn", report.step);
                            break 'events self.candidate(protocol(w, detail), 0);
                        }
                        let mut reports = Vec::with_capacity(report.reports.len());
                        let mut bad = None;
                        for (id, bytes) in &report.reports {
                            if epochs.owner(*id) != Some(w) {
                                bad = Some(format!("report of actor {id}, which it does not run"));
                                break;
                            }
                            match crate::unpack::<A::Report>(bytes) {
                                Ok(r) => reports.push((*id, r)),
                                Err(e) => {
                                    bad = Some(format!("report of actor {id}: {e}"));
                                    break;
                                }
                            }
                        }
                        let handled = match bad {
                            Some(detail) => Err(detail),
                            None => progress.handle_completed(report.step, count, reports),
                        };
                        if let Err(detail) = handled {
                            break 'events self.candidate(protocol(w, detail), 0);
                        }
                        if report.ends_run {
                            // The actors ended the run early (all at the same step).
                            let end = report.step + 1;
                            if let Some(e) = run_end.filter(|&e| e != end) {
                                let detail = format!("run ended at step {end}, others at {e}");
                                break 'events self.candidate(protocol(w, detail), 0);
                            }
                            run_end = Some(end);
                            progress.end_at(end);
                        }
                        next[k] += 1;
                        let mut failed = None;
                        while let Some((step, reports)) = progress.poll_complete() {
                            let reduced = reduce(step, reports);
                            if step + 1 == progress.end() {
                                stepping = started.map_or(Duration::ZERO, |t| t.elapsed());
                            }
                            if let Err(source) = reduced {
                                let source = Box::new(source);
                                failed = Some(Candidate {
                                    rank: (0, step, u64::MAX, 0),
                                    error: DistError::Reducer { step, source },
                                });
                                break;
                            }
                        }
                        if let Some(failed) = failed {
                            break 'events failed;
                        }
                        let wanted = progress.base().saturating_add(lag);
                        if wanted >= horizon + (lag / 4).max(1) {
                            horizon = wanted;
                            self.command(CoordCmd::Horizon(horizon))?;
                        }
                    }
                }
                CoordEvent::SegmentDone(w, done) => {
                    let k = w as usize;
                    if next[k] < done.end && epochs.count(w) > 0 {
                        let detail = format!("segment done at {} after step {}", done.end, next[k]);
                        break self.candidate(protocol(w, detail), 0);
                    }
                    let loads = match epochs.segment_done(w, done) {
                        Err(detail) => break self.candidate(protocol(w, detail), 0),
                        Ok(None) => continue,
                        Ok(Some(loads)) => loads,
                    };
                    // Checkpoints cut the run too: the placement changes only at the end of
                    // a window, from the loads of all its segments.
                    let loads = match window.take() {
                        Some(mut earlier) => {
                            earlier.absorb(loads);
                            earlier
                        }
                        None => loads,
                    };
                    let placement = match rebalance.as_mut() {
                        Some(choose) if epochs.ends_window() => choose(&loads),
                        Some(_) => {
                            window = Some(loads.clone());
                            None
                        }
                        None => None,
                    };
                    let mut table = match epochs.next_epoch(placement) {
                        Ok(table) => table,
                        Err(detail) => break self.candidate(DistError::Config(detail), 0),
                    };
                    next.iter_mut().for_each(|n| *n = loads.steps.end);
                    tracing::info!(
                        epoch = table.epoch,
                        at = table.at,
                        migrations = epochs.migrations(),
                        "new epoch"
                    );
                    for fault in self.faults.iter().filter(|f| f.at() == table.at) {
                        match fault {
                            CoordFault::StaleEpoch { .. } => table.epoch -= 1,
                            CoordFault::FutureEpoch { .. } => table.epoch += 1,
                            CoordFault::MisrouteMigrant { .. } => {}
                        }
                    }
                    self.command(CoordCmd::Broadcast(ToWorker::Epoch(table)))?;
                }
                CoordEvent::Migrant(w, migrant) => {
                    let to = match epochs.migrant(w, &migrant) {
                        Ok(to) => to,
                        Err(detail) => break self.candidate(protocol(w, detail), 0),
                    };
                    let at = epochs.current().end;
                    let misroute = CoordFault::MisrouteMigrant { at };
                    if let Some(k) = self.faults.iter().position(|f| *f == misroute) {
                        self.faults.remove(k);
                        let copy = ToWorker::Migrant(migrant.clone());
                        self.command(CoordCmd::Relay(w, copy))?;
                    }
                    self.command(CoordCmd::Relay(to, ToWorker::Migrant(migrant)))?;
                }
                CoordEvent::Saved(w, copy) => {
                    let at = epochs.current().end;
                    let checked = epochs.saved(w, &copy).and_then(|()| saving.add(&copy, at));
                    if let Err(detail) = checked {
                        break self.candidate(protocol(w, detail), 0);
                    }
                }
                CoordEvent::Installed(w, epoch) => match epochs.installed(w, epoch) {
                    Err(detail) => break self.candidate(protocol(w, detail), 0),
                    Ok(false) => {}
                    Ok(true) => {
                        if let Some(at) = epochs.take_checkpoint() {
                            let frozen = saving.take();
                            if let Some(save) = on_checkpoint.as_mut() {
                                save(at, frozen);
                            }
                        }
                        let segment = epochs.current();
                        tracing::debug!(epoch, ?segment, "every worker installed: starting");
                        self.command(CoordCmd::Start)?;
                    }
                },
                CoordEvent::Final(w, report, bytes) => {
                    let k = w as usize;
                    let count = epochs.count(w);
                    // The last segment, or the one in which the actors ended the run.
                    let last = epochs.is_running()
                        && (epochs.current().end >= steps.end || run_end.is_some());
                    let end = run_end.unwrap_or(steps.end);
                    let complete = last && (next[k] >= end || count == 0);
                    if !complete || bytes.len() != count || finals[k].is_some() {
                        let detail = format!("final report with {} actors", bytes.len());
                        break self.candidate(protocol(w, detail), 0);
                    }
                    let mut unpacked = Vec::with_capacity(bytes.len());
                    for b in &bytes {
                        match crate::unpack::<A>(b) {
                            Ok(a) if epochs.owner(a.id()) == Some(w) => unpacked.push(a),
                            Ok(a) => {
                                let detail =
                                    format!("final state of actor {}, not its own", a.id());
                                return Err(self.fail(self.candidate(protocol(w, detail), 0)));
                            }
                            Err(e) => {
                                let detail = format!("final state: {e}");
                                return Err(self.fail(self.candidate(protocol(w, detail), 0)));
                            }
                        }
                    }
                    finals[k] = Some((report.stats, unpacked));
                    if run_end.is_some() {
                        // Workers without actors in a segment the run ended in wait for
                        // the next epoch instead: they have nothing to report.
                        for (j, f) in finals.iter_mut().enumerate() {
                            if f.is_none() && epochs.count(j as u32) == 0 {
                                let stats = WorkerStats {
                                    worker: j as u32,
                                    off_cpu: Some(Duration::ZERO),
                                    ..WorkerStats::default()
                                };
                                *f = Some((stats, Vec::new()));
                            }
                        }
                    }
                    if finals.iter().all(Option::is_some) {
                        let moved = (epochs.epoch(), epochs.migrations());
                        let run = steps.start..run_end.unwrap_or(steps.end);
                        return self.finish(finals, run, stepping, moved);
                    }
                }
                other => match self.classify(other, progress.base(), 0) {
                    Some(c) => break c,
                    None => continue,
                },
            }
        };
        let base = progress.base();
        Err(self.fail_at(failure, base))
    }

    fn command(&self, cmd: CoordCmd) -> Result<(), DistError> {
        self.cmds
            .send(cmd)
            .map_err(|_| DistError::Shell("the network thread stopped".into()))
    }

    /// Ends a complete run: tells the workers, returns the actors and stats.
    fn finish<A: Actor>(
        mut self,
        finals: Vec<Option<(WorkerStats, Vec<A>)>>,
        steps: Range<u64>,
        stepping: Duration,
        (epochs, migrations): (u64, u64),
    ) -> Result<DistOutcome<A>, DistError> {
        let (done, finished) = mpsc::channel();
        if self.command(CoordCmd::Finish { done }).is_ok() {
            let _ = finished.recv_timeout(3 * LINGER);
        }
        self.shutdown();
        let span = steps.end.saturating_sub(steps.start);
        let mut halo_bytes = vec![0u64; usize::try_from(span).unwrap_or(0)];
        let mut workers = Vec::with_capacity(finals.len());
        let mut actors = Vec::new();
        for (stats, mut mine) in finals.into_iter().flatten() {
            for (total, bytes) in halo_bytes.iter_mut().zip(&stats.halo_bytes) {
                *total += bytes;
            }
            workers.push(stats);
            actors.append(&mut mine);
        }
        actors.sort_by_key(Actor::id);
        let stats = DistStats {
            wall: self.began.elapsed(),
            stepping,
            steps: span,
            workers,
            halo_bytes,
            epochs,
            migrations,
        };
        Ok(DistOutcome { actors, stats })
    }

    fn shutdown(&mut self) {
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_secs(1));
        }
    }
}

impl Drop for Coordinator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

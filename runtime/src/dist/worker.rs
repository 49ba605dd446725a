//! A worker: joins a coordinator, runs its share of the actors, trades halos with its peers.
//!
//! Two phases, because the worker only learns the concrete actor type from the job:
//! [`connect_worker`] joins (TLS, handshake, node id) and waits until the coordinator hands
//! out the job; [`Worker::run`] then unpacks the worker's actors, runs them with dataflow on
//! a fixed pool of compute threads, and reports each step and the final states.
//!
//! On the calling thread of [`Worker::run`] (the *driver*): unpacking, setting up the
//! scheduler (the same one [`crate::exec::LocalExecutor`] uses, with remote neighbours),
//! gathering step completions into one report per step (see `reports`), and packing the
//! final states. A run cut into segments repeats the setting up and running per segment,
//! with the boundary in between (freezing, migrants, the next epoch: see `segment`).
//! Co-located neighbours exchange messages in memory (moved, never serialised); messages to
//! actors on other workers are batched per peer and step (see `halo`). The network thread
//! (see `worker_shell`) never runs actor code.

use std::net::SocketAddr;
use std::ops::Range;
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;
use std::time::Duration;

use serde::Serialize;
use tokio::sync::mpsc::UnboundedSender;

use crate::actor::{Actor, Inbox};
use crate::exec::{run_pool, ExecError, Shared, DEFAULT_REDUCER_LAG};
use crate::net::{CaCertificate, NodeCredential};

use super::error::DistError;
use super::halo::Batcher;
use super::progress::Progress;
use super::protocol::{Assignment, Failure, FinalReport, ToCoordinator};
use super::segment::{build_segment, thaw, Cuts, RunState};
use super::shell::{runtime, LINGER};
use super::stats::WorkerStats;
use super::wire::WireMessage;
use super::worker_shell::{spawn_shell, NetEvent, ShellCmd, ShellConfig, WorkerNet};
use super::worker_totals::Totals;

mod reports;

/// How a worker joins a run.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    /// The coordinator's address. Its certificate must name that IP address (node
    /// certificates always name the loopback addresses).
    pub join: SocketAddr,
    /// Where to accept connections from peer workers (port 0 picks a free port; an
    /// unspecified IP is replaced by the one the coordinator sees).
    pub listen: SocketAddr,
    /// Compute threads; 0 means [`std::thread::available_parallelism`].
    pub threads: usize,
    /// This node's credential, signed by the cluster CA.
    pub credential: NodeCredential,
    /// The cluster CA, the only trust anchor.
    pub ca: CaCertificate,
    /// Hash of the run's scene; the coordinator refuses a worker with another.
    pub scene_hash: [u8; 32],
    /// Makes every actor step this many times slower (≥ 1; 1 = full speed) by sleeping
    /// after it, to emulate a slower or shared node in tests and demonstrations.
    pub slowdown: f64,
}

/// A fault to inject into a worker, for tests of failure handling. Each triggers once the
/// worker's actors have all completed step `after`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Fault {
    /// Close the endpoint at once, as if the process died.
    Crash {
        /// The step after which to crash.
        after: u64,
    },
    /// Stop sending anything (heartbeats included), as if the process hung.
    Freeze {
        /// The step after which to freeze.
        after: u64,
    },
    /// Send `payload` as a halo frame to the lowest-id peer.
    Halo {
        /// The step after which to send it.
        after: u64,
        /// The frame's payload.
        payload: Vec<u8>,
    },
    /// Close the endpoint right after sending the migrants of the change to `epoch`,
    /// before receiving its own, as if the process died in the middle of a migration.
    /// (Not step-triggered: it applies at that epoch change.)
    CrashInMigration {
        /// The epoch being installed.
        epoch: u64,
    },
}

impl Fault {
    fn after(&self) -> Option<u64> {
        match self {
            Fault::Crash { after } | Fault::Freeze { after } | Fault::Halo { after, .. } => {
                Some(*after)
            }
            Fault::CrashInMigration { .. } => None,
        }
    }
}

/// A worker's actors at the start of a run, by ascending id, with their inboxes for its
/// first step if they resume from a checkpoint.
type Received<A> = (Vec<A>, Option<Vec<Inbox<<A as Actor>::Message>>>);

/// A worker that joined a run and holds its assignment; [`Worker::run`] runs it.
///
/// Dropping it without running closes its connections, which fails the run.
pub struct Worker {
    runtime: Option<tokio::runtime::Runtime>,
    threads: usize,
    slowdown: f64,
    pub(super) assignment: Assignment,
    pub(super) events: Receiver<NetEvent>,
    ctl: UnboundedSender<ToCoordinator>,
    pub(super) cmds: UnboundedSender<ShellCmd>,
    pub(super) net: Arc<WorkerNet>,
    pub(super) faults: Vec<Fault>,
}

impl std::fmt::Debug for Worker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Worker")
            .field("node", &self.assignment.node)
            .field("threads", &self.threads)
            .field("steps", &self.assignment.steps)
            .finish_non_exhaustive()
    }
}

/// Joins the coordinator at `cfg.join` and waits for the job: returns the worker and the
/// job's bytes (the scene, for grainflow), from which the caller picks the actor type.
///
/// The coordinator numbers workers 0, 1, … in the order they join (a joining worker
/// introduces itself as [`super::protocol::UNASSIGNED_NODE`]); [`Worker::node`] tells.
/// Blocks until every worker of the run has joined.
///
/// # Errors
///
/// [`DistError::Net`] if the endpoint cannot be bound or the coordinator reached,
/// [`DistError::Handshake`] if TLS or the handshake fails (another CA, another scene),
/// [`DistError::Stopped`] if the coordinator gives up (join timeout),
/// [`DistError::CoordinatorLost`] if it goes away.
pub fn connect_worker(cfg: WorkerConfig) -> Result<(Worker, Vec<u8>), DistError> {
    let rt = runtime().map_err(|e| DistError::Shell(format!("cannot start: {e}")))?;
    let (events_tx, events) = mpsc::channel();
    let (ctl, ctl_rx) = tokio::sync::mpsc::unbounded_channel();
    let (cmds, cmds_rx) = tokio::sync::mpsc::unbounded_channel();
    let net = Arc::new(WorkerNet::new(cfg.scene_hash, events_tx, ctl.clone()));
    let shell = ShellConfig {
        join: cfg.join,
        listen: cfg.listen,
        credential: &cfg.credential,
        ca: &cfg.ca,
    };
    spawn_shell(&rt, shell, net.clone(), ctl_rx, cmds_rx)?;
    let threads = if cfg.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        cfg.threads
    };
    let mut worker = Worker {
        runtime: Some(rt),
        threads,
        slowdown: if cfg.slowdown.is_finite() {
            cfg.slowdown.max(1.0)
        } else {
            1.0
        },
        assignment: Assignment {
            node: 0,
            steps: 0..0,
            horizon: 0,
            epoch: 0,
            table: Vec::new(),
            listen: Vec::new(),
            actors: 0,
            segment: 0,
            checkpoint_every: 0,
            resume: false,
        },
        events,
        ctl,
        cmds,
        net,
        faults: Vec::new(),
    };
    match worker.next_event() {
        Ok(NetEvent::Assigned(a)) => worker.assignment = a,
        Ok(other) => return Err(worker.unexpected(&other, "its assignment")),
        Err(err) => return Err(worker.fail_setup(err)),
    }
    match worker.next_event() {
        Ok(NetEvent::Job(job)) => Ok((worker, job)),
        Ok(other) => Err(worker.unexpected(&other, "the job")),
        Err(err) => Err(worker.fail_setup(err)),
    }
}

impl Worker {
    /// This worker's id in the run.
    pub fn node(&self) -> u32 {
        self.assignment.node
    }

    /// The run's scene hash: the one this worker was given, or the coordinator's.
    pub fn scene_hash(&self) -> [u8; 32] {
        self.net.scene_hash()
    }

    /// The steps of the run.
    pub fn steps(&self) -> std::ops::Range<u64> {
        self.assignment.steps.clone()
    }

    /// Arms a fault to inject during [`Worker::run`] (tests of failure handling).
    pub fn inject_fault(&mut self, fault: Fault) {
        self.faults.push(fault);
    }

    /// Runs this worker's actors (of type `A`, which the job determines) to the end of the
    /// run, then returns once the coordinator confirms that every worker finished.
    ///
    /// # Errors
    ///
    /// [`DistError::Actor`] if one of its actors fails (the coordinator learns it too),
    /// [`DistError::Protocol`] if a peer or the coordinator sends malformed data,
    /// [`DistError::WorkerLost`] if a link to a peer fails, [`DistError::Stopped`] if the
    /// run failed elsewhere, [`DistError::CoordinatorLost`] if the coordinator goes away.
    pub fn run<A>(mut self) -> Result<(), DistError>
    where
        A: Actor,
        A::Message: WireMessage,
        A::Report: Serialize,
    {
        let result = self.drive::<A>();
        let linger = match &result {
            Ok(()) => false,
            Err(err) => self.report(err),
        };
        self.shutdown(linger);
        result
    }

    /// Reports a failure this worker found itself; returns whether one was reported.
    fn report(&self, err: &DistError) -> bool {
        let failure = match err {
            DistError::Actor {
                actor,
                step,
                message,
            } => Failure::Actor {
                actor: *actor,
                step: *step,
                message: message.clone(),
            },
            DistError::Topology(detail)
            | DistError::Config(detail)
            | DistError::Worker { detail, .. } => Failure::Internal {
                detail: detail.clone(),
            },
            DistError::Snapshot(e) => Failure::Internal {
                detail: e.to_string(),
            },
            // Already reported by the shell, or news from the coordinator itself.
            _ => {
                return matches!(
                    err,
                    DistError::Protocol { .. } | DistError::WorkerLost { .. }
                )
            }
        };
        self.net.report(failure);
        true
    }

    pub(crate) fn next_event(&self) -> Result<NetEvent, DistError> {
        match self.events.recv() {
            Ok(NetEvent::Failed(err)) => Err(err),
            Ok(event) => Ok(event),
            Err(_) => Err(DistError::Shell("the network thread stopped".into())),
        }
    }

    fn unexpected(&mut self, got: &NetEvent, wanted: &str) -> DistError {
        self.unexpected_kind(&format!("{got:?}"), wanted)
    }

    /// As `unexpected`, for a message too big to print: named by its `kind`.
    fn unexpected_kind(&mut self, kind: &str, wanted: &str) -> DistError {
        let err = DistError::Protocol {
            peer: "the coordinator".into(),
            detail: format!("sent {kind} where {wanted} was due"),
        };
        self.shutdown(false);
        err
    }

    fn fail_setup(&mut self, err: DistError) -> DistError {
        self.shutdown(false);
        err
    }

    /// Closes every connection and stops the network thread.
    fn shutdown(&mut self, linger: bool) {
        let Some(rt) = self.runtime.take() else {
            return;
        };
        let (done, closed) = mpsc::channel();
        if self.cmds.send(ShellCmd::Shutdown { linger, done }).is_ok() {
            let _ = closed.recv_timeout(3 * LINGER);
        }
        rt.shutdown_timeout(Duration::from_secs(1));
    }

    fn drive<A>(&mut self) -> Result<(), DistError>
    where
        A: Actor,
        A::Message: WireMessage,
        A::Report: Serialize,
    {
        let a = self.assignment.clone();
        let (mut actors, mut inboxes) = self.receive_actors::<A>(&a)?;
        let mut run = RunState::new(&a);
        run.slowdown = self.slowdown;
        let mut totals = Totals::new(&a);
        let mut first = a.steps.start;
        let cuts = Cuts {
            origin: a.steps.start,
            segment: a.segment,
            checkpoint: a.checkpoint_every,
        };
        loop {
            let end = cuts.next(first, a.steps.end);
            let last = end >= a.steps.end;
            let horizon = self.net.horizon().max(a.horizon);
            let seg = build_segment(a.node, actors, inboxes, first..end, horizon, last, &mut run)?;
            let report = if first == a.steps.start {
                ToCoordinator::Ready
            } else {
                ToCoordinator::Installed(run.epoch)
            };
            let install = ShellCmd::Install {
                sink: seg.sink.clone(),
                peers: seg.new_peers,
                report,
            };
            self.cmds
                .send(install)
                .map_err(|_| DistError::Shell("the network thread stopped".into()))?;
            match self.next_event()? {
                NetEvent::Start => {}
                other if first == a.steps.start => return Err(self.unexpected(&other, "the start")),
                other => {
                    let detail = format!("sent {other:?} where the start at {first} was due");
                    return Err(self.coordinator_error(detail));
                }
            }
            let ended_early = self.run_segment::<A>(
                &seg.shared,
                &seg.batcher,
                seg.count,
                first..end,
                &mut totals,
            )?;
            totals.add_halo_bytes(first, &seg.batcher);
            drop(seg.batcher);
            if last || ended_early {
                let (done, actor_compute) = seg.shared.finish().map_err(exec_error)?;
                totals.add_compute(actor_compute);
                // The peers' frame queues close: nothing more goes to them.
                drop(run.links);
                return self.finish_run(&a, done, totals);
            }
            let frozen = self.freeze_segment(&seg.shared, end)?;
            let Some((next, next_inboxes)) = self.migrate(frozen, end, &mut run)? else {
                // The run ended within this segment on the other workers (this one ran
                // no actor in it): the coordinator finished without an epoch.
                return Ok(());
            };
            (actors, inboxes, first) = (next, Some(next_inboxes), end);
        }
    }

    /// Receives the worker's actors after the job, by ascending id: packed ones, or frozen
    /// ones with their inboxes for the first step in a run resumed from a checkpoint.
    fn receive_actors<A>(&mut self, a: &Assignment) -> Result<Received<A>, DistError>
    where
        A: Actor,
        A::Message: WireMessage,
    {
        let mut actors = Vec::with_capacity(a.actors as usize);
        for _ in 0..a.actors {
            let event = self.next_event()?;
            match event {
                NetEvent::Actor(bytes) if !a.resume => {
                    actors.push((crate::unpack::<A>(&bytes)?, Vec::new()))
                }
                NetEvent::Migrant(m) if a.resume && m.epoch == 0 => {
                    let frozen = thaw::<A>(&m, a.steps.start).map_err(|detail| {
                        self.coordinator_error(format!("resumed actor {}: {detail}", m.actor))
                    })?;
                    actors.push(frozen);
                }
                // Named, not printed: an actor's state is megabytes.
                NetEvent::Actor(_) => {
                    return Err(self.unexpected_kind("an Actor", "a resumed actor"))
                }
                NetEvent::Migrant(_) => return Err(self.unexpected_kind("a Migrant", "an actor")),
                other => return Err(self.unexpected(&other, "an actor")),
            }
        }
        actors.sort_by_key(|(actor, _)| actor.id());
        let (actors, inboxes) = actors.into_iter().unzip();
        Ok((actors, a.resume.then_some(inboxes)))
    }

    /// Runs one segment's steps on the compute pool, reporting each step. Returns whether
    /// the actors ended the run within it.
    fn run_segment<A>(
        &self,
        shared: &Arc<Shared<A>>,
        batcher: &Batcher<A::Message>,
        count: usize,
        steps: Range<u64>,
        totals: &mut Totals,
    ) -> Result<bool, DistError>
    where
        A: Actor,
        A::Message: WireMessage,
        A::Report: Serialize,
    {
        let threads = self.threads.min(count).max(1);
        let mut progress = Progress::new(steps.clone(), count, DEFAULT_REDUCER_LAG + 2);
        if count > 0 && !steps.is_empty() {
            let net_before = self.network_thread_cpu();
            let driven = run_pool(shared, threads, batcher, |events| {
                self.drive_steps::<A>(events, &mut progress, batcher)
            });
            totals.add_network_thread(net_before, self.network_thread_cpu());
            let (reported, t, n) = driven;
            totals.pool.add(&t);
            totals.threads = totals.threads.max(n);
            if let Err(err) = reported {
                shared.halt();
                return Err(err);
            }
        } else {
            // Nothing runs here: no step to report (the coordinator expects none).
            return Ok(false);
        }
        if let Some(failure) = shared.take_failure() {
            return Err(exec_error(failure));
        }
        if !progress.is_done() {
            // The network thread halted the run: its failure is on the way.
            return Err(self
                .next_event()
                .err()
                .unwrap_or_else(|| DistError::Shell("compute stopped without a failure".into())));
        }
        // Not `progress.end() < steps.end`: actors that end the run with the segment's last
        // step end it too (and send no messages to freeze with).
        Ok(shared.ended().is_some())
    }

    /// The CPU time the network thread has used so far, if the system tells. The runtime has
    /// one worker thread (see `shell::runtime`), on which every network task runs, so a
    /// task spawned on it reads that thread's clock. Bounded in time: a figure is not worth
    /// a hang (a network thread too busy to answer within a second gives none).
    fn network_thread_cpu(&self) -> Option<Duration> {
        let rt = self.runtime.as_ref()?;
        let reading = rt.spawn(async { crate::thread_cpu::current_thread_cpu() });
        // The timer is made inside the runtime's context, where `block_on` polls it.
        rt.block_on(async { tokio::time::timeout(Duration::from_secs(1), reading).await })
            .ok()?
            .ok()
            .flatten()
    }

    /// Ends the run on this worker: the final report and states, then waits for `Finish`.
    fn finish_run<A: Actor>(
        &mut self,
        a: &Assignment,
        actors: Vec<A>,
        totals: Totals,
    ) -> Result<(), DistError> {
        let network = totals.batching
            + Duration::from_nanos(self.net.nanos.load(std::sync::atomic::Ordering::Relaxed));
        let stats = WorkerStats {
            worker: a.node,
            actors: actors.len(),
            threads: totals.threads,
            compute: totals.pool.compute,
            idle: totals.pool.idle,
            off_cpu: totals.pool.off_cpu,
            network,
            network_thread: totals.network_thread,
            halo_bytes: totals.halo_bytes,
            actor_compute: totals.actor_compute.into_iter().collect(),
        };
        let report = FinalReport {
            actors: actors.len() as u32,
            stats,
        };
        self.send(ToCoordinator::Final(report))?;
        for actor in &actors {
            self.send(ToCoordinator::Actor(crate::pack(actor)?))?;
        }
        match self.next_event()? {
            NetEvent::Finish => Ok(()),
            other => Err(self.unexpected(&other, "the finish")),
        }
    }

    pub(crate) fn send(&self, message: ToCoordinator) -> Result<(), DistError> {
        self.ctl
            .send(message)
            .map_err(|_| DistError::Shell("the network thread stopped".into()))
    }

    fn inject<M>(&self, fault: &Fault, batcher: &Batcher<M>) {
        tracing::warn!(worker = self.assignment.node, ?fault, "injecting a fault");
        match fault {
            Fault::Crash { .. } => drop(self.cmds.send(ShellCmd::Crash)),
            Fault::Freeze { .. } => drop(self.cmds.send(ShellCmd::Freeze)),
            Fault::Halo { payload, .. } => {
                if let Some((_, frames)) = batcher.first_peer() {
                    let _ = frames.blocking_send(vec![payload.clone()]);
                }
            }
            Fault::CrashInMigration { .. } => {}
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.shutdown(false);
    }
}

/// An executor error of the worker's actors, as a distributed error.
pub(crate) fn exec_error<E: std::error::Error>(err: ExecError<E>) -> DistError {
    let (actor, step, message) = match err {
        ExecError::Actor {
            actor,
            step,
            source,
        } => (actor, step, source.to_string()),
        ExecError::Panic {
            actor,
            step,
            message,
        } => (actor, step, format!("panicked: {message}")),
        ExecError::Protocol {
            actor,
            step,
            detail,
        } => (actor, step, format!("broke the message protocol: {detail}")),
        ExecError::Topology(detail) => return DistError::Topology(detail),
        ExecError::Reducer { step, .. } => {
            return DistError::Shell(format!("no reducer runs on a worker (step {step})"))
        }
    };
    DistError::Actor {
        actor,
        step,
        message,
    }
}

//! Running a scene across worker processes, with the same physics code path as in-process.
//!
//! The coordinator side ([`Executor::Distributed`], used through [`super::run_on`]) builds the
//! blocks exactly as an in-process run does, places them on the workers (a Hilbert curve cut
//! into runs of equal load, or the user's placement), and hands them to the runtime's
//! coordinator, which steps them on the workers and calls the same reducer for every step.
//! The worker side ([`serve_worker`]) joins a coordinator, learns from the job which contact
//! law the blocks use (the law is a type parameter of the block, so it must be known before
//! the blocks can be unpacked) and runs its share.
//!
//! Results are bitwise those of an in-process run: a block's step is a pure function of its
//! state and its id-sorted inbox wherever it runs, and halos cross the network as exact bytes.

use std::cell::RefCell;
use std::net::SocketAddr;
use std::ops::Range;
use std::path::PathBuf;
use std::time::Duration;

use grainflow_runtime::dist::{
    connect_worker, Coordinator, CoordinatorConfig, DistError, Start, WorkerConfig, WorkerStats,
};
use grainflow_runtime::exec::Frozen;
use grainflow_runtime::net::{CaCertificate, NodeCredential, ANY_SCENE};
use serde::{Deserialize, Serialize};

use super::balance::{rebalancer, BalanceSetup};
use super::checkpoint;
use super::reducer::Reducer;
use super::start_placement::StartPlacement;
use super::{Plan, SimError, Timing};
use crate::block::{Block, BlockReport};
use crate::physics::{dispatch, ContactLaw, LawVisitor, MaterialProps, ModelSpec};
use crate::scene::Scene;

/// Where a run's blocks step.
pub enum Executor {
    /// On the in-process executor's compute threads.
    Local,
    /// In-process, but cut into segments at these steps: at each, every block is frozen with
    /// its pending halos, packed to bytes and resumed from them — what a migration or a
    /// checkpoint does to a block, so tests can check that nothing of the state is lost.
    LocalSegments(Vec<u64>),
    /// On worker processes, coordinated from this one.
    Distributed(Box<DistSetup>),
}

/// Called with the coordinator's address once it listens (to start local workers), on the
/// thread that runs the distributed run: local workers started there die with it (see the
/// CLI's `die_with_this_process`), so it must not be a short-lived thread.
pub type OnListening = Box<dyn FnOnce(SocketAddr) + Send>;

/// How the coordinator of a distributed run is set up.
pub struct DistSetup {
    /// Where workers join (port 0 picks a free one; see `on_listening`).
    pub listen: SocketAddr,
    /// Number of workers.
    pub workers: usize,
    /// A placement file (lines `block worker`, see [`super::placement::read_placement_file`]);
    /// `None` places blocks along a Hilbert curve.
    pub placement_file: Option<PathBuf>,
    /// The coordinator's credential.
    pub credential: NodeCredential,
    /// The cluster CA.
    pub ca: CaCertificate,
    /// Hash of the scene ([`scene_hash`]); workers started with another scene are refused.
    pub scene_hash: [u8; 32],
    /// How long to wait for every worker to join.
    pub join_timeout: Duration,
    /// Silence after which a worker is presumed lost.
    pub failure_timeout: Duration,
    /// Called once the coordinator listens, with its address.
    pub on_listening: Option<OnListening>,
    /// Dynamic load balancing (migrating blocks between windows); `None`: static placement.
    pub balance: Option<BalanceSetup>,
}

/// What a distributed run reports beyond an in-process one.
#[derive(Debug, Clone)]
pub struct DistSummary {
    /// Each worker's timings and traffic, by worker id.
    pub workers: Vec<WorkerStats>,
    /// Worker of each block, by block id.
    pub placement: Vec<u32>,
    /// Estimated load imbalance of the placement (max / mean worker load).
    pub imbalance: f64,
    /// Per worker, the share of its estimated load in blocks without a neighbour on another
    /// worker, at the start (see [`super::placement::interior_shares`]).
    pub interior: Vec<f64>,
    /// Halo bytes sent between workers per step, averaged over the run.
    pub halo_bytes_per_step: f64,
    /// Network time per step (encoding, batching, writing, decoding), averaged over steps
    /// and summed over workers.
    pub network_per_step: Duration,
    /// The network threads' CPU time per step, averaged over steps and summed over workers:
    /// all their work, where `network_per_step` counts grainflow's code alone. `None` if a
    /// worker's system does not tell.
    pub network_thread_per_step: Option<Duration>,
    /// Wall time including joining and handing out the blocks.
    pub wall_with_setup: Duration,
    /// Location-table epochs after the first: one per segment boundary (load-balancing
    /// windows and checkpoints).
    pub epochs: u64,
    /// Blocks migrated between workers.
    pub migrations: u64,
}

/// What the coordinator tells every worker: enough to pick the block type, and which old
/// VTK pieces to remove.
#[derive(Debug, Serialize, Deserialize)]
struct Job {
    model: ModelSpec,
    materials: Vec<MaterialProps>,
    /// The output directory, as the blocks write to it, and the first step whose pieces the
    /// coordinator removed from its `frames/` (every earlier piece on a fresh run, those
    /// from the checkpoint's step on when resuming; `None`: no VTK output). Each worker
    /// removes the same from its own: the directory a relative path names on another
    /// host, or on a disk of its own, is not the coordinator's. Done before the worker is
    /// ready, so no worker's removal can meet another's new pieces (the run starts once
    /// every worker is ready).
    old_pieces: Option<(PathBuf, u64)>,
}

/// The hash that identifies a run's scene: SHA-256 of the scene text and its overrides.
pub fn scene_hash(text: &str, overrides: &[String]) -> [u8; 32] {
    let mut ctx = ring::digest::Context::new(&ring::digest::SHA256);
    ctx.update(&(text.len() as u64).to_le_bytes());
    ctx.update(text.as_bytes());
    for o in overrides {
        ctx.update(&(o.len() as u64).to_le_bytes());
        ctx.update(o.as_bytes());
    }
    let mut out = [0u8; 32];
    out.copy_from_slice(ctx.finish().as_ref());
    if out == ANY_SCENE {
        out[0] = 1;
    }
    out
}

/// Runs the blocks of `start` on the workers of `setup` (the coordinator's side), writing
/// `checkpoints` at their steps: the coordinator gathers every block frozen there.
pub(super) fn run<L: ContactLaw>(
    scene: &Scene,
    plan: &Plan,
    start: checkpoint::Start<L>,
    steps: Range<u64>,
    setup: Box<DistSetup>,
    checkpoints: &mut checkpoint::Checkpoints,
    reducer: &mut Reducer,
) -> Result<(Vec<Block<L>>, Timing), SimError> {
    let setup = *setup;
    let workers = setup.workers;
    let worker_count = u32::try_from(workers)
        .map_err(|_| SimError::Distributed(DistError::Config("too many workers".into())))?;
    let blocks: Vec<&Block<L>> = match &start {
        Start::Fresh(blocks) => blocks.iter().collect(),
        Start::Resume(frozen) => frozen.iter().map(|f| &f.actor).collect(),
    };
    let owned: Vec<usize> = blocks.iter().map(|b| b.particles().n_owned).collect();
    let neighbours: Vec<&[u32]> = blocks
        .iter()
        .map(|b| grainflow_runtime::Actor::neighbours(*b))
        .collect();
    let StartPlacement {
        placement,
        imbalance,
        interior,
        ..
    } = StartPlacement::new(
        plan.blocks,
        &owned,
        &neighbours,
        worker_count,
        setup.placement_file.as_deref(),
    )?;
    let job = Job {
        model: scene.model,
        materials: scene.materials.iter().map(|m| m.props.clone()).collect(),
        old_pieces: reducer
            .vtk
            .as_ref()
            .and_then(|v| Some((v.dir().to_path_buf(), v.cleared_from()?))),
    };
    let job =
        grainflow_runtime::pack(&job).map_err(|e| SimError::Distributed(DistError::Snapshot(e)))?;
    let (segment, rebalance, counts) = match &setup.balance {
        Some(b) => {
            // An adaptive run's steps are a budget: weigh moves against the steps it would
            // take at the fixed-fraction step instead (more than it will take).
            let expected_end = match plan.adaptive {
                Some(_) => plan.steps * crate::block::clock::substeps(scene.time.integrator) + 1,
                None => steps.end,
            };
            let (callback, counts) = rebalancer(b, plan.blocks, workers, expected_end)?;
            (b.every, Some(callback), Some(counts))
        }
        None => (0, None, None),
    };
    // The reducer is shared by the reduction of every step and the checkpoints (both on
    // this thread, one after the other).
    let reducer = RefCell::new(reducer);
    // The balancer weighs blocks by their particles and contacts: keep the latest counts.
    let reduce = |step: u64, reports: Vec<(u32, BlockReport)>| {
        let has_stats = reports.iter().any(|(_, r)| r.stats.is_some());
        if let Some(counts) = counts.as_ref().filter(|_| has_stats) {
            let mut c = counts
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            for (b, r) in &reports {
                if let (Some(s), Some(slot)) = (&r.stats, c.get_mut(*b as usize)) {
                    *slot = (s.particles, s.contacts);
                }
            }
        }
        reducer.borrow_mut().reduce(step, reports)
    };
    let every = checkpoints.interval();
    let mut save = |at: u64, frozen: Vec<Frozen<Block<L>>>| {
        checkpoints.write(at, &frozen, &mut reducer.borrow_mut());
    };
    let cfg = CoordinatorConfig {
        listen: setup.listen,
        workers,
        placement: placement.clone(),
        steps,
        job,
        scene_hash: setup.scene_hash,
        credential: setup.credential,
        ca: setup.ca,
        join_timeout: setup.join_timeout,
        failure_timeout: setup.failure_timeout,
        segment,
        checkpoint_every: every,
        rebalance,
    };
    let coordinator = Coordinator::bind(cfg)?;
    tracing::info!(addr = %coordinator.local_addr(), workers, "coordinator listening");
    if let Some(started) = setup.on_listening {
        started(coordinator.local_addr());
    }
    let outcome = coordinator.run_from(start, reduce, Some(&mut save))?;
    let stats = outcome.stats;
    let steps = stats.steps.max(1);
    let network: Duration = stats.workers.iter().map(|w| w.network).sum();
    // A worker left without actors by the run's end may report no figure (it counts as
    // zero); any other worker without one makes the total unknown.
    let network_thread: Option<Duration> = stats
        .workers
        .iter()
        .map(|w| match w.network_thread {
            None if w.actors == 0 => Some(Duration::ZERO),
            t => t,
        })
        .sum();
    let halo: u64 = stats.halo_bytes.iter().sum();
    let off_cpu: Option<Duration> = stats.workers.iter().map(|w| w.off_cpu).sum();
    let timing = Timing {
        wall: stats.stepping,
        compute: stats.workers.iter().map(|w| w.compute).sum(),
        idle: stats.workers.iter().map(|w| w.idle).sum(),
        off_cpu,
        distributed: Some(DistSummary {
            halo_bytes_per_step: halo as f64 / steps as f64,
            network_per_step: network / u32::try_from(steps).unwrap_or(u32::MAX),
            network_thread_per_step: network_thread
                .map(|t| t / u32::try_from(steps).unwrap_or(u32::MAX)),
            workers: stats.workers,
            placement,
            imbalance,
            interior,
            wall_with_setup: stats.wall,
            epochs: stats.epochs,
            migrations: stats.migrations,
        }),
    };
    Ok((outcome.actors, timing))
}

/// How a worker process joins a run.
#[derive(Debug, Clone)]
pub struct WorkerOptions {
    /// The coordinator's address.
    pub join: SocketAddr,
    /// Where to accept peer workers' connections (port 0: any free port).
    pub listen: SocketAddr,
    /// Compute threads (0 = all cores).
    pub threads: usize,
    /// This worker's credential.
    pub credential: NodeCredential,
    /// The cluster CA.
    pub ca: CaCertificate,
    /// The scene's hash, if this worker was given the scene; `None` takes the
    /// coordinator's.
    pub scene_hash: Option<[u8; 32]>,
    /// Emulated slowdown of this worker's compute (≥ 1; 1 = full speed).
    pub slowdown: f64,
}

/// Joins a coordinator and runs this worker's share of the blocks to the end of the run.
/// `joined` is told the run's scene hash once the worker has joined (a worker that rejoins
/// a recovering coordinator gives it as [`WorkerOptions::scene_hash`], so that it joins
/// only a run of the same scene).
pub fn serve_worker(opts: WorkerOptions, joined: impl FnOnce([u8; 32])) -> Result<(), SimError> {
    let cfg = WorkerConfig {
        join: opts.join,
        listen: opts.listen,
        threads: opts.threads,
        credential: opts.credential,
        ca: opts.ca,
        scene_hash: opts.scene_hash.unwrap_or(ANY_SCENE),
        slowdown: opts.slowdown,
    };
    let (worker, job) = connect_worker(cfg).map_err(SimError::Join)?;
    joined(worker.scene_hash());
    let job: Job = match grainflow_runtime::unpack(&job) {
        Ok(job) => job,
        Err(e) => {
            // Dropping the worker closes its connections, which tells the coordinator.
            return Err(SimError::Distributed(DistError::Protocol {
                peer: "the coordinator".into(),
                detail: format!("unreadable job: {e}"),
            }));
        }
    };
    tracing::info!(node = worker.node(), steps = ?worker.steps(), "joined the run");
    if let Some((dir, from)) = &job.old_pieces {
        // Pieces left behind only cost disk and confusion, not the run: warn and go on.
        if let Err(e) = crate::output::vtk::remove_pieces(dir, *from) {
            let frames = dir.join("frames");
            tracing::warn!(
                "cannot remove the old VTK pieces in {}: {e}",
                frames.display()
            );
        }
    }
    dispatch(&job.model, &job.materials, RunShare { worker })
}

/// Runs a worker's blocks with the law the job named.
struct RunShare {
    worker: grainflow_runtime::dist::Worker,
}

impl LawVisitor for RunShare {
    type Output = Result<(), SimError>;

    fn visit<L: ContactLaw>(self, _law: L) -> Self::Output {
        Ok(self.worker.run::<Block<L>>()?)
    }
}

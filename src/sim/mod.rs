//! Running a scene: plan the run ([`plan`](mod@plan)), build one block actor per block with the law
//! the scene selected (monomorphised once, here), run them on an executor — in-process, or
//! on worker processes ([`distributed`]) — and gather the results.
//!
//! This is the one code path for the physics; executors only decide where and when blocks
//! step.

pub mod balance;
pub mod checkpoint;
pub mod distributed;
mod local;
pub mod placement;
pub mod plan;
mod prepare;
mod reducer;
pub mod start_placement;

use std::path::{Path, PathBuf};
use std::time::Duration;

use grainflow_runtime::dist::DistError;

use crate::block::BlockError;
use crate::output::{FinalParticle, FinalState, StatsRow};
use crate::physics::{dispatch, ContactLaw, LawVisitor};
use crate::scene::{BlocksSpec, InitialParticles, Scene};
use crate::walls::{self, WallError, WallFace};

pub use checkpoint::{CheckpointError, CheckpointLog};
pub use distributed::{serve_worker, DistSetup, DistSummary, Executor, WorkerOptions};
use local::{exec_error, run_local, run_local_segments, Timing};
use plan::last_actor_step;
pub use plan::{plan, Plan};
use prepare::prepare;
pub use prepare::{initial_state, lowest_point};
use reducer::Reducer;

/// Why a run could not start or did not finish.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The time step exceeds the critical step and `time.force` is false.
    #[error("time step {dt:.4e} s exceeds the critical step {critical:.4e} s ({reason}): lower time.dt or time.dt_fraction, or set time.force = true to run anyway")]
    TimeStepTooLarge {
        /// Requested step (s).
        dt: f64,
        /// Critical step (s).
        critical: f64,
        /// What bounds it.
        reason: String,
    },
    /// `time.dt_fraction` was given but nothing bounds the step (no particles).
    #[error("time.dt_fraction needs a critical step, but the scene has no particle to compute it from: give time.dt")]
    NoCriticalStep,
    /// An inlet's batches come faster than the time steps.
    #[error("inlets[{index}].every = {every} s is shorter than the time step {dt:.4e} s: at most one batch of an inlet enters per step; give a larger every (and count, for the same rate)")]
    InletTooFrequent {
        /// The inlet's place in the scene.
        index: usize,
        /// Its interval (s).
        every: f64,
        /// The time step (s).
        dt: f64,
    },
    /// Neither steps nor end were given.
    #[error("the scene gives neither time.steps nor time.end")]
    NoDuration,
    /// Adaptive steps spread the state across the block grid within one window.
    #[error("time.adapt_every = {every} is shorter than the block grid's diameter {diameter} (run.blocks = {blocks:?}): the state could not reach every block within a window; raise time.adapt_every to at least {diameter} or use fewer blocks")]
    AdaptiveWindowTooShort {
        /// `time.adapt_every`.
        every: u64,
        /// Largest block count along an axis, minus one.
        diameter: u64,
        /// The decomposition.
        blocks: [u32; 3],
    },
    /// Adaptive steps on an executor that needs the step count in advance.
    #[error("time.dt = \"adaptive\" cannot run as {executor}: its blocks end the run when they reach the end time, and such a run must reach the end of each segment; give a fixed time.dt or time.dt_fraction")]
    AdaptiveUnsupported {
        /// The executor that was asked for.
        executor: &'static str,
    },
    /// Blocks narrower than the halo.
    #[error("run.blocks = {blocks:?} makes blocks {width:.3e} m wide along {axis}, narrower than the halo width {halo:.3e} m (2 × largest radius + skin): use at most {max} blocks along {axis}")]
    BlocksTooNarrow {
        /// Axis name.
        axis: &'static str,
        /// The decomposition.
        blocks: [u32; 3],
        /// Block width (m).
        width: f64,
        /// Halo width (m).
        halo: f64,
        /// Largest admissible count along that axis.
        max: u32,
    },
    /// A wall cannot be used.
    #[error(transparent)]
    Wall(#[from] WallError),
    /// Output could not be written.
    #[error("{path}: {source}")]
    Io {
        /// File or directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A block stopped the run (divergence and the like).
    #[error(transparent)]
    Block(#[from] BlockError),
    /// The executor failed (a bug: topology, protocol, panic).
    #[error("executor: {0}")]
    Exec(String),
    /// A distributed run failed: a worker lost, refused or failing, or a block's error
    /// reported by its worker.
    #[error(transparent)]
    Distributed(#[from] DistError),
    /// A worker could not join a run: no coordinator there, refused (another scene, CA or
    /// protocol version, or a run that has all its workers), or the join failed.
    #[error("could not join the run: {0}")]
    Join(DistError),
    /// Load balancing cannot be set up.
    #[error(transparent)]
    Balance(#[from] balance::BalanceError),
    /// The placement file is unusable.
    #[error(transparent)]
    Placement(#[from] placement::PlacementError),
    /// A checkpoint cannot be read, or belongs to another run.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Resuming from a checkpoint on an executor that cannot.
    #[error("--resume cannot continue {executor}: resume in-process or on workers (the result is the same)")]
    ResumeUnsupported {
        /// The executor that was asked for.
        executor: &'static str,
    },
}

/// How to run (nothing here changes the results).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunOptions {
    /// Compute threads (overrides the scene's `run.threads`; 0 = all cores).
    pub threads: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Write VTK, statistics, checkpoints and the final state to the scene's output
    /// directory.
    pub write_output: bool,
    /// Continue the run from this checkpoint (written by a run of the same scene) instead
    /// of starting from the scene's initial state.
    pub resume: Option<PathBuf>,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// The plan that was run.
    pub plan: Plan,
    /// The composed law's name.
    pub model: String,
    /// Final particle states, by id.
    pub final_state: FinalState,
    /// Number of particles at the end.
    pub particles: usize,
    /// Particles the sinks removed (all of them, since the run's start).
    pub removed: u64,
    /// Particles the inlets added (all of them, since the run's start).
    pub inserted: u64,
    /// Wall-clock time of the stepping (s).
    pub wall: Duration,
    /// Compute time summed over threads.
    pub compute: Duration,
    /// Idle (waiting) time summed over threads.
    pub idle: Duration,
    /// Time the compute threads spent off the CPU while not waiting for work (preempted by
    /// other threads or processes, or the machine's core held by its host), where the
    /// system tells.
    pub off_cpu: Option<Duration>,
    /// Workers, placement and traffic, for a distributed run.
    pub distributed: Option<DistSummary>,
    /// Time steps run (the plan's count, or an adaptive run's own).
    pub steps: u64,
    /// Particle-steps per second of wall time.
    pub particle_steps_per_second: f64,
    /// Neighbour-list rebuilds summed over blocks.
    pub rebuilds: u64,
    /// Particle hand-offs between blocks.
    pub handoffs: u64,
    /// First statistics row.
    pub first_stats: Option<StatsRow>,
    /// Last statistics row.
    pub last_stats: Option<StatsRow>,
    /// Statistics rows with at least one contact (with `output.stats_every = 1`, the steps
    /// in contact).
    pub contact_rows: u64,
    /// The largest overlap ratio of any statistics row.
    pub peak_overlap_ratio: f64,
    /// Output directory, when output was written.
    pub output_dir: Option<PathBuf>,
    /// Checkpoints written, and the one the run resumed from.
    pub checkpoints: CheckpointLog,
}

/// Runs `scene` (a copy of it: see [`run_owned`] to save the memory of the copy).
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunSummary, SimError> {
    run_owned(scene.clone(), opts)
}

/// Runs `scene`, moving its particles into the blocks (the scene's particle arrays are freed
/// once the blocks are built, so they do not weigh on the run's memory).
pub fn run_owned(scene: Scene, opts: &RunOptions) -> Result<RunSummary, SimError> {
    run_on(scene, opts, Executor::Local)
}

/// Runs `scene` on `executor` (in-process or on workers), moving its particles into the
/// blocks. For the same scene, every executor gives bitwise the same final state.
pub fn run_on(
    mut scene: Scene,
    opts: &RunOptions,
    executor: Executor,
) -> Result<RunSummary, SimError> {
    // A resumed run keeps its checkpoint's decomposition, which `run.blocks = "auto"` might
    // not plan for another thread count: the plan's checks apply to the blocks it will run.
    let asked = scene.run.blocks;
    if let (BlocksSpec::Auto, Some(blocks)) = (
        asked,
        opts.resume.as_deref().and_then(checkpoint::blocks_of),
    ) {
        scene.run.blocks = BlocksSpec::Grid(blocks);
    }
    let planned = plan(&scene, opts.threads.unwrap_or(scene.run.threads));
    scene.run.blocks = asked;
    let plan = planned?;
    let faces = walls::faces(&scene.walls)?;
    let props: Vec<_> = scene.materials.iter().map(|m| m.props.clone()).collect();
    let particles = std::mem::take(&mut scene.particles);
    // Checkpoints are identified by the scene: needed to write them, to resume from one,
    // and to judge one left in the output directory.
    let checkpoint_file = scene.output.dir.join(checkpoint::FILE_NAME);
    let identity = if writes_checkpoints(&scene, opts, &executor)
        || opts.resume.is_some()
        || (opts.write_output && checkpoint_file.exists())
    {
        Some(checkpoint::scene_identity(&scene, &particles)?)
    } else {
        None
    };
    dispatch(
        &scene.model,
        &props,
        RunWithLaw {
            scene: &scene,
            particles,
            opts,
            plan,
            faces,
            executor,
            identity,
        },
    )
}

/// Whether a run writes checkpoints: in-process or on workers, with output,
/// `output.checkpoint_every > 0`.
fn writes_checkpoints(scene: &Scene, opts: &RunOptions, executor: &Executor) -> bool {
    scene.output.checkpoint_every > 0
        && opts.write_output
        && matches!(executor, Executor::Local | Executor::Distributed(_))
}

/// What a run is made of, before the law's type is known.
struct RunWithLaw<'a> {
    scene: &'a Scene,
    particles: InitialParticles,
    opts: &'a RunOptions,
    plan: Plan,
    faces: Vec<WallFace>,
    executor: Executor,
    /// The scene's identity, for a run with checkpoints or resumed from one.
    identity: Option<[u8; 32]>,
}

impl LawVisitor for RunWithLaw<'_> {
    type Output = Result<RunSummary, SimError>;

    fn visit<L: ContactLaw>(self, law: L) -> Self::Output {
        run_with_law(self, law)
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn run_with_law<L: ContactLaw>(inputs: RunWithLaw<'_>, law: L) -> Result<RunSummary, SimError> {
    let RunWithLaw {
        scene,
        particles,
        opts,
        mut plan,
        faces,
        executor,
        identity,
    } = inputs;
    let model = law.describe();
    let substeps = crate::block::clock::substeps(scene.time.integrator);
    // Moving walls and inlets bring energy in: the energy watch has no budget to hold to.
    // (Cohesion's part, bounded, is in the budget: see `prepare`.)
    let energy_enters = faces.iter().any(WallFace::moves) || !scene.inlets.is_empty();
    let with_checkpoints = writes_checkpoints(scene, opts, &executor) || opts.resume.is_some();
    if plan.adaptive.is_some() && matches!(executor, Executor::LocalSegments(_)) {
        // The packing test executor's segments must reach their ends; checkpoints, in
        // process and on workers, let the blocks end the run in any segment.
        return Err(SimError::AdaptiveUnsupported {
            executor: "a run cut into frozen segments",
        });
    }
    if opts.resume.is_some() && matches!(executor, Executor::LocalSegments(_)) {
        return Err(SimError::ResumeUnsupported {
            executor: "a run cut into frozen segments",
        });
    }
    let out_dir = scene.output.dir.clone();
    let frame_dir = opts.write_output.then(|| out_dir.clone());
    let last_step = last_actor_step(scene, &plan);
    let (start, budget, header) = match (&opts.resume, identity) {
        (Some(path), Some(identity)) => {
            let (header, mut frozen) =
                checkpoint::load::<L>(path, scene, identity, &model, last_step, substeps)?;
            drop(particles);
            // `run_on` planned the decomposition of the header it read: this one, unless
            // the file changed since (the blocks are the checkpoint's either way).
            plan.blocks = header.blocks;
            // The output intervals are those of the run being continued (their defaults
            // follow the step count, which a continued run may change).
            if let Some(first) = frozen.first() {
                let kept = first.actor.params();
                let (vtk, stats) = (kept.frame_every, kept.stats_every);
                let vtk_differs = opts.write_output && vtk != plan.vtk_every;
                if vtk_differs || stats != plan.stats_every {
                    tracing::warn!(
                        "the resumed run keeps the output intervals of the run that wrote its checkpoint: output.vtk_every = {vtk}, output.stats_every = {stats} (this scene's are {} and {})",
                        plan.vtk_every,
                        plan.stats_every
                    );
                }
                (plan.vtk_every, plan.stats_every) = (vtk, stats);
            }
            for f in &mut frozen {
                f.actor.set_frame_dir(frame_dir.clone());
            }
            let budget = header.reducer.energy_budget;
            (checkpoint::Start::Resume(frozen), budget, Some(header))
        }
        _ => {
            if let (true, Some(identity)) = (opts.write_output, identity) {
                // A fresh run rewrites the output a checkpoint there would continue.
                let path = out_dir.join(checkpoint::FILE_NAME);
                checkpoint::before_fresh_run(&path, scene, identity)?;
            }
            let p = prepare(scene, particles, opts, &plan, faces, &law);
            (checkpoint::Start::Fresh(p.blocks), p.budget, None)
        }
    };
    let resumed = header.as_ref().map(|h| (&h.reducer, h.time_steps));
    // The work the run being continued did, not counted in this process's rate.
    let particle_steps_before: u64 = match &start {
        checkpoint::Start::Resume(frozen) => frozen.iter().map(|f| f.actor.particle_steps()).sum(),
        checkpoint::Start::Fresh(_) => 0,
    };
    let mut reducer = Reducer::for_run(scene, opts, &plan, budget, energy_enters, resumed)?;
    let first_step = header.as_ref().map_or(0, |h| h.step);
    let steps = first_step..last_step + 1;
    let mut checkpoints = checkpoint::Checkpoints {
        path: opts
            .write_output
            .then(|| out_dir.join(checkpoint::FILE_NAME)),
        every: scene.output.checkpoint_every.saturating_mul(substeps),
        substeps,
        run_steps: last_step / substeps,
        identity: identity.unwrap_or_default(),
        model: model.clone(),
        blocks: plan.blocks,
        log: CheckpointLog {
            resumed_from: header.as_ref().map(|h| h.time_steps),
            ..CheckpointLog::default()
        },
    };
    let result = match (start, executor) {
        (start, Executor::Local) if with_checkpoints => {
            checkpoint::run_local(start, steps, plan.threads, &mut checkpoints, &mut reducer)
        }
        (checkpoint::Start::Fresh(blocks), Executor::Local) => {
            run_local(blocks, steps, plan.threads, |s, r| reducer.reduce(s, r))
        }
        (checkpoint::Start::Fresh(blocks), Executor::LocalSegments(cuts)) => {
            run_local_segments(blocks, steps, &cuts, plan.threads, |s, r| {
                reducer.reduce(s, r)
            })
        }
        (start, Executor::Distributed(setup)) => distributed::run(
            scene,
            &plan,
            start,
            steps,
            setup,
            &mut checkpoints,
            &mut reducer,
        ),
        (checkpoint::Start::Resume(_), Executor::Local | Executor::LocalSegments(_)) => {
            unreachable!("grainflow bug: a resumed run on an executor that cannot resume")
        }
    };
    if let Some(bar) = &reducer.progress {
        bar.finish_and_clear();
    }
    let (actors, timing) = result?;
    if let Some(e) = reducer.io_error.take() {
        return Err(SimError::Io {
            path: out_dir,
            source: std::io::Error::other(e),
        });
    }
    let steps_run = actors
        .first()
        .map_or(plan.steps, |b| b.steps_run().saturating_sub(1) / substeps);
    let rebuilds = actors.iter().map(|b| b.rebuilds()).sum();
    let removed = actors
        .iter()
        .flat_map(|b| b.removed())
        .map(|r| r.count)
        .sum();
    let inserted = actors
        .iter()
        .flat_map(|b| b.inserted())
        .map(|r| r.count)
        .sum();
    // The work this process did (a resumed run's rate counts only its own steps).
    let particle_steps = actors
        .iter()
        .map(|b| b.particle_steps())
        .sum::<u64>()
        .saturating_sub(particle_steps_before);
    let handoffs = actors.iter().map(|b| b.handoffs()).sum();
    // Gather the final state block by block, freeing each block as it is read.
    let mut final_state = FinalState::default();
    for block in actors {
        let p = block.into_particles();
        for i in 0..p.n_owned {
            final_state.push(FinalParticle {
                id: p.id[i],
                x: p.x[i],
                v: p.v[i],
                omega: p.omega[i],
                radius: p.radius[i],
                material: p.material[i],
            });
        }
    }
    final_state.sort_by_id();
    if opts.write_output && scene.output.final_state {
        let path = out_dir.join("final_state.csv");
        let names: Vec<&str> = scene.materials.iter().map(|m| m.name.as_str()).collect();
        final_state
            .write_csv(&path, &names)
            .map_err(io_err(&path))?;
    }
    // A fixed-step run keeps the checkpoint of its last step, from which a longer run
    // continues: the one it wrote there, or the one it resumed from if that was already
    // this run's last step's. Any other left in place would only resume what is done: an
    // adaptive run's (it ends where its blocks find the end time, not at a cut), an earlier
    // one when the last could not be written, or a resumed run's when it wrote none.
    let resumed_at_end = header
        .as_ref()
        .is_some_and(|h| h.finished() && h.time_steps == plan.steps);
    let kept = plan.adaptive.is_none()
        && match checkpoints.log.last_step {
            Some(step) => step == plan.steps,
            None => resumed_at_end,
        };
    if let (true, false, Some(path)) = (with_checkpoints, kept, &checkpoints.path) {
        checkpoint::remove(path)?;
    }
    checkpoints.log.kept = kept && checkpoints.path.is_some();
    let particles = final_state.len();
    Ok(RunSummary {
        steps: steps_run,
        particle_steps_per_second: particle_steps as f64
            / substeps as f64
            / timing.wall.as_secs_f64().max(1e-9),
        plan,
        model,
        final_state,
        particles,
        removed,
        inserted,
        wall: timing.wall,
        compute: timing.compute,
        idle: timing.idle,
        off_cpu: timing.off_cpu,
        distributed: timing.distributed,
        rebuilds,
        handoffs,
        first_stats: reducer.first_row,
        last_stats: reducer.last_row,
        contact_rows: reducer.contact_rows,
        peak_overlap_ratio: reducer.peak_overlap_ratio,
        output_dir: opts.write_output.then_some(out_dir),
        checkpoints: checkpoints.log,
    })
}

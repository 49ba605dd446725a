//! Running a scene: plan the run ([`plan`]), build one block actor per block with the law
//! the scene selected (monomorphised once, here), run them on an executor — in-process, or
//! on worker processes ([`distributed`]) — and gather the results.
//!
//! This is the one code path for the physics; executors only decide where and when blocks
//! step.

pub mod balance;
pub mod distributed;
pub mod placement;
pub mod plan;
mod reducer;

use std::path::{Path, PathBuf};
use std::time::Duration;

use grainflow_runtime::dist::DistError;
use grainflow_runtime::exec::{ExecError, LocalExecutor};

use crate::block::{
    AdaptiveRule, Block, BlockError, BlockGrid, BlockParams, BlockReport, StepRule,
};
use crate::output::{FinalState, StatsRow, StatsWriter, VtkSeries};
use crate::particles::{ParticleState, Particles};
use crate::physics::{dispatch, ContactLaw, LawVisitor};
use crate::scene::{InitialParticles, Scene};
use crate::walls::{self, WallError, WallFace};

pub use distributed::{serve_worker, DistSetup, DistSummary, Executor, WorkerOptions};
pub use plan::{plan, Plan};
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
    /// Load balancing cannot be set up.
    #[error(transparent)]
    Balance(#[from] balance::BalanceError),
    /// The placement file is unusable.
    #[error(transparent)]
    Placement(#[from] placement::PlacementError),
}

/// How to run (nothing here changes the results).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunOptions {
    /// Compute threads (overrides the scene's `run.threads`; 0 = all cores).
    pub threads: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Write VTK, statistics and the final state to the scene's output directory.
    pub write_output: bool,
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
    /// Number of particles.
    pub particles: usize,
    /// Wall-clock time of the stepping (s).
    pub wall: Duration,
    /// Compute time summed over threads.
    pub compute: Duration,
    /// Idle (waiting) time summed over threads.
    pub idle: Duration,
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
    let plan = plan(&scene, opts.threads.unwrap_or(scene.run.threads))?;
    let faces = walls::faces(&scene.walls)?;
    let props: Vec<_> = scene.materials.iter().map(|m| m.props.clone()).collect();
    let particles = std::mem::take(&mut scene.particles);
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
        },
    )
}

struct RunWithLaw<'a> {
    scene: &'a Scene,
    particles: InitialParticles,
    opts: &'a RunOptions,
    plan: Plan,
    faces: Vec<WallFace>,
    executor: Executor,
}

impl LawVisitor for RunWithLaw<'_> {
    type Output = Result<RunSummary, SimError>;

    fn visit<L: ContactLaw>(self, law: L) -> Self::Output {
        run_with_law(
            self.scene,
            self.particles,
            self.opts,
            self.plan,
            self.faces,
            law,
            self.executor,
        )
    }
}

/// The state of initial particle `k`: masses and inertias from the material density.
pub fn initial_state(scene: &Scene, particles: &InitialParticles, k: usize) -> ParticleState {
    let r = particles.radius[k];
    let m = plan::sphere_mass(
        r,
        scene.materials[particles.material[k] as usize]
            .props
            .density,
    );
    ParticleState {
        id: particles.id[k],
        x: particles.x[k],
        v: particles.v[k],
        omega: particles.omega[k],
        radius: r,
        inv_mass: 1.0 / m,
        inv_inertia: 1.0 / (0.4 * m * r * r),
        material: particles.material[k],
        x_exch: particles.x[k],
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The blocks of a run, built and ready to step, and what the reducer needs to judge them.
struct Prepared<L: ContactLaw> {
    blocks: Vec<Block<L>>,
    /// Initial kinetic + potential energy (J).
    budget: f64,
    moving_walls: bool,
}

/// Builds one block per block of the grid, each owning the scene's particles inside it (in
/// id order), moving them straight from the scene's arrays without an intermediate copy.
fn prepare<L: ContactLaw>(
    scene: &Scene,
    particles: InitialParticles,
    opts: &RunOptions,
    plan: &Plan,
    faces: Vec<WallFace>,
    law: &L,
) -> Prepared<L> {
    let grid = BlockGrid::new(scene.domain_min, scene.domain_max, plan.blocks);
    // Energy budget: initial kinetic + potential energy (relative to the domain's lowest
    // point along gravity). Moving walls can add energy, so the check is off with them.
    let moving_walls = faces.iter().any(|f| f.velocity != glam::DVec3::ZERO);
    let origin = lowest_point(scene);
    let params = BlockParams {
        grid,
        dt: plan.dt,
        step_rule: step_rule(scene, plan, &faces),
        integrator: scene.time.integrator,
        dt_critical: plan.critical.dt,
        gravity: scene.gravity,
        skin: scene.neighbour.skin,
        max_radius: plan.max_radius,
        halo: plan.halo,
        last_step: last_actor_step(scene, plan),
        stats_every: plan.stats_every,
        frame_every: if opts.write_output { plan.vtk_every } else { 0 },
        frame_dir: opts.write_output.then(|| scene.output.dir.clone()),
        max_overlap_ratio: scene.divergence.max_overlap_ratio,
        check_lists: scene.neighbour.check,
        walls: faces,
        potential_origin: origin,
    };
    let n = particles.len();
    let mut budget = 0.0;
    let mut owner = Vec::with_capacity(n);
    let mut counts = vec![0usize; grid.len()];
    for k in 0..n {
        let s = initial_state(scene, &particles, k);
        let m = 1.0 / s.inv_mass;
        budget += 0.5 * m * s.v.dot(s.v) + 0.5 * s.omega.dot(s.omega) / s.inv_inertia
            - m * scene.gravity.dot(s.x - origin);
        let b = grid.owner_of(s.x);
        owner.push(b);
        counts[b as usize] += 1;
    }
    let mut stores: Vec<Particles> = counts
        .iter()
        .map(|&c| Particles::with_capacity(c))
        .collect();
    for (k, &b) in owner.iter().enumerate() {
        stores[b as usize].push_owned(&initial_state(scene, &particles, k));
    }
    drop(owner);
    drop(particles);
    let blocks = stores
        .into_iter()
        .enumerate()
        .map(|(b, p)| Block::new(b as u32, params.clone(), law.clone(), p))
        .collect();
    Prepared {
        blocks,
        budget,
        moving_walls,
    }
}

/// How the run sizes its steps: fixed, or adaptive with the scene's contact modes, particle
/// sizes, gravity and wall speeds.
fn step_rule(scene: &Scene, plan: &Plan, faces: &[WallFace]) -> StepRule {
    let Some(a) = &plan.adaptive else {
        return StepRule::Fixed;
    };
    StepRule::Adaptive(AdaptiveRule {
        fraction: a.fraction,
        window: a.every,
        dt_max: plan.critical.dt,
        dt_min: plan.dt * ADAPTIVE_FLOOR,
        end: plan.end.unwrap_or(0.0),
        model: a.model.clone(),
        r_min: a.min_radius,
        r_max: plan.max_radius,
        gravity: scene.gravity.length(),
        wall_speed: faces
            .iter()
            .map(|f| f.velocity.length())
            .fold(0.0, f64::max),
    })
}

/// The adaptive step's floor, as a fraction of the fixed-fraction step: below it the run
/// stops as diverged (and the executor's step budget follows from it).
const ADAPTIVE_FLOOR: f64 = 1e-3;

/// The last actor step of a run: the time steps times the integrator's substeps; with
/// adaptive steps, the budget the floor allows (the blocks end the run at the end time).
fn last_actor_step(scene: &Scene, plan: &Plan) -> u64 {
    let k = crate::block::clock::substeps(scene.time.integrator);
    let steps = match (&plan.adaptive, plan.end) {
        (Some(_), Some(end)) => crate::scene::TimeSpec::steps_for(end, plan.dt * ADAPTIVE_FLOOR),
        _ => plan.steps,
    };
    steps.saturating_mul(k)
}

/// Sets up the reducer: statistics file, VTK series, progress bar, energy watch.
fn make_reducer(
    scene: &Scene,
    opts: &RunOptions,
    plan: &Plan,
    budget: f64,
    moving_walls: bool,
) -> Result<Reducer, SimError> {
    let energy_limit = if moving_walls || budget <= 0.0 {
        f64::INFINITY
    } else {
        scene.divergence.energy_growth * budget
    };
    let out_dir = &scene.output.dir;
    let stats_path = out_dir.join("stats.csv");
    let (stats, vtk) = if opts.write_output {
        std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
        let stats = StatsWriter::create(&stats_path).map_err(io_err(&stats_path))?;
        let name = scene.source.file_stem().map_or_else(
            || "grainflow".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        let vtk = VtkSeries::new(out_dir, &name).map_err(io_err(out_dir))?;
        (Some(stats), Some(vtk))
    } else {
        (None, None)
    };
    Ok(Reducer {
        substeps: crate::block::clock::substeps(scene.time.integrator),
        stats,
        stats_path,
        vtk,
        progress: opts.progress.then(|| Reducer::progress_bar(plan.steps)),
        energy_limit,
        energy_budget: budget,
        energy_growth: scene.divergence.energy_growth,
        last_row: None,
        contact_rows: 0,
        peak_overlap_ratio: 0.0,
        first_row: None,
        io_error: None,
    })
}

/// Where the time of a run went, whichever executor ran it.
struct Timing {
    wall: Duration,
    compute: Duration,
    idle: Duration,
    distributed: Option<DistSummary>,
}

fn run_with_law<L: ContactLaw>(
    scene: &Scene,
    particles: InitialParticles,
    opts: &RunOptions,
    plan: Plan,
    faces: Vec<WallFace>,
    law: L,
    executor: Executor,
) -> Result<RunSummary, SimError> {
    let model = law.describe();
    let Prepared {
        blocks,
        budget,
        moving_walls,
    } = prepare(scene, particles, opts, &plan, faces, &law);
    let mut reducer = make_reducer(scene, opts, &plan, budget, moving_walls)?;
    let steps = 0..last_actor_step(scene, &plan) + 1;
    if plan.adaptive.is_some() && matches!(executor, Executor::LocalSegments(_)) {
        // In-process segments are frozen at their ends (the packing test executor).
        return Err(SimError::AdaptiveUnsupported {
            executor: "a run cut into frozen segments",
        });
    }
    let reduce = |step, reports| reducer.reduce(step, reports);
    let result = match executor {
        Executor::Local => run_local(blocks, steps, plan.threads, reduce),
        Executor::LocalSegments(cuts) => {
            run_local_segments(blocks, steps, &cuts, plan.threads, reduce)
        }
        Executor::Distributed(setup) => {
            distributed::run(scene, &plan, blocks, steps, setup, reduce)
        }
    };
    if let Some(bar) = &reducer.progress {
        bar.finish_and_clear();
    }
    let (actors, timing) = result?;
    let out_dir = scene.output.dir.clone();
    if let Some(e) = reducer.io_error.take() {
        return Err(SimError::Io {
            path: out_dir,
            source: std::io::Error::other(e),
        });
    }
    let substeps = crate::block::clock::substeps(scene.time.integrator);
    let steps_run = actors
        .first()
        .map_or(plan.steps, |b| b.steps_run().saturating_sub(1) / substeps);
    let rebuilds = actors.iter().map(|b| b.rebuilds()).sum();
    let handoffs = actors.iter().map(|b| b.handoffs()).sum();
    // Gather the final state block by block, freeing each block as it is read.
    let mut final_state = FinalState::default();
    for block in actors {
        let p = block.into_particles();
        for i in 0..p.n_owned {
            final_state.push(p.id[i], p.x[i], p.v[i], p.omega[i]);
        }
    }
    final_state.sort_by_id();
    if opts.write_output && scene.output.final_state {
        let path = out_dir.join("final_state.csv");
        final_state.write_csv(&path).map_err(io_err(&path))?;
    }
    let particles = final_state.len();
    Ok(RunSummary {
        steps: steps_run,
        particle_steps_per_second: particles as f64 * steps_run as f64
            / timing.wall.as_secs_f64().max(1e-9),
        plan,
        model,
        final_state,
        particles,
        wall: timing.wall,
        compute: timing.compute,
        idle: timing.idle,
        distributed: timing.distributed,
        rebuilds,
        handoffs,
        first_stats: reducer.first_row,
        last_stats: reducer.last_row,
        contact_rows: reducer.contact_rows,
        peak_overlap_ratio: reducer.peak_overlap_ratio,
        output_dir: opts.write_output.then_some(out_dir),
    })
}

fn exec_error(e: ExecError<BlockError>) -> SimError {
    match e {
        ExecError::Actor { source, .. } | ExecError::Reducer { source, .. } => {
            SimError::Block(source)
        }
        other => SimError::Exec(other.to_string()),
    }
}

/// Runs the blocks on the in-process executor in segments cut at `cuts`: at each cut every
/// block is frozen with its pending halos, packed to bytes, unpacked and resumed.
fn run_local_segments<L: ContactLaw>(
    blocks: Vec<Block<L>>,
    steps: std::ops::Range<u64>,
    cuts: &[u64],
    threads: usize,
    mut reduce: impl FnMut(u64, Vec<(u32, BlockReport)>) -> Result<(), BlockError>,
) -> Result<(Vec<Block<L>>, Timing), SimError> {
    let exec = LocalExecutor::new(threads);
    let mut bounds: Vec<u64> = cuts
        .iter()
        .copied()
        .filter(|c| steps.contains(c) && *c > steps.start)
        .collect();
    bounds.sort_unstable();
    bounds.dedup();
    bounds.push(steps.end);
    let mut timing = Timing {
        wall: Duration::ZERO,
        compute: Duration::ZERO,
        idle: Duration::ZERO,
        distributed: None,
    };
    let mut add = |stats: &grainflow_runtime::exec::ExecStats| {
        timing.wall += stats.wall;
        timing.compute += stats.compute;
        timing.idle += stats.idle;
    };
    let first = exec
        .run_frozen(blocks, steps.start..bounds[0], &mut reduce)
        .map_err(exec_error)?;
    add(&first.stats);
    let mut frozen = first.frozen;
    for w in bounds.windows(2) {
        let bytes = grainflow_runtime::pack(&frozen)
            .map_err(|e| SimError::Exec(format!("packing the blocks at step {}: {e}", w[0])))?;
        drop(frozen);
        let thawed = grainflow_runtime::unpack(&bytes)
            .map_err(|e| SimError::Exec(format!("unpacking the blocks at step {}: {e}", w[0])))?;
        let seg = exec
            .resume(thawed, w[0]..w[1], &mut reduce)
            .map_err(exec_error)?;
        add(&seg.stats);
        frozen = seg.frozen;
    }
    let blocks = frozen.into_iter().map(|f| f.actor).collect();
    Ok((blocks, timing))
}

/// Runs the blocks on the in-process executor.
fn run_local<L: ContactLaw>(
    blocks: Vec<Block<L>>,
    steps: std::ops::Range<u64>,
    threads: usize,
    reduce: impl FnMut(u64, Vec<(u32, BlockReport)>) -> Result<(), BlockError>,
) -> Result<(Vec<Block<L>>, Timing), SimError> {
    let outcome = LocalExecutor::new(threads)
        .run(blocks, steps, reduce)
        .map_err(exec_error)?;
    let timing = Timing {
        wall: outcome.stats.wall,
        compute: outcome.stats.compute,
        idle: outcome.stats.idle,
        distributed: None,
    };
    Ok((outcome.actors, timing))
}

/// The domain corner that is lowest along gravity (reference of the potential energy, so
/// that it is ≥ 0 everywhere in the domain).
pub fn lowest_point(scene: &Scene) -> glam::DVec3 {
    let mut p = scene.domain_min;
    for axis in 0..3 {
        if scene.gravity[axis] > 0.0 {
            p[axis] = scene.domain_max[axis];
        }
    }
    p
}

//! Running a scene: plan the run ([`plan`]), build one block actor per block with the law
//! the scene selected (monomorphised once, here), run them on the in-process executor, and
//! gather the results.
//!
//! This is the one code path for the physics; executors only decide where and when blocks
//! step.

pub mod plan;
mod reducer;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use grainflow_runtime::exec::{ExecError, LocalExecutor};

use crate::block::{Block, BlockError, BlockGrid, BlockParams};
use crate::output::{FinalState, StatsRow, StatsWriter, VtkSeries};
use crate::particles::ParticleState;
use crate::physics::{dispatch, ContactLaw, LawVisitor};
use crate::scene::Scene;
use crate::walls::{self, WallError, WallFace};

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
    /// Output directory, when output was written.
    pub output_dir: Option<PathBuf>,
}

/// Runs `scene`.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<RunSummary, SimError> {
    let plan = plan(scene, opts.threads.unwrap_or(scene.run.threads))?;
    let faces = walls::faces(&scene.walls)?;
    let props: Vec<_> = scene.materials.iter().map(|m| m.props.clone()).collect();
    dispatch(
        &scene.model,
        &props,
        RunWithLaw {
            scene,
            opts,
            plan,
            faces,
        },
    )
}

struct RunWithLaw<'a> {
    scene: &'a Scene,
    opts: &'a RunOptions,
    plan: Plan,
    faces: Vec<WallFace>,
}

impl LawVisitor for RunWithLaw<'_> {
    type Output = Result<RunSummary, SimError>;

    fn visit<L: ContactLaw>(self, law: L) -> Self::Output {
        run_with_law(self.scene, self.opts, self.plan, self.faces, law)
    }
}

/// The initial particle states of a scene, in id order.
pub fn initial_states(scene: &Scene) -> Vec<ParticleState> {
    let p = &scene.particles;
    (0..p.len())
        .map(|k| {
            let r = p.radius[k];
            let m = plan::sphere_mass(r, scene.materials[p.material[k] as usize].props.density);
            ParticleState {
                id: p.id[k],
                x: p.x[k],
                v: p.v[k],
                omega: p.omega[k],
                radius: r,
                inv_mass: 1.0 / m,
                inv_inertia: 1.0 / (0.4 * m * r * r),
                material: p.material[k],
                x_exch: p.x[k],
            }
        })
        .collect()
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn run_with_law<L: ContactLaw>(
    scene: &Scene,
    opts: &RunOptions,
    plan: Plan,
    faces: Vec<WallFace>,
    law: L,
) -> Result<RunSummary, SimError> {
    let model = law.describe();
    let grid = BlockGrid::new(scene.domain_min, scene.domain_max, plan.blocks);
    let params = BlockParams {
        grid,
        dt: plan.dt,
        dt_critical: plan.critical.dt,
        gravity: scene.gravity,
        skin: scene.neighbour.skin,
        max_radius: plan.max_radius,
        halo: plan.halo,
        last_step: plan.steps,
        stats_every: plan.stats_every,
        frame_every: if opts.write_output { plan.vtk_every } else { 0 },
        max_overlap_ratio: scene.divergence.max_overlap_ratio,
        check_lists: scene.neighbour.check,
        walls: faces.clone(),
        potential_origin: lowest_point(scene),
    };
    let states = initial_states(scene);
    let mut per_block: Vec<Vec<ParticleState>> = vec![Vec::new(); grid.len()];
    for s in &states {
        per_block[grid.owner_of(s.x) as usize].push(*s);
    }
    let blocks: Vec<Block<L>> = per_block
        .iter()
        .enumerate()
        .map(|(b, owned)| Block::new(b as u32, params.clone(), law.clone(), owned))
        .collect();

    // Energy budget: initial kinetic + potential energy (relative to the domain's lowest
    // point along gravity). Moving walls can add energy, so the check is off with them.
    let moving_walls = faces.iter().any(|f| f.velocity != glam::DVec3::ZERO);
    let origin = lowest_point(scene);
    let mut budget = 0.0;
    for s in &states {
        let m = 1.0 / s.inv_mass;
        budget += 0.5 * m * s.v.dot(s.v) + 0.5 * s.omega.dot(s.omega) / s.inv_inertia
            - m * scene.gravity.dot(s.x - origin);
    }
    let energy_limit = if moving_walls || budget <= 0.0 {
        f64::INFINITY
    } else {
        scene.divergence.energy_growth * budget
    };

    let out_dir = scene.output.dir.clone();
    let stats_path = out_dir.join("stats.csv");
    let (stats, vtk) = if opts.write_output {
        std::fs::create_dir_all(&out_dir).map_err(io_err(&out_dir))?;
        let stats = StatsWriter::create(&stats_path).map_err(io_err(&stats_path))?;
        let name = scene.source.file_stem().map_or_else(
            || "grainflow".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        let vtk = VtkSeries::new(&out_dir, &name).map_err(io_err(&out_dir))?;
        (Some(stats), Some(vtk))
    } else {
        (None, None)
    };
    let mut reducer = Reducer {
        dt: plan.dt,
        stats,
        stats_path,
        vtk,
        progress: opts.progress.then(|| Reducer::progress_bar(plan.steps)),
        energy_limit,
        energy_budget: budget,
        energy_growth: scene.divergence.energy_growth,
        last_row: None,
        first_row: None,
        io_error: None,
        started: Instant::now(),
    };
    let exec = LocalExecutor::new(plan.threads);
    let result = exec.run(blocks, 0..plan.steps + 1, |step, reports| {
        reducer.reduce(step, reports)
    });
    if let Some(bar) = &reducer.progress {
        bar.finish_and_clear();
    }
    let outcome = result.map_err(|e| match e {
        ExecError::Actor { source, .. } | ExecError::Reducer { source, .. } => {
            SimError::Block(source)
        }
        other => SimError::Exec(other.to_string()),
    })?;
    if let Some(e) = reducer.io_error.take() {
        return Err(SimError::Io {
            path: out_dir.clone(),
            source: std::io::Error::other(e),
        });
    }
    let rows: Vec<_> = outcome
        .actors
        .iter()
        .flat_map(|b| b.owned_states())
        .map(|s| (s.id, s.x, s.v, s.omega))
        .collect();
    let final_state = FinalState::from_unsorted(rows);
    let rebuilds = outcome.actors.iter().map(|b| b.rebuilds()).sum();
    let handoffs = outcome.actors.iter().map(|b| b.handoffs()).sum();
    if opts.write_output && scene.output.final_state {
        let path = out_dir.join("final_state.csv");
        final_state.write_csv(&path).map_err(io_err(&path))?;
    }
    let wall = outcome.stats.wall;
    let particles = final_state.len();
    let _ = reducer.started;
    Ok(RunSummary {
        particle_steps_per_second: particles as f64 * plan.steps as f64
            / wall.as_secs_f64().max(1e-9),
        plan,
        model,
        final_state,
        particles,
        wall,
        compute: outcome.stats.compute,
        idle: outcome.stats.idle,
        rebuilds,
        handoffs,
        first_stats: reducer.first_row,
        last_stats: reducer.last_row,
        output_dir: opts.write_output.then_some(out_dir),
    })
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

//! The validated scene: everything a run needs, with every value checked and every default
//! filled in. Built by [`super::load`] from a TOML file; the engine never sees raw TOML.

use std::path::PathBuf;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::physics::{MaterialProps, ModelSpec};
use crate::walls::WallSpec;

/// One named material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Name as written in the scene (`[materials.glass]` → `glass`).
    pub name: String,
    /// Its properties.
    pub props: MaterialProps,
}

/// The initial particles, as a struct of arrays (all vectors have the same length), sorted
/// by ascending id. Ids are 0..n in the order the sources produced them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct InitialParticles {
    /// Global ids.
    pub id: Vec<u64>,
    /// Centre positions (m).
    pub x: Vec<DVec3>,
    /// Velocities (m/s).
    pub v: Vec<DVec3>,
    /// Angular velocities (rad/s).
    pub omega: Vec<DVec3>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// Material index into [`Scene::materials`].
    pub material: Vec<u16>,
}

impl InitialParticles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }
    /// Whether there is no particle.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    /// The largest radius (m), 0 when there is no particle.
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }
}

/// How the time step was specified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TimeStepSpec {
    /// A fixed step in seconds.
    Fixed(f64),
    /// A fraction of the critical step computed from the scene.
    FractionOfCritical(f64),
    /// `dt = "adaptive"`: the step follows the state, `fraction` (`time.dt_fraction`) of
    /// the stable step, recomputed every `every` (`time.adapt_every`) steps.
    Adaptive {
        /// Safety fraction of the stable step.
        fraction: f64,
        /// Window length in time steps.
        every: u64,
    },
}

/// Time integration settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeSpec {
    /// The step as the user gave it.
    pub dt: TimeStepSpec,
    /// Number of steps to run: from `steps`, or `end / dt` rounded up when `dt` is fixed.
    /// `None` only when `end` is given with `dt_fraction`: the step count is then known once
    /// the engine has computed the critical step, and [`Scene::resolve_steps`] fills it.
    pub steps: Option<u64>,
    /// End time (s), when given instead of `steps`.
    pub end: Option<f64>,
    /// Run even if the step exceeds the critical step (`time.force = true`). The check itself
    /// is the engine's, once it knows the critical step.
    pub force: bool,
    /// The time integration scheme (`time.integrator`).
    pub integrator: Integrator,
}

/// A time integration scheme; each uses one force evaluation per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Integrator {
    /// Velocity Verlet (`"verlet"`, the default): symplectic, second order.
    #[default]
    VelocityVerlet,
    /// Symplectic (semi-implicit) Euler (`"symplectic_euler"`): v += a dt, then x += v dt;
    /// symplectic, first order.
    SymplecticEuler,
    /// Forest–Ruth (`"forest_ruth"`): three velocity-Verlet substeps composed to fourth
    /// order on smooth problems, for three force evaluations per step.
    ForestRuth,
}

impl TimeSpec {
    /// The number of steps of length `dt` (s) that reach `end` (s): `end / dt` rounded up,
    /// but a quotient within 1e-9 (relative) of a whole number counts as that number, so
    /// `end = 0.01, dt = 5e-6` gives 2000 and not 2001. At least 1.
    pub fn steps_for(end: f64, dt: f64) -> u64 {
        let n = end / dt;
        let r = n.round();
        let steps = if (n - r).abs() <= 1e-9 * r.max(1.0) {
            r
        } else {
            n.ceil()
        };
        // `as` saturates: an absurd end/dt gives u64::MAX rather than wrapping.
        (steps as u64).max(1)
    }
}

/// Neighbour-search settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeighbourSpec {
    /// Verlet skin (m); default 0.4 × the largest radius. Lists are rebuilt when a particle
    /// may have moved half the skin since the last build.
    pub skin: f64,
    /// Check every list against brute force after each rebuild (slow; debugging).
    pub check: bool,
}

/// Output settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputSpec {
    /// Output directory (relative paths are relative to the current directory).
    pub dir: PathBuf,
    /// Write VTK frames every this many steps (0 = never). The default, max(1, steps / 50),
    /// depends on the step count: `None` means "default, not yet known" and happens only
    /// when [`TimeSpec::steps`] is `None`; [`Scene::resolve_steps`] fills it.
    pub vtk_every: Option<u64>,
    /// Write a statistics row every this many steps (0 = never). Default max(1, steps / 100),
    /// `None` until known, like [`OutputSpec::vtk_every`].
    pub stats_every: Option<u64>,
    /// Write `final_state.csv` at the end.
    pub final_state: bool,
    /// Write a checkpoint (`checkpoint.gfc`, the whole state of the run) every this many
    /// steps, replacing the previous one, so that `grainflow run --resume` can continue a
    /// run that was interrupted (0 = never, the default).
    pub checkpoint_every: u64,
    /// Regions whose particles each statistics row counts and weighs (`[[output.regions]]`).
    pub regions: Vec<RegionSpec>,
}

/// A named box that holds the spheres whose centres lie in it: a statistics region
/// (`[[output.regions]]`, whose spheres `stats.csv` counts and weighs at every row, such as
/// a hopper's bin) or a sink (`[[sinks]]`, which removes the spheres that enter it, such as
/// a hopper's outlet).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionSpec {
    /// Column prefix in `stats.csv` (`NAME_count` and `NAME_mass` for a region,
    /// `NAME_removed` and `NAME_removed_mass` for a sink).
    pub name: String,
    /// Lower corner (m), inclusive.
    pub min: DVec3,
    /// Upper corner (m), exclusive.
    pub max: DVec3,
}

impl RegionSpec {
    /// Whether a sphere centred at `x` is in the region.
    #[inline]
    pub fn contains(&self, x: DVec3) -> bool {
        x.cmpge(self.min).all() && x.cmplt(self.max).all()
    }
}

impl OutputSpec {
    /// Fills the intervals left to their defaults, for a run of `steps` steps: VTK every
    /// max(1, steps / 50), statistics every max(1, steps / 100).
    pub fn fill_defaults(&mut self, steps: u64) {
        self.vtk_every.get_or_insert((steps / 50).max(1));
        self.stats_every.get_or_insert((steps / 100).max(1));
    }
}

/// Decomposition into blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BlocksSpec {
    /// Chosen from the thread count and the domain (4–16 blocks per thread).
    Auto,
    /// Exactly Bx × By × Bz blocks.
    Grid([u32; 3]),
}

/// How the run is executed (none of this may change the results).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Block decomposition.
    pub blocks: BlocksSpec,
    /// Compute threads; 0 means all cores.
    pub threads: usize,
    /// Seed of the counter-based random generator (random fills).
    pub seed: u64,
    /// With automatic blocks, at most one block per this many particles (see
    /// `sim::plan::auto_blocks`).
    pub min_particles_per_block: u64,
}

/// Run-time divergence detection thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DivergenceSpec {
    /// Largest allowed overlap as a fraction of the smaller radius of a contact, in (0, 1)
    /// (default 0.25: real contacts stay below a few per cent, so a quarter of a radius
    /// means the step is too large or the stiffness too low); beyond it the run stops.
    pub max_overlap_ratio: f64,
    /// The run stops when the kinetic energy exceeds this factor (> 1) times the initial
    /// total mechanical energy budget (default 10).
    pub energy_growth: f64,
}

/// A validated scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// File the scene was read from (for messages).
    pub source: PathBuf,
    /// Lower corner of the simulation domain (m).
    pub domain_min: DVec3,
    /// Upper corner of the simulation domain (m).
    pub domain_max: DVec3,
    /// Gravity (m/s²).
    pub gravity: DVec3,
    /// Materials, indexed by the particles' and walls' `material`.
    pub materials: Vec<Material>,
    /// Contact model.
    pub model: ModelSpec,
    /// Walls.
    pub walls: Vec<WallSpec>,
    /// Sinks (`[[sinks]]`, in file order): a sphere whose centre enters one at the end of a
    /// step leaves the run.
    pub sinks: Vec<RegionSpec>,
    /// Inlets (`[[inlets]]`, in file order): boxes where batches of new spheres appear
    /// during the run.
    pub inlets: Vec<InletSpec>,
    /// Initial particles.
    pub particles: InitialParticles,
    /// Time integration.
    pub time: TimeSpec,
    /// Neighbour search.
    pub neighbour: NeighbourSpec,
    /// Output.
    pub output: OutputSpec,
    /// Execution.
    pub run: RunSpec,
    /// Divergence detection.
    pub divergence: DivergenceSpec,
}

/// An inlet: every `every` seconds from `start` until `until`, a batch of `count` spheres
/// (or, with a mass rate, as many as `batch_spheres` gives) is placed at random in the box (without overlap among them, from the run's seed, the
/// inlet's index and the batch's), and each sphere that would touch no other sphere and no
/// wall at that time enters the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InletSpec {
    /// Column prefix in `stats.csv` (`NAME_inserted`, `NAME_inserted_mass`).
    pub name: String,
    /// Lower corner of the box the centres are drawn in, already shrunk into the domain
    /// (m).
    pub min: DVec3,
    /// Upper corner (m).
    pub max: DVec3,
    /// Radii.
    pub radius: RadiusSpec,
    /// Material index into [`Scene::materials`].
    pub material: u16,
    /// The material's density (kg/m³).
    pub density: f64,
    /// Velocity of every new sphere (m/s).
    pub velocity: DVec3,
    /// Spheres per batch; with `batch_spheres`, the most a batch may hold.
    pub count: u32,
    /// With a mass rate, the spheres a batch holds on average, ν = `mass_rate × every` over
    /// the mean sphere mass: batch b holds round((b + 1) ν) − round(b ν). `None`: `count`.
    pub batch_spheres: Option<f64>,
    /// Time between batches (s).
    pub every: f64,
    /// Time of the first batch (s).
    pub start: f64,
    /// No batch at or after this time (s; infinite: until the run ends).
    pub until: f64,
}

impl InletSpec {
    /// Time (s) of batch `b`.
    pub fn batch_time(&self, b: u64) -> f64 {
        self.start + b as f64 * self.every
    }

    /// The time step batch `b` enters at with steps of `dt` (s): the first whose time
    /// `n · dt` reaches the batch's.
    pub fn due_step(&self, b: u64, dt: f64) -> u64 {
        (self.batch_time(b) / dt).ceil() as u64
    }
}

/// Particle radii: a constant or a size distribution, drawn from the counter-based
/// generator (particle `k` of a stream gets the same radius whatever else changes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RadiusSpec {
    /// Every particle has this radius (m).
    Const(f64),
    /// Uniform in [min, max] (m).
    Uniform {
        /// Smallest radius.
        min: f64,
        /// Largest radius.
        max: f64,
    },
    /// Normal(mean, std) truncated to [min, max] (rejection sampling).
    Normal {
        /// Mean (m).
        mean: f64,
        /// Standard deviation (m).
        std: f64,
        /// Smallest radius.
        min: f64,
        /// Largest radius.
        max: f64,
    },
    /// One of `values`, with cumulative weights `cum` (last = total).
    Discrete {
        /// The radii (m).
        values: Vec<f64>,
        /// Cumulative weights.
        cum: Vec<f64>,
    },
}

/// The material pairs `(a, b)`, `a ≤ b`, whose bodies can touch: two materials of
/// spheres (the `particles` or the `inlets`), or a sphere's and a wall's.
pub fn touching_material_pairs(
    materials: usize,
    particles: &InitialParticles,
    inlets: &[InletSpec],
    walls: &[WallSpec],
) -> Vec<(usize, usize)> {
    let mut sphere = vec![false; materials];
    let mut wall = vec![false; materials];
    for &m in particles
        .material
        .iter()
        .chain(inlets.iter().map(|i| &i.material))
    {
        sphere[usize::from(m)] = true;
    }
    for w in walls {
        wall[usize::from(w.material)] = true;
    }
    let mut out = Vec::new();
    for a in 0..materials {
        for b in a..materials {
            if (sphere[a] && (sphere[b] || wall[b])) || (sphere[b] && wall[a]) {
                out.push((a, b));
            }
        }
    }
    out
}

/// The largest radius (m) of the `particles` and of the spheres the `inlets` may add.
pub(crate) fn max_radius(particles: &InitialParticles, inlets: &[InletSpec]) -> f64 {
    inlets
        .iter()
        .map(|i| i.radius.max())
        .fold(particles.max_radius(), f64::max)
}

impl Scene {
    /// The largest radius any sphere of the run may have (m): the initial ones' and the
    /// inlets'.
    pub fn max_radius(&self) -> f64 {
        max_radius(&self.particles, &self.inlets)
    }

    /// Fixes the step count once the time step `dt` (s) is known and returns it: `steps` if
    /// the scene gave it, else `end / dt` rounded up ([`TimeSpec::steps_for`]). Also fills
    /// the output intervals left to their defaults. The engine calls this after computing
    /// the critical step for `dt_fraction` scenes; for other scenes it changes nothing.
    pub fn resolve_steps(&mut self, dt: f64) -> u64 {
        let steps = match (self.time.steps, self.time.end) {
            (Some(n), _) => n,
            (None, Some(end)) => TimeSpec::steps_for(end, dt),
            // Validation guarantees steps or end; a hand-built scene without either runs 1.
            (None, None) => 1,
        };
        self.time.steps = Some(steps);
        self.output.fill_defaults(steps);
        steps
    }
}

//! Planning a run from a validated scene: the time step (checked against the critical step),
//! the number of steps, the block decomposition, and what the blocks take from them (how
//! they size their steps, their last actor step).

use glam::DVec3;

use crate::block::{AdaptiveRule, StepRule};
use crate::physics::timestep::{critical_time_step, CriticalStep, ParticleExtent};
use crate::physics::StepModel;
use crate::scene::{BlocksSpec, InletSpec, Scene, TimeStepSpec};
use crate::walls::WallFace;

use super::SimError;

/// How an adaptive run sizes its steps (the scene part; the run adds the particles' and
/// walls' figures).
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptivePlan {
    /// Safety fraction of the stable step.
    pub fraction: f64,
    /// Window length (time steps).
    pub every: u64,
    /// The scene's contact modes.
    pub model: StepModel,
    /// Smallest particle radius (m).
    pub min_radius: f64,
}

/// Everything about a run that follows from the scene and the thread count.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Time step (s); with adaptive steps, that of the first two windows.
    pub dt: f64,
    /// The critical step and its reason.
    pub critical: CriticalStep,
    /// Number of time steps; with adaptive steps, the count at the fixed-fraction step (an
    /// estimate: the run ends at the end time, see [`crate::sim::RunSummary::steps`]).
    pub steps: u64,
    /// Adaptive steps, if asked for.
    pub adaptive: Option<AdaptivePlan>,
    /// End time (s), when the scene gives one.
    pub end: Option<f64>,
    /// Blocks along x, y, z.
    pub blocks: [u32; 3],
    /// Compute threads.
    pub threads: usize,
    /// Largest radius (m).
    pub max_radius: f64,
    /// Halo width 2 r_max + skin (m).
    pub halo: f64,
    /// VTK frame interval (steps, 0 = never).
    pub vtk_every: u64,
    /// Statistics interval (steps, 0 = never).
    pub stats_every: u64,
}

pub use crate::particles::sphere_mass;

/// The smallest particle of each material (`None` for materials no particle uses).
pub fn extents(scene: &Scene) -> Vec<Option<ParticleExtent>> {
    let mut out: Vec<Option<ParticleExtent>> = vec![None; scene.materials.len()];
    let mut note = |material: u16, r: f64, rho: f64| {
        let mass = sphere_mass(r, rho);
        let e = out[material as usize].get_or_insert(ParticleExtent {
            min_radius: r,
            min_mass: mass,
        });
        e.min_radius = e.min_radius.min(r);
        e.min_mass = e.min_mass.min(mass);
    };
    for (k, &m) in scene.particles.material.iter().enumerate() {
        note(
            m,
            scene.particles.radius[k],
            scene.materials[m as usize].props.density,
        );
    }
    for inlet in &scene.inlets {
        note(inlet.material, inlet.radius.min(), inlet.density);
    }
    out
}

/// The batches of `inlet` that enter a run of `steps` steps of `dt` (s): those due before
/// the last step, which only completes the velocities (see `crate::block::inlet`).
pub fn inlet_batches(inlet: &InletSpec, dt: f64, steps: u64) -> u64 {
    (0..)
        .take_while(|&b| {
            let t = inlet.batch_time(b);
            t < inlet.until && inlet.due_step(b, dt) < steps
        })
        .count() as u64
}

/// The most spheres the inlets can add in a run of `steps` steps of `dt` (s): every batch
/// whole.
pub fn inlet_capacity(scene: &Scene, dt: f64, steps: u64) -> u64 {
    scene
        .inlets
        .iter()
        .map(|i| inlet_batches(i, dt, steps).saturating_mul(u64::from(i.count)))
        .fold(0, u64::saturating_add)
}

/// Chooses Bx×By×Bz for `threads` threads and `particles` particles: 4 to 16 blocks per
/// thread, blocks no narrower than the halo, as cubic as possible. A small scene, with
/// fewer than `per_block` particles (`run.min_particles_per_block`, by default
/// [`crate::scene::DEFAULT_MIN_PARTICLES_PER_BLOCK`]) for each of 4 blocks per thread, runs
/// on as many blocks as it has such shares (down to one), none of them cut across
/// `gravity`: with so few blocks a thread has no other to take up when the spheres settle
/// and leave the upper blocks empty (the pour on 2×2×1 blocks: 8.6–9.7 s; on 1×1×2, the same
/// two threads, 12.1 s).
pub fn auto_blocks(
    extent: DVec3,
    halo: f64,
    threads: usize,
    (particles, per_block): (usize, u64),
    gravity: DVec3,
) -> [u32; 3] {
    let max_axis = |l: f64| ((l / halo).floor() as u32).clamp(1, 64);
    let mut limits = [max_axis(extent.x), max_axis(extent.y), max_axis(extent.z)];
    let most = u32::try_from(particles as u64 / per_block.max(1))
        .unwrap_or(u32::MAX)
        .max(1);
    let few = most < 4 * threads as u32;
    let hi = (16 * threads as u32).min(most);
    // A small scene: any count up to its cap will do, none cut across gravity.
    let lo = if few { 1 } else { 4 * threads as u32 };
    let g = gravity.abs();
    if few && g != DVec3::ZERO {
        let down = (0..3).fold(0, |a, k| if g[k] > g[a] { k } else { a });
        limits[down] = 1;
    }
    let target = (8.0 * threads as f64).min(f64::from(hi));
    let mut best = ([1, 1, 1], f64::INFINITY);
    for bx in 1..=limits[0] {
        for by in 1..=limits[1] {
            for bz in 1..=limits[2] {
                let n = bx * by * bz;
                if n > hi {
                    break;
                }
                let size = [
                    extent.x / bx as f64,
                    extent.y / by as f64,
                    extent.z / bz as f64,
                ];
                let big = size.iter().cloned().fold(0.0, f64::max);
                let small = size.iter().cloned().fold(f64::INFINITY, f64::min);
                // Prefer counts in range, near the target, then cubic blocks.
                let out_of_range = if n < lo { (lo - n) as f64 * 100.0 } else { 0.0 };
                let score = out_of_range + (n as f64 / target).ln().abs() + (big / small).ln();
                if score < best.1 {
                    best = ([bx, by, bz], score);
                }
            }
        }
    }
    best.0
}

/// Plans a run of `scene` with `threads` compute threads (0 = all cores).
pub fn plan(scene: &Scene, threads: usize) -> Result<Plan, SimError> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let props: Vec<_> = scene.materials.iter().map(|m| m.props.clone()).collect();
    let extents = extents(scene);
    let critical = critical_time_step(&scene.model, &props, &extents);
    let dt = match scene.time.dt {
        TimeStepSpec::Fixed(dt) => dt,
        TimeStepSpec::FractionOfCritical(f) | TimeStepSpec::Adaptive { fraction: f, .. } => {
            if !critical.dt.is_finite() {
                return Err(SimError::NoCriticalStep);
            }
            f * critical.dt
        }
    };
    let adaptive = match scene.time.dt {
        TimeStepSpec::Adaptive { fraction, every } => Some(AdaptivePlan {
            fraction,
            every,
            model: StepModel::new(&scene.model, &props, &extents),
            min_radius: scene
                .particles
                .radius
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
        }),
        _ => None,
    };
    if dt > critical.dt && !scene.time.force {
        return Err(SimError::TimeStepTooLarge {
            dt,
            critical: critical.dt,
            reason: critical.reason.clone(),
        });
    }
    let steps = match (scene.time.steps, scene.time.end) {
        (Some(s), _) => s,
        (None, Some(end)) => crate::scene::TimeSpec::steps_for(end, dt),
        (None, None) => return Err(SimError::NoDuration),
    };
    if let Some((index, i)) = scene.inlets.iter().enumerate().find(|(_, i)| i.every < dt) {
        return Err(SimError::InletTooFrequent {
            index,
            every: i.every,
            dt,
        });
    }
    let max_radius = scene.max_radius();
    let halo = 2.0 * max_radius + scene.neighbour.skin;
    let extent = scene.domain_max - scene.domain_min;
    let blocks = match scene.run.blocks {
        BlocksSpec::Grid(b) => b,
        BlocksSpec::Auto => auto_blocks(
            extent,
            halo,
            threads,
            (
                scene.particles.len() + inlet_capacity(scene, dt, steps) as usize,
                scene.run.min_particles_per_block,
            ),
            scene.gravity,
        ),
    };
    for axis in 0..3 {
        let width = extent[axis] / blocks[axis] as f64;
        if blocks[axis] > 1 && width < halo {
            return Err(SimError::BlocksTooNarrow {
                axis: ["x", "y", "z"][axis],
                blocks,
                width,
                halo,
                max: ((extent[axis] / halo).floor() as u32).max(1),
            });
        }
    }
    if let Some(a) = &adaptive {
        let diameter = u64::from(blocks.iter().copied().max().unwrap_or(1)) - 1;
        if a.every < diameter {
            return Err(SimError::AdaptiveWindowTooShort {
                every: a.every,
                diameter,
                blocks,
            });
        }
    }
    let mut output = scene.output.clone();
    output.fill_defaults(steps);
    let vtk_every = output.vtk_every.unwrap_or(0);
    let stats_every = output.stats_every.unwrap_or(0);
    Ok(Plan {
        dt,
        critical,
        steps,
        adaptive,
        end: scene.time.end,
        blocks,
        threads,
        max_radius,
        halo,
        vtk_every,
        stats_every,
    })
}

/// How the run sizes its steps: fixed, or adaptive with the scene's contact modes, particle
/// sizes, gravity and wall speeds.
pub(crate) fn step_rule(scene: &Scene, plan: &Plan, faces: &[WallFace]) -> StepRule {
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
            .map(|f| f.max_surface_speed(scene.domain_min, scene.domain_max))
            .fold(0.0, f64::max),
    })
}

/// The adaptive step's floor, as a fraction of the fixed-fraction step: below it the run
/// stops as diverged (and the executor's step budget follows from it).
const ADAPTIVE_FLOOR: f64 = 1e-3;

/// The last actor step of a run: the time steps times the integrator's substeps; with
/// adaptive steps, the budget the floor allows (the blocks end the run at the end time).
pub(crate) fn last_actor_step(scene: &Scene, plan: &Plan) -> u64 {
    let k = crate::block::clock::substeps(scene.time.integrator);
    let steps = match (&plan.adaptive, plan.end) {
        (Some(_), Some(end)) => crate::scene::TimeSpec::steps_for(end, plan.dt * ADAPTIVE_FLOOR),
        _ => plan.steps,
    };
    steps.saturating_mul(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_blocks_respect_halo_and_thread_count() {
        const G: DVec3 = DVec3::new(0.0, 0.0, -9.81);
        let count = |b: [u32; 3]| b[0] * b[1] * b[2];
        let b = auto_blocks(DVec3::new(0.02, 0.02, 0.09), 0.0012, 2, (32_000, 500), G);
        assert!((8..=32).contains(&count(b)), "{b:?}");
        let b1 = auto_blocks(
            DVec3::new(0.003, 0.003, 0.003),
            0.0012,
            8,
            (1_000_000, 500),
            G,
        );
        assert!(b1.iter().all(|&k| k <= 2), "{b1:?}");
        // Few particles: few blocks, down to one.
        assert_eq!(
            auto_blocks(DVec3::new(0.02, 0.02, 0.09), 0.0012, 2, (2, 500), G),
            [1, 1, 1]
        );
        let b3 = auto_blocks(DVec3::new(0.04, 0.04, 0.1), 0.003, 2, (2_500, 500), G);
        assert_eq!(
            b3,
            [2, 2, 1],
            "a pour of 2 500: 4 blocks, none cut across gravity"
        );
    }
}

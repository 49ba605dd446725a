//! A fresh run's blocks: the settings every block shares, the scene's particles moved into
//! the block that owns each (in id order), and the energy budget the divergence watch
//! holds the run to.

use crate::block::{Block, BlockGrid, BlockParams};
use crate::particles::{ParticleState, Particles};
use crate::physics::ContactLaw;
use crate::scene::{InitialParticles, Scene};
use crate::walls::WallFace;

use super::plan::{last_actor_step, step_rule, Plan};
use super::RunOptions;

/// The state of initial particle `k`: masses and inertias from the material density.
pub fn initial_state(scene: &Scene, particles: &InitialParticles, k: usize) -> ParticleState {
    let material = particles.material[k];
    let rho = scene.materials[material as usize].props.density;
    ParticleState::sphere(
        particles.id[k],
        particles.x[k],
        particles.v[k],
        particles.omega[k],
        (particles.radius[k], rho),
        material,
    )
}

/// The blocks of a run, built and ready to step, and what the reducer needs to judge them.
pub(super) struct Prepared<L: ContactLaw> {
    pub(super) blocks: Vec<Block<L>>,
    /// Initial kinetic + potential energy (J).
    pub(super) budget: f64,
}

/// Builds one block per block of the grid, each owning the scene's particles inside it (in
/// id order), moving them straight from the scene's arrays without an intermediate copy.
pub(super) fn prepare<L: ContactLaw>(
    scene: &Scene,
    particles: InitialParticles,
    opts: &RunOptions,
    plan: &Plan,
    faces: Vec<WallFace>,
    law: &L,
) -> Prepared<L> {
    let grid = BlockGrid::new(scene.domain_min, scene.domain_max, plan.blocks);
    // Energy budget: initial kinetic + potential energy (relative to the domain's lowest
    // point along gravity).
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
        wall_speed: faces.iter().map(|f| f.travel(1.0)).fold(0.0, f64::max),
        walls: faces,
        potential_origin: origin,
        regions: scene.output.regions.clone(),
        sinks: scene.sinks.clone(),
        inlets: scene.inlets.clone(),
        seed: scene.run.seed,
        // Above every initial id (`scene.particles` is empty by now: the run took them).
        first_inserted_id: particles.id.iter().max().map_or(0, |&i| i + 1),
        inlet_id_stride: scene
            .inlets
            .iter()
            .map(|i| u64::from(i.count))
            .max()
            .unwrap_or(0),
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
    budget += cohesion_budget(scene, &particles);
    drop(owner);
    drop(particles);
    let blocks = stores
        .into_iter()
        .enumerate()
        .map(|(b, p)| Block::new(b as u32, params.clone(), law.clone(), p))
        .collect();
    Prepared { blocks, budget }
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

/// Contacts a sphere takes part in, at most, for the energy bound of cohesion: the
/// coordination number of the densest packing of equal spheres, 12 (each pair counted
/// twice, which leaves room for wall contacts).
const MAX_CONTACTS_PER_SPHERE: f64 = 12.0;

/// What cohesion can turn into motion at any time (J): every sphere in its most contacts,
/// each at the deepest well of the scene's touching material pairs (at the largest
/// radius). The energy watch adds it to the initial energy; 0 for a dry scene.
fn cohesion_budget(scene: &Scene, particles: &InitialParticles) -> f64 {
    use crate::physics::cohesion::{pair_constants, well_energy};
    if scene.model.cohesion == crate::physics::CohesionModel::None {
        return 0.0;
    }
    let mats = &scene.materials;
    let r = particles.max_radius();
    let deepest =
        crate::scene::touching_material_pairs(mats.len(), particles, &scene.inlets, &scene.walls)
            .into_iter()
            .map(|(a, b)| {
                let (k, e_star) = pair_constants(&mats[a].props, &mats[b].props);
                // A wall's R* is the sphere's radius: the largest a pair can have.
                well_energy(k, e_star, r)
            })
            .fold(0.0, f64::max);
    MAX_CONTACTS_PER_SPHERE * particles.len() as f64 * deepest
}

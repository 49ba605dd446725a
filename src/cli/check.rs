//! `grainflow check`: validate a scene and print the plan and the selected model.

use anyhow::Context;

use super::SceneArgs;
use grainflow::physics::describe;
use grainflow::scene;
use grainflow::sim::start_placement::StartPlacement;
use grainflow::sim::{plan, SimError};

/// Arguments of `grainflow check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Threads to plan for (0 = all cores; default: the scene's `run.threads`). With
    /// `--workers`, threads of each worker (default: the cores shared out among them, as
    /// `grainflow run --workers` does; a cluster's `grainflow coordinator` plans for one
    /// thread per worker: give `--threads 1` to see its blocks).
    #[arg(long)]
    threads: Option<usize>,
    /// Also show how this many workers would share the blocks at the start of a fresh run:
    /// each worker's blocks, share of the estimated load and share of it in blocks with no
    /// neighbour on another worker (what it computes while halos travel).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    workers: Option<u32>,
    /// With --workers: the placement file the run would be given (lines `block worker`),
    /// checked against the blocks and workers, instead of the Hilbert-curve placement.
    #[arg(long, requires = "workers")]
    placement: Option<std::path::PathBuf>,
    /// Also measure what each term of the contact law costs per particle-step (short probe
    /// runs on one thread with the term switched off) and what switching it off changes.
    #[arg(long)]
    cost: bool,
    /// Steps of each probe run (with --cost).
    #[arg(long, default_value_t = 200)]
    probe_steps: u64,
}

pub(super) fn check(args: CheckArgs) -> anyhow::Result<()> {
    let path = &args.scene.scene;
    let scene = scene::load(path, &args.scene.overrides)?;
    let threads = match args.workers {
        None => args.threads.unwrap_or(scene.run.threads),
        Some(w) => super::run::local_worker_threads(w as usize, args.threads)?.1,
    };
    let plan = match plan(&scene, threads) {
        Ok(p) => p,
        Err(e @ SimError::TimeStepTooLarge { .. }) => {
            return Err(e).with_context(|| format!("{}", path.display()))
        }
        Err(e) => return Err(e).with_context(|| format!("{}", path.display())),
    };
    println!("scene      {}", path.display());
    println!("particles  {}", scene.particles.len());
    println!(
        "materials  {}",
        scene
            .materials
            .iter()
            .map(|m| m.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    // The run's end (for adaptive steps, the end its steps are planned to).
    let end = plan.end.unwrap_or(plan.dt * plan.steps as f64);
    let removed: Vec<String> = scene
        .walls
        .iter()
        .filter_map(|w| {
            let until = w.until?;
            let late = if until >= end {
                " (after the run's end: never in this run)"
            } else {
                ""
            };
            Some(format!("'{}' removed at {until} s{late}", w.name))
        })
        .collect();
    if removed.is_empty() {
        println!("walls      {}", scene.walls.len());
    } else {
        println!("walls      {}; {}", scene.walls.len(), removed.join(", "));
    }
    println!("model      {}", describe(&scene.model));
    print_cohesion(&scene);
    println!("critical   {}", plan.critical);
    match &plan.adaptive {
        Some(a) => println!(
            "time step  adaptive: {} × the stable step of the current state, at most the critical \
             step, updated every {} steps; {:.4e} s ({:.3} × critical) for the first {} steps; \
             {} steps at that step would reach {:.4e} s",
            a.fraction,
            a.every,
            plan.dt,
            plan.dt / plan.critical.dt,
            2 * a.every,
            plan.steps,
            plan.end.unwrap_or(0.0)
        ),
        None => println!(
            "time step  {:.4e} s ({:.3} × critical), {} steps, {:.4e} s simulated",
            plan.dt,
            plan.dt / plan.critical.dt,
            plan.steps,
            plan.dt * plan.steps as f64
        ),
    }
    let n_blocks = plan.blocks.iter().product::<u32>();
    println!(
        "blocks     {} × {} × {} = {n_blocks} on {} thread(s), halo {:.4e} m",
        plan.blocks[0],
        plan.blocks[1],
        plan.blocks[2],
        // The pool never has more threads than blocks.
        plan.threads.min(n_blocks as usize),
        plan.halo
    );
    println!("output     {}", scene.output.dir.display());
    for r in &scene.output.regions {
        // How many spheres start inside: a region drawn in the wrong place shows at once.
        let inside = scene.particles.x.iter().filter(|&&x| r.contains(x)).count();
        println!(
            "region     {}: [{}, {}, {}]..[{}, {}, {}] m, {inside} sphere(s) inside at the start (stats.csv: {}_count, {}_mass)",
            r.name, r.min.x, r.min.y, r.min.z, r.max.x, r.max.y, r.max.z, r.name, r.name
        );
    }
    for s in &scene.sinks {
        let inside = scene.particles.x.iter().filter(|&&x| s.contains(x)).count();
        let start = if inside > 0 {
            format!("{inside} sphere(s) inside at the start, removed after the first step")
        } else {
            "empty at the start".to_string()
        };
        println!(
            "sink       {}: [{}, {}, {}]..[{}, {}, {}] m, {start} (stats.csv: {}_removed, {}_removed_mass)",
            s.name, s.min.x, s.min.y, s.min.z, s.max.x, s.max.y, s.max.z, s.name, s.name
        );
    }
    for i in &scene.inlets {
        let batches = grainflow::sim::plan::inlet_batches(i, plan.dt, plan.steps);
        let until = if i.until.is_finite() {
            format!("until {} s", i.until)
        } else {
            "to the end".to_string()
        };
        let batch = match i.batch_spheres {
            None => format!("{} sphere(s)", i.count),
            Some(nu) => format!(
                "{nu:.3} sphere(s) on average (a mass rate; at most {})",
                i.count
            ),
        };
        println!(
            "inlet      {}: [{}, {}, {}]..[{}, {}, {}] m (within the domain), {batch} every {} s from {} s {until}: {batches} batch(es) in this run, at most {} sphere(s) (stats.csv: {}_inserted, {}_inserted_mass)",
            i.name, i.min.x, i.min.y, i.min.z, i.max.x, i.max.y, i.max.z, i.every, i.start,
            batches * u64::from(i.count), i.name, i.name
        );
    }
    let t = grainflow::physics::terms(&scene.model);
    let yes = |b: bool| if b { "yes" } else { "no" };
    let walls_of_kind = |kind: &str| {
        scene
            .walls
            .iter()
            .filter(|w| w.shape.kind() == kind)
            .count()
    };
    println!(
        "terms      tangential history {}, rotation {}, rolling resistance {}, cohesion {}; walls: {} plane(s), {} box(es), {} cylinder(s), {} cone(s), {} mesh(es) of {} triangle(s)",
        yes(t.history),
        yes(t.rotation),
        yes(t.rolling),
        yes(t.cohesion),
        walls_of_kind("plane"),
        walls_of_kind("box"),
        walls_of_kind("cylinder"),
        walls_of_kind("cone"),
        walls_of_kind("mesh"),
        scene
            .walls
            .iter()
            .map(|w| match &w.shape {
                grainflow::walls::WallShape::Mesh { triangles } => triangles.len(),
                _ => 0,
            })
            .sum::<usize>(),
    );
    if let Some(workers) = args.workers {
        print_placement(&args, workers, &scene, &plan)?;
    }
    for s in grainflow::sweep::cost::suggestions(&scene) {
        println!("suggest    {s}");
    }
    if args.cost {
        print_costs(&args)?;
    }
    println!("ok");
    Ok(())
}

/// One line per cohesive material pair that can touch: its mixed k, how deep a contact at
/// rest sinks, and the cohesive Bond number, the pull-off force over the weight of the
/// pair's lightest smallest sphere, between two spheres and on a wall of either material.
fn print_cohesion(scene: &scene::Scene) {
    use grainflow::physics::cohesion::{pair_constants, pull_off_force, rest_overlap_ratio};
    if scene.model.cohesion == grainflow::physics::CohesionModel::None {
        return;
    }
    let extents = plan::extents(scene);
    let weight = scene.gravity.length();
    let mats = &scene.materials;
    let pairs =
        scene::touching_material_pairs(mats.len(), &scene.particles, &scene.inlets, &scene.walls);
    let is_wall = |m: usize| scene.walls.iter().any(|w| usize::from(w.material) == m);
    for (a, b) in pairs {
        let (ma, mb) = (&mats[a], &mats[b]);
        let (pa, pb) = (&ma.props, &mb.props);
        let (k, e_star) = pair_constants(pa, pb);
        if k == 0.0 {
            continue;
        }
        let mut line = format!(
            "cohesion   {}–{}: k = {k:.4e} J/m³, a contact at rest sinks to {:.4} R*",
            ma.name,
            mb.name,
            rest_overlap_ratio(k, e_star)
        );
        let bond = |r_eff: f64, mass: f64| pull_off_force(k, e_star, r_eff) / (mass * weight);
        let mut bonds = Vec::new();
        if weight > 0.0 {
            let (ea, eb) = (extents[a], extents[b]);
            if let (Some(ea), Some(eb)) = (ea, eb) {
                let (ra, rb) = (ea.min_radius, eb.min_radius);
                bonds.push(format!(
                    "{:.3} between two spheres",
                    bond(ra * rb / (ra + rb), ea.min_mass.min(eb.min_mass))
                ));
            }
            let sides = if a == b {
                vec![(ea, b)]
            } else {
                vec![(ea, b), (eb, a)]
            };
            for (sphere, wall) in sides {
                if let (Some(e), true) = (sphere, is_wall(wall)) {
                    bonds.push(format!(
                        "{:.3} on a {} wall",
                        bond(e.min_radius, e.min_mass),
                        mats[wall].name
                    ));
                }
            }
        }
        if !bonds.is_empty() {
            line += &format!(
                "; Bond number (pull-off force / smallest sphere's weight) {}",
                bonds.join(", ")
            );
        }
        println!("{line}");
    }
}

/// The `workers` lines: how `workers` workers would share the blocks.
fn print_placement(
    args: &CheckArgs,
    workers: u32,
    scene: &scene::Scene,
    plan: &grainflow::sim::Plan,
) -> anyhow::Result<()> {
    let path = &args.scene.scene;
    let start = StartPlacement::preview(scene, plan, workers, args.placement.as_deref())
        .with_context(|| format!("{}: placement on {workers} workers", path.display()))?;
    let how = match &args.placement {
        Some(file) => format!("placement file {}", file.display()),
        None => "Hilbert-curve placement".to_string(),
    };
    println!(
        "workers    {workers}, {} thread(s) each: {how}, estimated imbalance {:.3} (max / mean load)",
        plan.threads / workers as usize,
        start.imbalance
    );
    for (w, (blocks, load)) in start.per_worker().into_iter().enumerate() {
        let interior = start.interior.get(w).copied().unwrap_or(0.0);
        let note = if blocks > 0 && interior == 0.0 {
            " (nothing to compute while the halos travel)"
        } else {
            ""
        };
        println!(
            "  worker {w}  {blocks} blocks, {:.1} % of the load, {:.0} % of it without a remote neighbour{note}",
            100.0 * load,
            100.0 * interior
        );
    }
    Ok(())
}

fn print_costs(args: &CheckArgs) -> anyhow::Result<()> {
    let path = &args.scene.scene;
    let report = grainflow::sweep::cost::probe_costs(path, &args.scene.overrides, args.probe_steps)
        .with_context(|| format!("{}: probe runs", path.display()))?;
    let Some(full) = report.probes.first() else {
        return Ok(());
    };
    println!(
        "cost       {:.1} ns per particle-step for the full model ({} probe steps, 1 thread)",
        full.ns_per_particle_step, report.steps
    );
    for p in &report.probes[1..] {
        let saved = full.ns_per_particle_step - p.ns_per_particle_step;
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
        println!(
            "  without {:<32} {:.1} ns/particle-step: the term costs {:.1} ns ({:.0} %); positions change by {} mean radii, kinetic energy by {} (--set {})",
            p.without,
            p.ns_per_particle_step,
            saved,
            100.0 * saved / full.ns_per_particle_step,
            f(p.position_change),
            f(p.kinetic_change),
            p.set.as_deref().unwrap_or("")
        );
    }
    Ok(())
}

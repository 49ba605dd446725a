//! `grainflow check`: validate a scene and print the plan and the selected model.

use anyhow::Context;

use super::SceneArgs;
use grainflow::physics::describe;
use grainflow::scene;
use grainflow::sim::{plan, SimError};

/// Arguments of `grainflow check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Threads to plan for (0 = all cores; default: the scene's `run.threads`).
    #[arg(long)]
    threads: Option<usize>,
}

pub(super) fn check(args: CheckArgs) -> anyhow::Result<()> {
    let path = &args.scene.scene;
    let scene = scene::load(path, &args.scene.overrides)?;
    let threads = args.threads.unwrap_or(scene.run.threads);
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
    println!("walls      {}", scene.walls.len());
    println!("model      {}", describe(&scene.model));
    println!("critical   {}", plan.critical);
    println!(
        "time step  {:.4e} s ({:.3} × critical), {} steps, {:.4e} s simulated",
        plan.dt,
        plan.dt / plan.critical.dt,
        plan.steps,
        plan.dt * plan.steps as f64
    );
    println!(
        "blocks     {} × {} × {} = {} on {} thread(s), halo {:.4e} m",
        plan.blocks[0],
        plan.blocks[1],
        plan.blocks[2],
        plan.blocks.iter().product::<u32>(),
        plan.threads,
        plan.halo
    );
    println!("output     {}", scene.output.dir.display());
    println!("ok");
    Ok(())
}

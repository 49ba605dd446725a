//! `grainflow run`: run a scene and print the end-of-run summary.

use std::path::PathBuf;

use super::SceneArgs;
use grainflow::scene;
use grainflow::sim::{self, RunOptions};

/// Arguments of `grainflow run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Compute threads (0 = all cores; default: the scene's `run.threads`).
    #[arg(long)]
    threads: Option<usize>,
    /// Output directory (default: the scene's `output.dir`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write no output files.
    #[arg(long)]
    no_output: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
    /// Print the process's peak resident set size at the end (for `grainflow bench`).
    #[arg(long, hide = true)]
    report_peak_rss: bool,
}

pub(super) fn run(args: RunArgs) -> anyhow::Result<()> {
    let mut scene = scene::load(&args.scene.scene, &args.scene.overrides)?;
    if let Some(out) = args.out {
        scene.output.dir = out;
    }
    let opts = RunOptions {
        threads: args.threads,
        progress: !args.quiet,
        write_output: !args.no_output,
    };
    let s = sim::run_owned(scene, &opts)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.scene.scene.display()))?;
    let wall = s.wall.as_secs_f64();
    println!(
        "{}: {} particles, {} steps of {:.4e} s ({}), blocks {:?} on {} thread(s)",
        args.scene.scene.display(),
        s.particles,
        s.plan.steps,
        s.plan.dt,
        s.model,
        s.plan.blocks,
        s.plan.threads
    );
    let busy = s.compute.as_secs_f64();
    let idle = s.idle.as_secs_f64();
    println!(
        "wall {wall:.3} s, {:.3e} particle-steps/s; compute {:.1} %, waiting {:.1} % of thread time; {} list rebuilds",
        s.particle_steps_per_second,
        100.0 * busy / (busy + idle).max(1e-12),
        100.0 * idle / (busy + idle).max(1e-12),
        s.rebuilds
    );
    if let Some(r) = s.last_stats {
        println!(
            "final: kinetic energy {:.6e} J, potential {:.6e} J, {} contacts, {} wall contacts, max overlap {:.3} % of radius",
            r.kinetic(),
            r.totals.potential,
            r.totals.contacts,
            r.totals.wall_contacts,
            100.0 * r.totals.max_overlap_ratio
        );
    }
    if let Some(dir) = s.output_dir {
        println!("output in {}", dir.display());
    }
    if args.report_peak_rss {
        if let Some(rss) = super::bench::own_peak_rss() {
            println!("peak_rss_bytes {rss}");
        }
    }
    Ok(())
}

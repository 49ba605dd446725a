//! `grainflow sweep`: a scene over combinations of scene keys, each run's wall time and
//! error against a reference, as a table, a CSV file and charts.

use std::path::PathBuf;

use anyhow::Context;

use grainflow::sim::RunOptions;
use grainflow::sweep::{self, Vary};

use super::SceneArgs;

/// Arguments of `grainflow sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// A scene key and the values it takes, e.g. `--vary time.dt_fraction=0.4,0.2,0.1`
    /// (repeatable: every combination runs).
    #[arg(long = "vary", value_name = "KEY=V1,V2,...", required = true)]
    vary: Vec<String>,
    /// Compute threads of each run (default: the scene's).
    #[arg(long)]
    threads: Option<usize>,
    /// Directory for sweep.csv and the charts.
    #[arg(long, short, default_value = "out/sweep")]
    out: PathBuf,
}

/// Runs `grainflow sweep`.
pub(super) fn sweep(args: SweepArgs) -> anyhow::Result<()> {
    let vary: Vec<Vary> = args
        .vary
        .iter()
        .map(|v| sweep::parse_vary(v))
        .collect::<Result<_, _>>()?;
    let opts = RunOptions {
        threads: args.threads,
        progress: false,
        write_output: false,
        resume: None,
    };
    let total: usize = vary.iter().map(|v| v.values.len()).product();
    eprintln!("sweep: {total} runs of {}", args.scene.scene.display());
    let result = sweep::run_sweep(
        &args.scene.scene,
        &args.scene.overrides,
        &vary,
        &opts,
        |k, n, p| match &p.failure {
            None => eprintln!(
                "  [{}/{n}] {}: {:.3} s",
                k + 1,
                p.label,
                p.wall.as_secs_f64()
            ),
            Some(why) => eprintln!("  [{}/{n}] {}: failed: {why}", k + 1, p.label),
        },
    )
    .with_context(|| format!("{}", args.scene.scene.display()))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let csv = args.out.join("sweep.csv");
    result
        .write_csv(&csv)
        .with_context(|| format!("{}: cannot write", csv.display()))?;
    let front = result.pareto_front();
    println!("reference: {}", result.reference.name());
    let impacts = result.points.iter().any(|p| p.impact_errors.is_some());
    if impacts {
        println!(
            "elastic impact: contact duration and peak force against theory in sweep.csv \
             (duration_error, peak_force_error)"
        );
    }
    println!(
        "{:<52} {:>11} {:>9} {:>11} {:>11}  front",
        "run", "dt (s)", "wall (s)", "error", "KE error"
    );
    for (k, p) in result.points.iter().enumerate() {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3e}"));
        match &p.failure {
            None => println!(
                "{:<52} {:>11} {:>9.3} {:>11} {:>11}  {}",
                p.label,
                f(p.dt),
                p.wall.as_secs_f64(),
                f(p.error),
                f(p.kinetic_error),
                if front.contains(&k) { "*" } else { "" }
            ),
            Some(why) => println!("{:<52} failed: {why}", p.label),
        }
    }
    let (png, svg) = (args.out.join("sweep.png"), args.out.join("sweep.svg"));
    let title = format!(
        "{}: error against wall time",
        args.scene
            .scene
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
    );
    sweep::chart::write_charts(&result, &title, &png, &svg, (1100, 720))
        .with_context(|| format!("{}: cannot draw the chart", png.display()))?;
    println!(
        "wrote {}, {} and {}",
        csv.display(),
        png.display(),
        svg.display()
    );
    Ok(())
}

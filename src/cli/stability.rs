//! `grainflow stability`: the largest stable time step of a scene for each integrator and
//! contact law, by bisection, as a table and a CSV file.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;

use grainflow::sweep::stability;

use super::SceneArgs;

/// Arguments of `grainflow stability`.
#[derive(Debug, clap::Args)]
pub struct StabilityArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Integrators to search (comma-separated).
    #[arg(
        long,
        default_value = "verlet,symplectic_euler,forest_ruth",
        value_delimiter = ','
    )]
    integrators: Vec<String>,
    /// Normal contact laws to search (comma-separated; default hooke,hertz, or hertz alone
    /// for a cohesive scene, which the linear spring cannot run).
    #[arg(long, value_delimiter = ',')]
    laws: Option<Vec<String>>,
    /// Steps of each probe run.
    #[arg(long, default_value_t = 2000)]
    steps: u64,
    /// Stop bisecting when the bracket is narrower than this fraction of its upper end.
    #[arg(long, default_value_t = 0.01)]
    tolerance: f64,
    /// Directory for stability.csv.
    #[arg(long, short, default_value = "out/stability")]
    out: PathBuf,
}

/// Runs `grainflow stability`.
pub(super) fn stability(args: StabilityArgs) -> anyhow::Result<()> {
    if !(args.tolerance > 0.0 && args.tolerance < 1.0) {
        anyhow::bail!(
            "--tolerance {}: expected a fraction in (0, 1)",
            args.tolerance
        );
    }
    let laws = args.laws.clone().unwrap_or_else(|| {
        let cohesive = grainflow::scene::load(&args.scene.scene, &args.scene.overrides)
            .is_ok_and(|s| s.model.cohesion != grainflow::physics::CohesionModel::None);
        if cohesive {
            eprintln!("cohesive scene: searching hertz only (cohesion needs it)");
            vec!["hertz".to_string()]
        } else {
            vec!["hooke".to_string(), "hertz".to_string()]
        }
    });
    let limits = stability::search(
        &args.scene.scene,
        &args.scene.overrides,
        &args.integrators,
        &laws,
        args.steps,
        args.tolerance,
        |what, p| match &p.diverged {
            None => eprintln!("  {what}: {:.4} × critical: stable", p.fraction),
            Some(why) => eprintln!("  {what}: {:.4} × critical: diverged ({why})", p.fraction),
        },
    )?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let csv = args.out.join("stability.csv");
    let mut w =
        std::fs::File::create(&csv).with_context(|| format!("{}: cannot write", csv.display()))?;
    writeln!(
        w,
        "integrator,law,critical_s,stable_fraction,unstable_fraction,first_divergence"
    )?;
    println!(
        "{:<18} {:<7} {:>12} {:>15} {:>17}  cause beyond",
        "integrator", "law", "critical (s)", "stable up to", "diverges from"
    );
    for l in &limits {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        let cause = l
            .probes
            .iter()
            .filter(|p| Some(p.fraction) == l.unstable)
            .find_map(|p| p.diverged.clone())
            .unwrap_or_default();
        println!(
            "{:<18} {:<7} {:>12.4e} {:>15} {:>17}  {}",
            l.integrator,
            l.law,
            l.critical,
            f(l.stable),
            f(l.unstable),
            cause
        );
        writeln!(
            w,
            "{},{},{:e},{},{},\"{}\"",
            l.integrator,
            l.law,
            l.critical,
            l.stable.map_or(String::new(), |v| v.to_string()),
            l.unstable.map_or(String::new(), |v| v.to_string()),
            cause.replace('"', "\"\"")
        )?;
    }
    let png = args.out.join("stability.png");
    let title = format!(
        "{}: stability map",
        args.scene
            .scene
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
    );
    grainflow::sweep::chart::write_stability_chart(&limits, &title, &png, (1000, 650))
        .with_context(|| format!("{}: cannot draw the chart", png.display()))?;
    println!("wrote {} and {}", csv.display(), png.display());
    Ok(())
}

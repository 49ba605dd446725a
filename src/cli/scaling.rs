//! `grainflow scaling`: speed-up against cores, in-process threads and local worker
//! processes, for one scene — a table, `scaling.csv` and a chart (PNG and SVG).
//!
//! Every configuration runs in a child process (alternated over `--repeat` rounds, the
//! best kept, as `grainflow bench` does: the machines are shared and noisy), writing only
//! its final state, and the final states must be the same bytes: the determinism contract
//! is checked on the way.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use plotters::prelude::*;

use super::bench::{rate_of, run_child};
use super::SceneArgs;

/// Arguments of `grainflow scaling`.
#[derive(Debug, clap::Args)]
pub struct ScalingArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// In-process thread counts to run, e.g. 1,2,4 (default: 1 to the machine's cores).
    #[arg(long, value_delimiter = ',')]
    threads: Vec<usize>,
    /// Local worker counts to run, one thread each, e.g. 1,2 (default: 1 to the cores;
    /// 0 for none).
    #[arg(long, value_delimiter = ',')]
    workers: Vec<usize>,
    /// Time steps per run (default: the scene's).
    #[arg(long)]
    steps: Option<u64>,
    /// Rounds of timings (each configuration once per round; the best is kept).
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Directory for scaling.csv, the charts and each run's final state.
    #[arg(long, default_value = "scaling")]
    out: PathBuf,
}

/// How one configuration runs.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// In-process, this many threads.
    Threads(usize),
    /// This many local worker processes of one thread.
    Workers(usize),
}

impl Mode {
    /// Cores the configuration computes on.
    fn cores(self) -> usize {
        match self {
            Mode::Threads(n) | Mode::Workers(n) => n,
        }
    }

    fn label(self) -> String {
        match self {
            Mode::Threads(n) => format!("in-process, {n} thread(s)"),
            Mode::Workers(n) => format!("{n} worker(s) of 1 thread"),
        }
    }

    /// The run's subdirectory of `--out`.
    fn dir(self) -> String {
        match self {
            Mode::Threads(n) => format!("threads{n}"),
            Mode::Workers(n) => format!("workers{n}"),
        }
    }

    fn args(self) -> Vec<String> {
        let (threads, workers) = match self {
            Mode::Threads(n) => (n, 0),
            Mode::Workers(n) => (1, n),
        };
        let mut args = vec!["--threads".into(), threads.to_string()];
        if workers > 0 {
            args.extend(["--workers".into(), workers.to_string()]);
        }
        args
    }
}

/// One measured configuration.
struct Point {
    mode: Mode,
    /// Best particle-steps/s over the rounds.
    rate: f64,
}

/// Runs `grainflow scaling`.
pub(super) fn scaling(args: ScalingArgs) -> anyhow::Result<()> {
    let modes = modes(&args)?;
    if args.repeat == 0 {
        bail!("--repeat 0: expected at least 1 round");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the directory", args.out.display()))?;
    let mut points: Vec<Point> = modes
        .iter()
        .map(|&mode| Point { mode, rate: 0.0 })
        .collect();
    for round in 0..args.repeat {
        for p in &mut points {
            let rate = run_one(&args, p.mode)?;
            eprintln!(
                "round {}: {:<28} {rate:>10.3e} particle-steps/s",
                round + 1,
                p.mode.label()
            );
            p.rate = p.rate.max(rate);
        }
    }
    let identical = same_final_states(&args.out, &points)?;
    let base = points[0].rate;
    let name = args.scene.scene.file_name().map_or_else(
        || args.scene.scene.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    println!(
        "grainflow scaling: {name} (best of {} round(s))",
        args.repeat
    );
    println!("  machine: {}", super::machine::description());
    println!(
        "  {:<28} {:>5} {:>15} {:>9} {:>11}",
        "configuration", "cores", "particle-steps/s", "speed-up", "efficiency"
    );
    for p in &points {
        let speedup = p.rate / base;
        println!(
            "  {:<28} {:>5} {:>15.3e} {:>9.3} {:>10.1} %",
            p.mode.label(),
            p.mode.cores(),
            p.rate,
            speedup,
            100.0 * speedup / p.mode.cores() as f64
        );
    }
    println!("  final states: {identical}");
    write_csv(&args.out.join("scaling.csv"), &points)?;
    let title = format!("Speed-up: {name}");
    for file in ["scaling.png", "scaling.svg"] {
        let path = args.out.join(file);
        draw(&path, &points, &title)
            .with_context(|| format!("{}: cannot draw the chart", path.display()))?;
    }
    println!(
        "  wrote {0}/scaling.csv, {0}/scaling.png, {0}/scaling.svg",
        args.out.display()
    );
    Ok(())
}

/// The configurations to run, speed-ups relative to the first (in-process, the fewest
/// threads; or the fewest workers).
fn modes(args: &ScalingArgs) -> anyhow::Result<Vec<Mode>> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let or_all = |given: &[usize]| {
        if given.is_empty() {
            (1..=cores).collect()
        } else {
            let mut v = given.to_vec();
            v.sort_unstable();
            v.dedup();
            v
        }
    };
    let (threads, workers) = (or_all(&args.threads), or_all(&args.workers));
    for (flag, list) in [("--threads", &threads), ("--workers", &workers)] {
        if let Some(bad) = list.iter().find(|&&n| n > 1024) {
            bail!("{flag} {bad}: expected counts from 1 to 1024 (0 for none)");
        }
    }
    let mut modes: Vec<Mode> = threads
        .iter()
        .filter(|&&n| n > 0)
        .map(|&n| Mode::Threads(n))
        .collect();
    modes.extend(
        workers
            .iter()
            .filter(|&&n| n > 0)
            .map(|&n| Mode::Workers(n)),
    );
    if modes.is_empty() {
        bail!("--threads 0 --workers 0: nothing to run");
    }
    Ok(modes)
}

/// Runs `mode` once; returns its particle-steps/s.
fn run_one(args: &ScalingArgs, mode: Mode) -> anyhow::Result<f64> {
    let out = args.out.join(mode.dir());
    let mut argv = vec![
        "run".to_string(),
        args.scene.scene.display().to_string(),
        "--quiet".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    argv.extend(mode.args());
    // Only the final state is written: frames and statistics would time the disk.
    let sets = [
        "output.vtk_every=0",
        "output.stats_every=0",
        "output.final_state=true",
        "output.checkpoint_every=0",
    ];
    let steps = args.steps.map(|n| format!("time.steps={n}"));
    for s in args
        .scene
        .overrides
        .iter()
        .map(String::as_str)
        .chain(sets)
        .chain(steps.as_deref())
    {
        argv.extend(["--set".to_string(), s.to_string()]);
    }
    let summary = run_child(&argv)?;
    rate_of(&summary).with_context(|| format!("{}: the run reported no rate", mode.label()))
}

/// Whether every configuration ended in the same final state, byte for byte.
fn same_final_states(out: &Path, points: &[Point]) -> anyhow::Result<String> {
    let read = |mode: Mode| {
        let path = out.join(mode.dir()).join("final_state.csv");
        std::fs::read(&path).with_context(|| format!("{}: cannot read", path.display()))
    };
    let first = read(points[0].mode)?;
    for p in &points[1..] {
        if read(p.mode)? != first {
            bail!(
                "{} ended in another final state than {}: the determinism contract is broken (compare {}/*/final_state.csv)",
                p.mode.label(),
                points[0].mode.label(),
                out.display()
            );
        }
    }
    Ok(format!(
        "identical in all {} configurations (bit for bit)",
        points.len()
    ))
}

fn write_csv(path: &Path, points: &[Point]) -> anyhow::Result<()> {
    let io = |e: std::io::Error| anyhow::anyhow!("{}: {e}", path.display());
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    writeln!(f, "mode,count,cores,particle_steps_per_s,speedup").map_err(io)?;
    for p in points {
        let (mode, n) = match p.mode {
            Mode::Threads(n) => ("threads", n),
            Mode::Workers(n) => ("workers", n),
        };
        let speedup = p.rate / points[0].rate;
        writeln!(f, "{mode},{n},{},{:e},{speedup}", p.mode.cores(), p.rate).map_err(io)?;
    }
    f.flush().map_err(io)
}

/// Draws speed-up against cores (one series per mode, and the ideal line) to `path`, a
/// PNG or an SVG by its extension.
fn draw(path: &Path, points: &[Point], title: &str) -> anyhow::Result<()> {
    grainflow::output::chart::ensure_font()?;
    let size = (900, 620);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_on(&root, points, title)?;
        root.present().map_err(|e| anyhow::anyhow!("{e}"))
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_on(&root, points, title)?;
        root.present().map_err(|e| anyhow::anyhow!("{e}"))
    }
}

fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[Point],
    title: &str,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("{e}");
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let base = points[0].rate;
    let xmax = points.iter().map(|p| p.mode.cores()).max().unwrap_or(1) as f64 + 0.5;
    let ymax = points
        .iter()
        .map(|p| p.rate / base)
        .fold(xmax, f64::max)
        .max(1.0)
        * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.5..xmax, 0.0..ymax)
        .map_err(|e| err(&e))?;
    grainflow::output::chart::house_axes(&mut chart.configure_mesh())
        .x_labels((2.0 * xmax) as usize)
        .x_label_formatter(&|x: &f64| {
            if x.fract() == 0.0 {
                format!("{x:.0}")
            } else {
                String::new()
            }
        })
        .x_desc("cores (threads, or workers of one thread)")
        .y_desc(format!("speed-up over {}", points[0].mode.label()))
        .draw()
        .map_err(|e| err(&e))?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(DashedLineSeries::new(
            [(1.0, 1.0), (xmax, xmax)],
            6,
            4,
            grey.stroke_width(1),
        ))
        .map_err(|e| err(&e))?
        .label("ideal")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey.stroke_width(2)));
    let series = [
        ("in-process threads", false, RGBColor(31, 119, 180)),
        ("workers (1 thread each)", true, RGBColor(214, 39, 40)),
    ];
    for (label, on_workers, color) in series {
        let line: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| matches!(p.mode, Mode::Workers(_)) == on_workers)
            .map(|p| (p.mode.cores() as f64, p.rate / base))
            .collect();
        if line.is_empty() {
            continue;
        }
        chart
            .draw_series(line.iter().map(|&xy| Circle::new(xy, 5, color.filled())))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(line, color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(3)));
    }
    grainflow::output::chart::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 16)
        .map_err(|e| err(&e))?;
    Ok(())
}

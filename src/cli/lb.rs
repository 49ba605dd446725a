//! `grainflow lb-sim` and `grainflow plot lb`: replay a load-balancing history offline with
//! any strategy and worker count, and draw the load per worker over time.
//!
//! Both read the JSON-lines history a coordinator writes (`grainflow_runtime::balance`);
//! `lb-sim --synthetic` first writes a made-up one (a pour with a slow worker) to try them
//! without a distributed run. Block orders are Hilbert curves of the (tiled) grid, as the
//! coordinator's placement uses.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{anyhow, bail, Context};
use grainflow::sim::placement::hilbert_order;
use grainflow_runtime::balance::{
    read_history, replay, strategy_by_name, synthetic_pour, tile, write_history, History, PourSpec,
    SimConfig, SimReport, DEFAULT_HISTORY, DEFAULT_MAX_MOVES, DEFAULT_STRATEGY,
};
use plotters::prelude::*;

/// Arguments of `grainflow lb-sim`.
#[derive(Debug, clap::Args)]
pub struct LbSimArgs {
    /// The load-balancing history (JSON lines).
    file: PathBuf,
    /// First write a synthetic history to FILE (a pour on 4×2×2 blocks, 2 workers, worker 1
    /// at slowdown 2, 60 windows of 50 steps), then replay it.
    #[arg(long)]
    synthetic: bool,
    /// Strategy: runs, refine or none.
    #[arg(long, default_value = DEFAULT_STRATEGY)]
    strategy: String,
    /// Simulated workers (default: as many as recorded).
    #[arg(long)]
    workers: Option<u32>,
    /// Tile the recorded block grid: `N` (N×N×N) or `AxBxC`, e.g. 5x5x25 makes 16 blocks
    /// 10 000.
    #[arg(long, default_value = "1")]
    blocks_scale: String,
    /// Windows in the load model's median.
    #[arg(long, default_value_t = DEFAULT_HISTORY)]
    history: usize,
    /// Cap on blocks moved per rebalance.
    #[arg(long, default_value_t = DEFAULT_MAX_MOVES)]
    max_moves: usize,
    /// Seconds per migrated block (default: the record's mean, else 0.01).
    #[arg(long)]
    migration_seconds: Option<f64>,
    /// A slow simulated worker, `WORKER:FACTOR` (e.g. `1:2`), or every N-th worker,
    /// `%N:FACTOR` (e.g. `%10:2`). Repeatable.
    #[arg(long = "slowdown", value_name = "WORKER:FACTOR")]
    slowdowns: Vec<String>,
    /// Print every window's figures.
    #[arg(long)]
    per_window: bool,
}

/// Arguments of `grainflow plot lb`.
#[derive(Debug, clap::Args)]
pub(super) struct PlotLbArgs {
    /// The load-balancing history (JSON lines).
    file: PathBuf,
    /// The PNG to write.
    #[arg(short, long, default_value = "load.png")]
    output: PathBuf,
    /// Image size in pixels, `WIDTHxHEIGHT`.
    #[arg(long, default_value = "1200x700")]
    size: String,
}

/// Parses `N` or `AxBxC` (positive integers).
fn parse_dims(text: &str, what: &str) -> anyhow::Result<[u32; 3]> {
    let parts: Vec<&str> = text.split(['x', '×']).collect();
    let nums: Vec<u32> = parts
        .iter()
        .map(|p| p.trim().parse::<u32>().ok().filter(|&n| n > 0))
        .collect::<Option<_>>()
        .ok_or_else(|| anyhow!("{what} `{text}`: expected positive integers, N or AxBxC"))?;
    match nums[..] {
        [n] => Ok([n; 3]),
        [a, b, c] => Ok([a, b, c]),
        _ => bail!("{what} `{text}`: expected N or AxBxC"),
    }
}

/// The simulated slowdowns of `--slowdown` specs on `workers` workers.
fn parse_slowdowns(specs: &[String], workers: u32) -> anyhow::Result<Vec<(u32, f64)>> {
    let mut out = Vec::new();
    for spec in specs {
        let bad =
            || anyhow!("--slowdown `{spec}`: expected WORKER:FACTOR or %N:FACTOR, FACTOR > 0");
        let (who, factor) = spec.split_once(':').ok_or_else(bad)?;
        let factor: f64 = factor.parse().map_err(|_| bad())?;
        if !(factor.is_finite() && factor > 0.0) {
            return Err(bad());
        }
        if let Some(every) = who.strip_prefix('%') {
            let n: u32 = every.parse().ok().filter(|&n| n > 0).ok_or_else(bad)?;
            out.extend((0..workers).step_by(n as usize).map(|w| (w, factor)));
        } else {
            let w: u32 = who.parse().map_err(|_| bad())?;
            if w >= workers {
                bail!("--slowdown `{spec}`: worker {w} does not exist (0..{workers})");
            }
            out.push((w, factor));
        }
    }
    Ok(out)
}

/// Writes the synthetic pour history to `path`.
fn write_synthetic(path: &Path) -> anyhow::Result<()> {
    let spec = PourSpec::default();
    let mut strategy = strategy_by_name(DEFAULT_STRATEGY)?;
    let history = synthetic_pour(&spec, &hilbert_order(spec.dims), strategy.as_mut());
    write_history(path, &history)?;
    eprintln!("wrote a synthetic pour history to {}", path.display());
    Ok(())
}

pub(super) fn lb_sim(args: LbSimArgs) -> anyhow::Result<()> {
    if args.synthetic {
        write_synthetic(&args.file)?;
    }
    let history = read_history(&args.file)?;
    let h = &history.header;
    if history.windows.is_empty() {
        bail!("{}: the history has no window", args.file.display());
    }
    let mut strategy = strategy_by_name(&args.strategy)?;
    let scale = parse_dims(&args.blocks_scale, "--blocks-scale")?;
    let workers = args.workers.unwrap_or(h.workers);
    if workers == 0 {
        bail!("--workers 0: at least one worker is needed");
    }
    let tiled: u64 = h
        .blocks
        .iter()
        .zip(scale)
        .map(|(&d, s)| u64::from(d) * u64::from(s))
        .product();
    if tiled > 1 << 27 {
        bail!(
            "--blocks-scale {}: {tiled} blocks is too many to simulate",
            args.blocks_scale
        );
    }
    let mut config = SimConfig::new(workers);
    config.scale = scale;
    config.history = args.history;
    config.max_moves = args.max_moves;
    config.migration_seconds = args.migration_seconds;
    config.slowdowns = parse_slowdowns(&args.slowdowns, workers)?;
    let (dims, _) = tile(h.blocks, scale);
    let start = Instant::now();
    let order = hilbert_order(dims);
    let report = replay(&history, strategy.as_mut(), &config, &order)?;
    let elapsed = start.elapsed();
    print_report(&args, &history, dims, &report, elapsed.as_secs_f64());
    Ok(())
}

fn print_report(args: &LbSimArgs, history: &History, dims: [u32; 3], r: &SimReport, secs: f64) {
    let h = &history.header;
    let [x, y, z] = h.blocks;
    let [a, b, c] = dims;
    println!(
        "history      {}: {x}×{y}×{z} blocks on {} workers, {} windows, {} steps",
        args.file.display(),
        h.workers,
        history.windows.len(),
        history.end_step()
    );
    println!(
        "replay       strategy {} on {} workers, {} blocks ({a}×{b}×{c}), at most {} moves per rebalance",
        r.strategy, r.workers, r.blocks, args.max_moves
    );
    if args.per_window {
        println!(
            "{:>10} {:>7} {:>12} {:>10} {:>9} {:>6}",
            "step", "steps", "max (s)", "imbalance", "static", "moves"
        );
        for w in &r.windows {
            println!(
                "{:>10} {:>7} {:>12.4} {:>10.3} {:>9.3} {:>6}",
                w.first_step, w.steps, w.max_seconds, w.imbalance, w.static_imbalance, w.moves
            );
        }
    }
    let migration: f64 = r.windows.iter().map(|w| w.migration_seconds).sum();
    println!(
        "run time     {:.3} s predicted, static placement {:.3} s ({:.3}×)",
        r.predicted_seconds,
        r.static_seconds,
        r.predicted_seconds / r.static_seconds.max(f64::MIN_POSITIVE)
    );
    println!(
        "imbalance    max/mean {:.3} on average, static placement {:.3}",
        r.mean_imbalance, r.mean_static_imbalance
    );
    println!(
        "moves        {} blocks, {migration:.3} s of migrations",
        r.moves
    );
    println!("replayed in  {secs:.2} s");
}

/// Draws the load per worker of the history in `a.file` to `a.output`.
pub(super) fn plot_lb(a: &PlotLbArgs) -> anyhow::Result<()> {
    let history = read_history(&a.file)?;
    if history.windows.is_empty() {
        bail!("{}: the history has no window to draw", a.file.display());
    }
    let size = super::plot::parse_size(&a.size)?;
    grainflow::output::chart::ensure_font()?;
    draw_lb(&history, &a.file, &a.output, size)
        .with_context(|| format!("{}: cannot draw the chart", a.output.display()))?;
    eprintln!("wrote {}", a.output.display());
    Ok(())
}

fn draw_lb(history: &History, file: &Path, output: &Path, size: (u32, u32)) -> anyhow::Result<()> {
    let plot_err = |e: &dyn std::fmt::Display| anyhow!("{e}");
    let workers = history.header.workers as usize;
    let end = history.end_step().max(1);
    let ymax = history
        .windows
        .iter()
        .flat_map(|w| w.load.worker_seconds.iter().copied())
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.12;
    let root = BitMapBackend::new(output, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(&e))?;
    let name = file.file_name().map_or_else(
        || file.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let [x, y, z] = history.header.blocks;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Load per worker: {name} ({x}×{y}×{z} blocks, {workers} workers)"),
            ("sans-serif", 26),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0u64..end, 0.0..ymax)
        .map_err(|e| plot_err(&e))?;
    grainflow::output::chart::house_axes(&mut chart.configure_mesh())
        .x_desc("step")
        .y_desc("compute time per window (s)")
        .draw()
        .map_err(|e| plot_err(&e))?;
    // Migrations: a dashed vertical line at the step boundary where blocks moved, with a
    // marker and the number of blocks at the top.
    let migrations: Vec<(u64, usize)> = history
        .windows
        .iter()
        .filter(|w| !w.moves.is_empty())
        .map(|w| (w.first_step + w.load.steps, w.moves.len()))
        .collect();
    let total_moves: usize = migrations.iter().map(|m| m.1).sum();
    let mark = RGBColor(40, 40, 40);
    for (i, &(step, _)) in migrations.iter().enumerate() {
        let line = DashedLineSeries::new(
            [(step, 0.0), (step, ymax * 0.95)],
            6,
            4,
            mark.stroke_width(1),
        );
        let series = chart.draw_series(line).map_err(|e| plot_err(&e))?;
        if i == 0 {
            series
                .label(format!("migration ({total_moves} blocks moved in all)"))
                .legend(move |(lx, ly)| TriangleMarker::new((lx + 10, ly), 6, mark.filled()));
        }
    }
    chart
        .draw_series(migrations.iter().map(|&(step, n)| {
            EmptyElement::at((step, ymax * 0.97))
                + TriangleMarker::new((0, 0), 6, mark.filled())
                + Text::new(format!("{n}"), (7, -8), ("sans-serif", 15).into_font())
        }))
        .map_err(|e| plot_err(&e))?;
    for worker in 0..workers {
        let color = Palette99::pick(worker).to_rgba();
        let points: Vec<(u64, f64)> = history
            .windows
            .iter()
            .map(|w| {
                (
                    w.first_step + w.load.steps / 2,
                    w.load.worker_seconds[worker],
                )
            })
            .collect();
        let series = chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(|e| plot_err(&e))?;
        if workers <= 16 {
            series
                .label(format!("worker {worker}"))
                .legend(move |(lx, ly)| {
                    PathElement::new([(lx, ly), (lx + 20, ly)], color.stroke_width(3))
                });
        }
    }
    grainflow::output::chart::draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 16)?;
    root.present().map_err(|e| plot_err(&e))?;
    Ok(())
}

//! `grainflow plot`: charts of what runs write, as PNG images, with no tool but grainflow.
//! `plot stats` draws columns of a `stats.csv` against time (a kinetic energy dying out, a
//! hopper's discharged mass from its `bin` region); `plot lb` the load per worker of a
//! load-balancing history (see [`super::lb`]).

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context};
use plotters::prelude::*;

/// Arguments of `grainflow plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The chart.
    #[command(subcommand)]
    chart: Chart,
}

/// The charts `grainflow plot` draws.
#[derive(Debug, clap::Subcommand)]
enum Chart {
    /// Columns of a run's stats.csv against time (or another column).
    Stats(PlotStatsArgs),
    /// Compute time per worker over a run's windows, with the migrations marked.
    Lb(super::lb::PlotLbArgs),
}

/// Arguments of `grainflow plot stats`.
#[derive(Debug, clap::Args)]
struct PlotStatsArgs {
    /// The statistics file (`stats.csv` in a run's output directory).
    file: PathBuf,
    /// The columns to draw, separated by commas (e.g. `bin_mass`, or `contacts,wall_contacts`).
    #[arg(long, default_value = "ke_translational,ke_rotational")]
    y: String,
    /// The column along the horizontal axis.
    #[arg(long, default_value = "time")]
    x: String,
    /// Draw the base-10 logarithm of the values (an energy that decays over decades); rows
    /// where a value is not positive leave that curve out.
    #[arg(long)]
    log_y: bool,
    /// The chart's title (default: the file's path).
    #[arg(long)]
    title: Option<String>,
    /// The PNG to write.
    #[arg(short, long, default_value = "stats.png")]
    output: PathBuf,
    /// Image size in pixels, `WIDTHxHEIGHT`.
    #[arg(long, default_value = "1200x700")]
    size: String,
}

/// Draws the chart `args` asks for.
pub(super) fn plot(args: PlotArgs) -> anyhow::Result<()> {
    match args.chart {
        Chart::Stats(a) => plot_stats(&a),
        Chart::Lb(a) => super::lb::plot_lb(&a),
    }
}

/// Parses `WIDTHxHEIGHT` (200 to 8000 pixels each).
pub(super) fn parse_size(text: &str) -> anyhow::Result<(u32, u32)> {
    let bad = || anyhow!("--size `{text}`: expected WIDTHxHEIGHT, each 200 to 8000 pixels");
    let (w, h) = text.split_once('x').ok_or_else(bad)?;
    let px = |s: &str| s.parse::<u32>().ok().filter(|n| (200..=8000).contains(n));
    Ok((px(w).ok_or_else(bad)?, px(h).ok_or_else(bad)?))
}

/// A CSV file of numbers with a header line: its column names and rows.
struct Table {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    /// Reads `path`; every row must have the header's number of fields, all numbers.
    fn read(path: &Path) -> anyhow::Result<Table> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read it", path.display()))?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines
            .next()
            .ok_or_else(|| anyhow!("{}: empty, no header line", path.display()))?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut rows = Vec::new();
        for (n, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != names.len() {
                bail!(
                    "{}:{}: {} fields, the header has {}",
                    path.display(),
                    n + 1,
                    fields.len(),
                    names.len()
                );
            }
            let row = fields
                .iter()
                .zip(&names)
                .map(|(f, name)| {
                    f.trim().parse::<f64>().map_err(|_| {
                        anyhow!(
                            "{}:{}: {name} = {f:?} is not a number",
                            path.display(),
                            n + 1
                        )
                    })
                })
                .collect::<anyhow::Result<Vec<f64>>>()?;
            rows.push(row);
        }
        if rows.is_empty() {
            bail!("{}: a header but no row to draw", path.display());
        }
        Ok(Table { names, rows })
    }

    /// The index of column `name`, or an error listing the columns there are.
    fn column(&self, name: &str, file: &Path) -> anyhow::Result<usize> {
        self.names.iter().position(|n| n == name).ok_or_else(|| {
            anyhow!(
                "{}: no column {name:?}; it has {}",
                file.display(),
                self.names.join(", ")
            )
        })
    }
}

/// Draws `a.y` against `a.x` from `a.file` into `a.output`.
fn plot_stats(a: &PlotStatsArgs) -> anyhow::Result<()> {
    let table = Table::read(&a.file)?;
    let x = table.column(&a.x, &a.file)?;
    let ys =
        a.y.split(',')
            .map(|name| table.column(name.trim(), &a.file).map(|k| (name.trim(), k)))
            .collect::<anyhow::Result<Vec<_>>>()?;
    let size = parse_size(&a.size)?;
    let curves: Vec<(&str, Vec<(f64, f64)>)> = ys
        .iter()
        .map(|&(name, k)| {
            let points = table
                .rows
                .iter()
                .filter(|r| r[x].is_finite() && r[k].is_finite() && (!a.log_y || r[k] > 0.0))
                .map(|r| (r[x], if a.log_y { r[k].log10() } else { r[k] }))
                .collect();
            (name, points)
        })
        .collect();
    if curves.iter().all(|(_, p): &(&str, Vec<_>)| p.is_empty()) {
        bail!(
            "{}: no value to draw in {}{}",
            a.file.display(),
            a.y,
            if a.log_y { " (none positive)" } else { "" }
        );
    }
    grainflow::output::chart::ensure_font()?;
    draw_stats(a, &curves, size)
        .with_context(|| format!("{}: cannot draw the chart", a.output.display()))?;
    eprintln!("wrote {}", a.output.display());
    Ok(())
}

/// The range of `values`, widened a little (and made non-empty).
fn padded(values: impl Iterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let span = (hi - lo).max(1e-12 * hi.abs().max(lo.abs())).max(1e-300);
    lo - pad * span..hi + pad * span
}

fn draw_stats(
    a: &PlotStatsArgs,
    curves: &[(&str, Vec<(f64, f64)>)],
    size: (u32, u32),
) -> anyhow::Result<()> {
    let plot_err = |e: &dyn std::fmt::Display| anyhow!("{e}");
    let all = || curves.iter().flat_map(|(_, p)| p.iter());
    let xs = padded(all().map(|p| p.0), 0.0);
    let ys = padded(all().map(|p| p.1), 0.05);
    let root = BitMapBackend::new(&a.output, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            a.title
                .clone()
                .unwrap_or_else(|| a.file.display().to_string()),
            ("sans-serif", 24),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(xs, ys)
        .map_err(|e| plot_err(&e))?;
    let y_desc = if a.log_y {
        format!("log10 of {}", a.y)
    } else {
        a.y.clone()
    };
    grainflow::output::chart::house_axes(&mut chart.configure_mesh())
        .x_desc(a.x.as_str())
        .y_desc(y_desc)
        .draw()
        .map_err(|e| plot_err(&e))?;
    for (k, (name, points)) in curves.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| plot_err(&e))?
            .label(*name)
            .legend(move |(lx, ly)| {
                PathElement::new([(lx, ly), (lx + 20, ly)], color.stroke_width(3))
            });
    }
    grainflow::output::chart::draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 16)?;
    root.present().map_err(|e| plot_err(&e))?;
    Ok(())
}

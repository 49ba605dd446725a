//! The chart of a sweep: error (log) against wall time (log), every run a labelled point,
//! failed runs listed, the Pareto front (no other run both faster and more accurate) drawn
//! as a line. Written as PNG and SVG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Sweep;
use crate::output::chart::{ensure_font, ChartError};

/// Draws `sweep` to `png` and `svg` (width × height pixels), titled `title`.
pub fn write_charts(
    sweep: &Sweep,
    title: &str,
    png: &Path,
    svg: &Path,
    size: (u32, u32),
) -> Result<(), ChartError> {
    ensure_font()?;
    let root = BitMapBackend::new(png, size).into_drawing_area();
    draw(&root, sweep, title)?;
    root.present().map_err(|e| ChartError::from_display(&e))?;
    let root = SVGBackend::new(svg, size).into_drawing_area();
    draw(&root, sweep, title)?;
    root.present().map_err(|e| ChartError::from_display(&e))
}

/// Log-axis bounds around `values` (positive), padded by a factor of 1.6 each side.
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo.is_finite() {
        (lo / 1.6, hi * 1.6)
    } else {
        (1e-3, 1.0)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sweep: &Sweep,
    title: &str,
) -> Result<(), ChartError> {
    let err = |e: &dyn std::fmt::Display| ChartError::from_display(e);
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let measured: Vec<(usize, f64, f64)> = sweep
        .points
        .iter()
        .enumerate()
        .filter_map(|(k, p)| {
            let e = p.error.filter(|e| *e > 0.0 && e.is_finite())?;
            Some((k, p.wall.as_secs_f64().max(1e-6), e))
        })
        .collect();
    let (x0, x1) = bounds(measured.iter().map(|m| m.1));
    let (y0, y1) = bounds(measured.iter().map(|m| m.2));
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .margin_right(170)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("wall time (s)")
        .y_desc(format!("error ({})", sweep.reference.name()))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .x_labels(6)
        .y_labels(8)
        .x_label_formatter(&|v| compact(*v))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|e| err(&e))?;
    let front = sweep.pareto_front();
    let front_points: Vec<(f64, f64)> = front
        .iter()
        .filter_map(|k| measured.iter().find(|m| m.0 == *k).map(|m| (m.1, m.2)))
        .collect();
    let red = RGBColor(200, 40, 40);
    chart
        .draw_series(LineSeries::new(front_points, red.stroke_width(2)))
        .map_err(|e| err(&e))?
        .label("Pareto front")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], red.stroke_width(3)));
    let blue = RGBColor(30, 90, 180);
    chart
        .draw_series(measured.iter().map(|&(k, x, y)| {
            let on_front = front.contains(&k);
            let color = if on_front { red } else { blue };
            EmptyElement::at((x, y))
                + Circle::new((0, 0), 5, color.filled())
                + Text::new(
                    sweep.points[k].label.clone(),
                    (8, -14),
                    ("sans-serif", 14).into_font(),
                )
        }))
        .map_err(|e| err(&e))?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    // Runs without a measured error (failed, or the reference itself), listed at the bottom.
    let unmeasured: Vec<String> = sweep
        .points
        .iter()
        .enumerate()
        .filter(|(k, _)| !measured.iter().any(|m| m.0 == *k))
        .map(|(k, p)| match &p.failure {
            Some(why) => format!("{}: failed ({})", p.label, shorten(why, 70)),
            None if Some(k) == sweep.finest => format!("{}: reference", p.label),
            None => format!("{}: not measurable", p.label),
        })
        .collect();
    let (_, height) = root.dim_in_pixel();
    for (i, line) in unmeasured.iter().take(6).enumerate() {
        let y = height as i32 - 20 - 18 * (unmeasured.len().min(6) - 1 - i) as i32;
        root.draw(&Text::new(
            line.clone(),
            (110, y),
            ("sans-serif", 14).into_font(),
        ))
        .map_err(|e| err(&e))?;
    }
    Ok(())
}

/// A tick label: two significant digits, plain or in exponent form.
fn compact(v: f64) -> String {
    if (0.01..1000.0).contains(&v.abs()) {
        let digits = (1 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.1e}")
    }
}

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n).collect::<String>() + "…"
    }
}

//! The chart of a sweep: error (log) against wall time (log), every run a labelled point,
//! failed runs listed, the Pareto front (no other run both faster and more accurate) drawn
//! as a line. Written as PNG and SVG.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::Sweep;
use crate::output::chart::{draw_legend, ensure_font, ChartError};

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
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 15)?;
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

/// Draws the stability map of `limits` (one bar per integrator and law: the largest stable
/// fraction of the critical step, a mark where divergence was first seen) to `png`.
pub fn write_stability_chart(
    limits: &[super::stability::StabilityLimit],
    title: &str,
    png: &Path,
    size: (u32, u32),
) -> Result<(), ChartError> {
    ensure_font()?;
    let err = |e: &dyn std::fmt::Display| ChartError::from_display(e);
    let root = BitMapBackend::new(png, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let top = limits
        .iter()
        .filter_map(|l| l.unstable.or(l.stable))
        .fold(1.0f64, f64::max)
        * 1.25;
    let n = limits.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..n as f64, 0.0..top)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n + 1)
        .x_label_formatter(&|_| String::new())
        .x_desc("contact law / integrator")
        .y_desc("largest stable step (× critical step)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(|e| err(&e))?;
    let blue = RGBColor(30, 90, 180);
    let red = RGBColor(200, 40, 40);
    for (k, l) in limits.iter().enumerate() {
        let x = k as f64;
        if let Some(s) = l.stable {
            chart
                .draw_series([Rectangle::new(
                    [(x + 0.2, 0.0), (x + 0.8, s)],
                    blue.filled(),
                )])
                .map_err(|e| err(&e))?;
            chart
                .draw_series([Text::new(
                    format!("{s:.3}"),
                    (x + 0.35, s + 0.03 * top),
                    ("sans-serif", 15).into_font(),
                )])
                .map_err(|e| err(&e))?;
        }
        // The bar's name, inside it near the bottom (white on blue).
        // Short forms that fit a bar of the six a default search draws.
        let integrator = match l.integrator.as_str() {
            "symplectic_euler" => "sympl. Euler".to_string(),
            "forest_ruth" => "Forest–Ruth".to_string(),
            other => other.replace('_', " "),
        };
        for (line, y) in [(&l.law, 0.09), (&integrator, 0.04)] {
            chart
                .draw_series([Text::new(
                    line.replace('_', " "),
                    (x + 0.23, y * top),
                    ("sans-serif", 14).into_font().color(&WHITE),
                )])
                .map_err(|e| err(&e))?;
        }
        if l.stable.is_none() {
            chart
                .draw_series([Text::new(
                    "unstable at every probe".to_string(),
                    (x + 0.2, 0.1 * top),
                    ("sans-serif", 14).into_font(),
                )])
                .map_err(|e| err(&e))?;
        }
        if let Some(u) = l.unstable {
            chart
                .draw_series([PathElement::new(
                    [(x + 0.15, u), (x + 0.85, u)],
                    red.stroke_width(3),
                )])
                .map_err(|e| err(&e))?;
        }
    }
    chart
        .draw_series([PathElement::new(
            [(0.0, 1.0), (n as f64, 1.0)],
            BLACK.stroke_width(1),
        )])
        .map_err(|e| err(&e))?
        .label("critical step (computed from the scene)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    chart
        .draw_series([PathElement::new(
            [(0.0, 0.0), (0.0, 0.0)],
            red.stroke_width(3),
        )])
        .map_err(|e| err(&e))?
        .label("first step found to diverge")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], red.stroke_width(3)));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 15)?;
    root.present().map_err(|e| err(&e))
}

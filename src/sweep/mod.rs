//! Speed against accuracy: run one scene over combinations of scene keys (`--vary`), and
//! measure each run's wall time and its error against a reference — an analytic result
//! where the scene has one ([`reference`](mod@reference)), else the sweep's finest run (smallest step).
//!
//! A run that is refused (step above the critical one) or diverges is kept as a failed
//! point with its cause: the sweep shows where a setting fails, not just that it is slow.

pub mod chart;
pub mod cost;
pub mod reference;
pub mod spec;
pub mod stability;

use std::path::Path;
use std::time::Duration;

use crate::output::FinalState;
use crate::scene::{self, SceneError};
use crate::sim::{self, RunOptions};

pub use reference::Reference;
pub use spec::{combinations, parse_vary, Vary, VaryError};

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A `--vary` option is malformed.
    #[error(transparent)]
    Vary(#[from] VaryError),
    /// A combination does not make a valid scene.
    #[error("combination {label}: {error}")]
    Scene {
        /// The combination.
        label: String,
        /// The scene's error (it names the file).
        error: Box<SceneError>,
    },
}

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    /// `key=value` pairs, space separated.
    pub label: String,
    /// The varied keys and values.
    pub sets: Vec<(String, String)>,
    /// Time step (s), when the run was planned; an adaptive run's mean step once it ran.
    pub dt: Option<f64>,
    /// Steps run.
    pub steps: u64,
    /// Wall time of the stepping.
    pub wall: Duration,
    /// Particle-steps per second.
    pub rate: f64,
    /// Error against the reference (see [`Sweep::reference`]), when measured.
    pub error: Option<f64>,
    /// Final kinetic energy (J).
    pub kinetic: Option<f64>,
    /// |KE − KE of the finest run| / KE of the finest run.
    pub kinetic_error: Option<f64>,
    /// Elastic binary impacts: relative errors of the contact duration and of the peak
    /// force against Hertz or linear theory ([`reference::ImpactTheory`]).
    pub impact_errors: Option<(f64, f64)>,
    /// Why the run failed (refused or diverged), if it did.
    pub failure: Option<String>,
    final_state: Option<FinalState>,
}

/// The result of a sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// What errors are measured against.
    pub reference: Reference,
    /// The runs, in combination order.
    pub points: Vec<SweepPoint>,
    /// The finest successful run (smallest step), by index.
    pub finest: Option<usize>,
}

/// Overrides that turn an adaptive-step scene (`time.dt = "adaptive"`) into one at the same
/// fraction of the critical step, for probes that run a fixed number of steps (cost,
/// stability, bench); none for other scenes.
pub fn fixed_step_overrides(scene: &scene::Scene) -> Vec<String> {
    match scene.time.dt {
        scene::TimeStepSpec::Adaptive { fraction, .. } => vec![
            // A number replaces "adaptive" (and drops the fraction), then the fraction
            // replaces the number.
            "time.dt=1".to_string(),
            format!("time.dt_fraction={fraction:?}"),
        ],
        _ => Vec::new(),
    }
}

/// Runs `scene_path` (with `base` overrides) for every combination of `vary`, calling
/// `progress(k, total, point)` after each run.
pub fn run_sweep(
    scene_path: &Path,
    base: &[String],
    vary: &[Vary],
    opts: &RunOptions,
    mut progress: impl FnMut(usize, usize, &SweepPoint),
) -> Result<Sweep, SweepError> {
    spec::check_distinct(vary)?;
    let combos = combinations(vary);
    let mut points = Vec::with_capacity(combos.len());
    let mut reference = None;
    let mut radii = Vec::new();
    let mut mean_radius = 1.0;
    for (k, sets) in combos.iter().enumerate() {
        let label = sets
            .iter()
            .map(|(key, value)| format!("{key}={value}"))
            .collect::<Vec<_>>()
            .join(" ");
        let mut overrides = base.to_vec();
        overrides.extend(sets.iter().map(|(key, value)| format!("{key}={value}")));
        let scene = scene::load(scene_path, &overrides).map_err(|source| SweepError::Scene {
            label: label.clone(),
            error: Box::new(source),
        })?;
        if reference.is_none() {
            reference = Some(Reference::for_scene(&scene));
            radii = scene.particles.radius.clone();
            let n = radii.len().max(1) as f64;
            mean_radius = radii.iter().sum::<f64>() / n;
        }
        let planned = sim::plan(&scene, opts.threads.unwrap_or(scene.run.threads)).ok();
        // An elastic impact is also measured by its duration and peak force, which need
        // statistics at every step.
        let theory = reference::ImpactTheory::for_scene(&scene);
        let mut scene = scene;
        if theory.is_some() {
            scene.output.stats_every = Some(1);
        }
        let mut point = SweepPoint {
            label,
            sets: sets.clone(),
            dt: planned.as_ref().map(|p| p.dt),
            steps: planned.as_ref().map_or(0, |p| p.steps),
            wall: Duration::ZERO,
            rate: 0.0,
            error: None,
            kinetic: None,
            kinetic_error: None,
            impact_errors: None,
            failure: None,
            final_state: None,
        };
        match sim::run_owned(scene, opts) {
            Ok(s) => {
                point.wall = s.wall;
                point.rate = s.particle_steps_per_second;
                point.kinetic = s.last_stats.map(|r| r.kinetic());
                point.steps = s.steps;
                let t_end = match (&s.plan.adaptive, s.plan.end) {
                    (Some(_), Some(end)) => {
                        // The mean step of an adaptive run.
                        point.dt = Some(end / s.steps.max(1) as f64);
                        end
                    }
                    _ => s.steps as f64 * s.plan.dt,
                };
                point.error = reference
                    .as_ref()
                    .and_then(|r| r.analytic_error(&s.final_state, t_end, &radii));
                if s.plan.adaptive.is_none() {
                    point.impact_errors =
                        theory.map(|t| t.errors(s.contact_rows, s.plan.dt, s.peak_overlap_ratio));
                }
                point.final_state = Some(s.final_state);
            }
            Err(e) => point.failure = Some(e.to_string()),
        }
        progress(k, combos.len(), &point);
        points.push(point);
    }
    let reference = reference.unwrap_or(Reference::Finest);
    let finest = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.failure.is_none())
        .filter_map(|(k, p)| p.dt.map(|dt| (k, dt)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k);
    if let Some(f) = finest {
        let (fine_state, fine_ke) = (points[f].final_state.clone(), points[f].kinetic);
        for p in &mut points {
            if let (Some(ke), Some(fine)) = (p.kinetic, fine_ke) {
                p.kinetic_error = (fine != 0.0).then(|| (ke - fine).abs() / fine.abs());
            }
            if reference == Reference::Finest {
                if let (Some(s), Some(fine)) = (&p.final_state, &fine_state) {
                    p.error = reference::rms_position_error(s, fine, mean_radius);
                }
            }
        }
        if reference == Reference::Finest {
            // The finest run is the reference itself: no error of its own.
            points[f].error = None;
        }
    }
    for p in &mut points {
        p.final_state = None;
    }
    Ok(Sweep {
        reference,
        points,
        finest,
    })
}

impl Sweep {
    /// The points on the Pareto front of (wall time, error): no other point is both faster
    /// and more accurate. By increasing wall time.
    pub fn pareto_front(&self) -> Vec<usize> {
        let mut measured: Vec<(usize, f64, f64)> = self
            .points
            .iter()
            .enumerate()
            .filter_map(|(k, p)| p.error.map(|e| (k, p.wall.as_secs_f64(), e)))
            .collect();
        measured.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)));
        let mut front = Vec::new();
        let mut best = f64::INFINITY;
        for (k, _, e) in measured {
            if e < best {
                best = e;
                front.push(k);
            }
        }
        front
    }

    /// Writes the sweep as CSV: one row per run.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        use std::io::Write;
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        let keys: Vec<&str> = self
            .points
            .first()
            .map(|p| p.sets.iter().map(|(k, _)| k.as_str()).collect())
            .unwrap_or_default();
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
        writeln!(
            w,
            "{}{}dt_s,steps,wall_s,particle_steps_per_s,error,kinetic_J,kinetic_error,duration_error,peak_force_error,pareto,failure",
            keys.join(","),
            if keys.is_empty() { "" } else { "," }
        )?;
        let front = self.pareto_front();
        for (k, p) in self.points.iter().enumerate() {
            let values: Vec<String> = p.sets.iter().map(|(_, v)| csv_field(v)).collect();
            writeln!(
                w,
                "{}{}{},{},{:e},{:e},{},{},{},{},{},{},{}",
                values.join(","),
                if values.is_empty() { "" } else { "," },
                opt(p.dt),
                p.steps,
                p.wall.as_secs_f64(),
                p.rate,
                opt(p.error),
                opt(p.kinetic),
                opt(p.kinetic_error),
                opt(p.impact_errors.map(|e| e.0)),
                opt(p.impact_errors.map(|e| e.1)),
                front.contains(&k),
                csv_field(p.failure.as_deref().unwrap_or(""))
            )?;
        }
        w.flush()
    }
}

/// A CSV field, quoted when it holds a comma or a quote.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

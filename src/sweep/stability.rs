//! Stability limits: for each integrator and contact law, the largest time step (as a
//! fraction of the scene's critical step) that runs a scene without divergence, found by
//! bracketing and bisection. A probe that diverges is recorded with the detected cause, so
//! a step beyond the limit shows as *diverged*, never as merely slow.

use std::path::Path;

use crate::scene::{self, SceneError};
use crate::sim::{self, RunOptions, SimError};

/// One probe run of the search.
#[derive(Debug, Clone)]
pub struct StabilityProbe {
    /// Fraction of the critical step.
    pub fraction: f64,
    /// `None` if the run stayed stable, else the detected cause.
    pub diverged: Option<String>,
}

/// The limit found for one integrator and contact law.
#[derive(Debug, Clone)]
pub struct StabilityLimit {
    /// `time.integrator`.
    pub integrator: String,
    /// `contact.normal`.
    pub law: String,
    /// The scene's critical step with this law (s).
    pub critical: f64,
    /// Largest stable fraction found (`None`: unstable even at the smallest probe).
    pub stable: Option<f64>,
    /// Smallest unstable fraction found (`None`: stable up to the largest probe).
    pub unstable: Option<f64>,
    /// Every probe, in the order run.
    pub probes: Vec<StabilityProbe>,
}

/// Why a stability search could not run.
#[derive(Debug, thiserror::Error)]
pub enum StabilityError {
    /// The scene (with these settings) is invalid.
    #[error("{what}: {error}")]
    Scene {
        /// The integrator and law.
        what: String,
        /// The scene's error.
        error: Box<SceneError>,
    },
    /// A probe failed for another reason than divergence.
    #[error("{what}: {error}")]
    Run {
        /// The integrator, law and fraction.
        what: String,
        /// The run's error.
        error: Box<SimError>,
    },
}

/// Whether a run's error is a divergence (the step is too large), as opposed to a failure
/// that says nothing about stability.
fn is_divergence(e: &SimError) -> bool {
    matches!(e, SimError::Block(_))
}

/// Searches the stability limit of `path` (with `base` overrides) for each integrator and
/// law, probing `steps` steps each, to a relative bracket width of `tolerance`.
pub fn search(
    path: &Path,
    base: &[String],
    integrators: &[String],
    laws: &[String],
    steps: u64,
    tolerance: f64,
    mut progress: impl FnMut(&str, &StabilityProbe),
) -> Result<Vec<StabilityLimit>, StabilityError> {
    let opts = RunOptions {
        threads: Some(1),
        progress: false,
        write_output: false,
        resume: None,
    };
    // Probes run at fixed fractions (they set time.dt_fraction below): an adaptive scene's
    // step is made fixed first. If the scene does not load, each probe says why.
    let fixed = scene::load(path, base)
        .map(|s| super::fixed_step_overrides(&s))
        .unwrap_or_default();
    let mut out = Vec::new();
    for integrator in integrators {
        for law in laws {
            let what = format!("time.integrator={integrator} contact.normal={law}");
            let mut sets = base.to_vec();
            sets.extend(fixed.iter().cloned());
            sets.push(format!("time.integrator=\"{integrator}\""));
            sets.push(format!("contact.normal=\"{law}\""));
            sets.push(format!("time.steps={steps}"));
            let load = |extra: &[String]| {
                let mut all = sets.clone();
                all.extend_from_slice(extra);
                scene::load(path, &all).map_err(|error| StabilityError::Scene {
                    what: what.clone(),
                    error: Box::new(error),
                })
            };
            let scene = load(&[])?;
            let critical = sim::plan(&scene, 1)
                .map(|p| p.critical.dt)
                .map_err(|error| StabilityError::Run {
                    what: what.clone(),
                    error: Box::new(error),
                })?;
            let mut limit = StabilityLimit {
                integrator: integrator.clone(),
                law: law.clone(),
                critical,
                stable: None,
                unstable: None,
                probes: Vec::new(),
            };
            let mut probe = |f: f64, limit: &mut StabilityLimit| -> Result<bool, StabilityError> {
                let extra = [
                    format!("time.dt={:?}", f * critical),
                    "time.force=true".to_string(),
                ];
                let scene = load(&extra)?;
                let diverged = match sim::run_owned(scene, &opts) {
                    Ok(_) => None,
                    Err(e) if is_divergence(&e) => Some(e.to_string()),
                    Err(error) => {
                        return Err(StabilityError::Run {
                            what: format!("{what} at {f} × critical"),
                            error: Box::new(error),
                        })
                    }
                };
                let p = StabilityProbe {
                    fraction: f,
                    diverged,
                };
                progress(&what, &p);
                let stable = p.diverged.is_none();
                limit.probes.push(p);
                Ok(stable)
            };
            // Bracket: from the critical step, halve until stable or double until not.
            let mut f = 1.0;
            if probe(f, &mut limit)? {
                limit.stable = Some(f);
                while f < 64.0 {
                    f *= 2.0;
                    if probe(f, &mut limit)? {
                        limit.stable = Some(f);
                    } else {
                        limit.unstable = Some(f);
                        break;
                    }
                }
            } else {
                limit.unstable = Some(f);
                while f > 1.0 / 64.0 {
                    f /= 2.0;
                    if probe(f, &mut limit)? {
                        limit.stable = Some(f);
                        break;
                    }
                    limit.unstable = Some(f);
                }
            }
            // Bisect the bracket.
            while let (Some(lo), Some(hi)) = (limit.stable, limit.unstable) {
                if (hi - lo) <= tolerance * hi {
                    break;
                }
                let mid = 0.5 * (lo + hi);
                if probe(mid, &mut limit)? {
                    limit.stable = Some(mid);
                } else {
                    limit.unstable = Some(mid);
                }
            }
            out.push(limit);
        }
    }
    Ok(out)
}

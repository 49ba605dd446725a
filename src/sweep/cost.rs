//! The cost of modelling: which terms the kernel includes for a scene, what each costs per
//! particle-step (measured by short probe runs with the term switched off) and what
//! switching it off changes, with suggestions for terms the scene does not need.

use std::path::Path;

use crate::output::FinalState;
use crate::physics::{terms, LawTerms};
use crate::scene::{self, Scene};
use crate::sim::{self, RunOptions};

use super::reference::rms_position_error;

/// One probe run: the scene as given, or with one term switched off.
#[derive(Debug, Clone)]
pub struct Probe {
    /// What was switched off ("nothing" for the full model).
    pub without: String,
    /// The `--set` that switches it off.
    pub set: Option<String>,
    /// Wall time per particle-step (ns).
    pub ns_per_particle_step: f64,
    /// RMS of the position difference with the full model after the probe, in mean radii.
    pub position_change: Option<f64>,
    /// Relative change of the final kinetic energy against the full model.
    pub kinetic_change: Option<f64>,
}

/// What `grainflow check --cost` reports.
#[derive(Debug, Clone)]
pub struct CostReport {
    /// The terms of the scene's law.
    pub terms: LawTerms,
    /// Steps of each probe.
    pub steps: u64,
    /// The full model first, then each term switched off.
    pub probes: Vec<Probe>,
    /// Terms the scene does not need, with the setting that removes them.
    pub suggestions: Vec<String>,
}

/// Terms that cost something and do nothing for `scene`.
pub fn suggestions(scene: &Scene) -> Vec<String> {
    let t = terms(&scene.model);
    let mut out = Vec::new();
    let props = || scene.materials.iter().map(|m| &m.props);
    if t.history && props().all(|m| m.friction == 0.0) {
        out.push(
            "no material has friction: contact.tangential = \"none\" drops the tangential \
             history and the rotation"
                .to_string(),
        );
    }
    if t.cohesion && props().all(|m| m.cohesion_energy_density == 0.0) {
        out.push(
            "no material has cohesion: contact.cohesion = \"none\" drops the cohesion term"
                .to_string(),
        );
    }
    if t.rolling && props().all(|m| m.rolling_friction == 0.0) {
        out.push(
            "no material has rolling friction: contact.rolling = \"none\" drops the rolling term"
                .to_string(),
        );
    }
    out
}

fn probe_run(
    path: &Path,
    overrides: &[String],
    steps: u64,
) -> Result<(f64, FinalState, Option<f64>, f64), sim::SimError> {
    let mut sets = overrides.to_vec();
    sets.push(format!("time.steps={steps}"));
    let scene = scene::load(path, &sets).map_err(|e| sim::SimError::Exec(e.to_string()))?;
    let radius = scene.particles.radius.iter().sum::<f64>() / scene.particles.len().max(1) as f64;
    let opts = RunOptions {
        threads: Some(1),
        progress: false,
        write_output: false,
        resume: None,
    };
    let s = sim::run_owned(scene, &opts)?;
    let ns = 1e9 / s.particle_steps_per_second.max(1e-12);
    Ok((ns, s.final_state, s.last_stats.map(|r| r.kinetic()), radius))
}

/// Probes `path` (with `overrides`): the full model and each term off, `steps` steps each,
/// on one thread.
pub fn probe_costs(
    path: &Path,
    overrides: &[String],
    steps: u64,
) -> Result<CostReport, sim::SimError> {
    let scene = scene::load(path, overrides).map_err(|e| sim::SimError::Exec(e.to_string()))?;
    let law = terms(&scene.model);
    let mut variants: Vec<(String, Option<String>)> = vec![("nothing".into(), None)];
    if law.rolling {
        variants.push((
            "rolling resistance".into(),
            Some("contact.rolling=none".into()),
        ));
    }
    if law.cohesion {
        variants.push(("cohesion".into(), Some("contact.cohesion=none".into())));
    }
    if law.history {
        let what = if law.rolling {
            "tangential history"
        } else {
            "tangential history and rotation"
        };
        variants.push((what.into(), Some("contact.tangential=none".into())));
    }
    let mut probes = Vec::new();
    let mut full: Option<(FinalState, Option<f64>)> = None;
    // Probes run a fixed number of steps: an adaptive scene at its fixed fraction.
    let fixed = super::fixed_step_overrides(&scene);
    for (without, set) in variants {
        let mut sets = overrides.to_vec();
        sets.extend(fixed.iter().cloned());
        sets.extend(set.clone());
        let (ns, state, ke, radius) = probe_run(path, &sets, steps)?;
        let (position_change, kinetic_change) = match &full {
            None => (None, None),
            Some((fs, fke)) => (
                rms_position_error(&state, fs, radius),
                match (ke, fke) {
                    (Some(a), Some(b)) if *b != 0.0 => Some((a - b).abs() / b.abs()),
                    _ => None,
                },
            ),
        };
        if full.is_none() {
            full = Some((state, ke));
        }
        probes.push(Probe {
            without,
            set,
            ns_per_particle_step: ns,
            position_change,
            kinetic_change,
        });
    }
    Ok(CostReport {
        terms: law,
        steps,
        probes,
        suggestions: suggestions(&scene),
    })
}

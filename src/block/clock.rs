//! The block's clock: the size of every step, fixed or adaptive, the time it stands at,
//! and the step that ends the run.
//!
//! Integrators: velocity Verlet and symplectic Euler take one actor step per time step.
//! Forest–Ruth takes three, velocity-Verlet substeps of w₁h, w₀h, w₁h with
//! w₁ = 1/(2 − ∛2), w₀ = −∛2/(2 − ∛2) (Forest & Ruth 1990; Yoshida 1990): the composition of
//! a symmetric second-order step that cancels the third-order error, giving fourth order
//! on smooth problems for three force evaluations, one of them backwards in time. Reports
//! (statistics, frames) come only at whole time steps.
//!
//! Adaptive steps (`time.dt = "adaptive"`): the time step `h` is constant over windows of
//! `W` time steps. Every block records the largest particle speed and overlap ratio it
//! sees during window k ([`Probe`]); during window k+1 it passes on, in every halo message,
//! the maximum of what it recorded and what it received; after W hops (W at least the
//! block grid's diameter) every block holds the global maximum of window k, and from
//! window k+2 on all of them use the same `h` computed from it ([`AdaptiveRule::step_for`]).
//! The maximum is exact and order-free, and the lag is a fixed number of steps, so the
//! step sizes — hence the results — do not depend on the blocks, threads or timing. The
//! first two windows use the fixed-fraction step. When the next step would pass the end
//! time, it is shortened to land on it, and the step after it is the run's last (every
//! block decides this from the same numbers).

use serde::{Deserialize, Serialize};

use super::{BlockError, BlockParams};
use crate::physics::StepModel;
use crate::scene::Integrator;

/// Forest–Ruth substep weights (of the time step) and the offsets of the substeps' start
/// times within the step.
const FOREST_RUTH: ([f64; 3], [f64; 3]) = {
    // 2^(1/3), written out: `powf` is not const.
    let cbrt2 = 1.259_921_049_894_873_2;
    let w1 = 1.0 / (2.0 - cbrt2);
    let w0 = -cbrt2 / (2.0 - cbrt2);
    ([w1, w0, w1], [0.0, w1, w1 + w0])
};

/// The substep weights of an integrator's time step.
fn weights(integrator: Integrator) -> &'static [f64] {
    match integrator {
        Integrator::ForestRuth => &FOREST_RUTH.0,
        Integrator::VelocityVerlet | Integrator::SymplecticEuler => &[1.0],
    }
}

/// Actor steps per time step of an integrator.
pub fn substeps(integrator: Integrator) -> u64 {
    weights(integrator).len() as u64
}

/// How a run sizes its steps (the same in every block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StepRule {
    /// Every time step is `BlockParams::dt`; the run ends at `BlockParams::last_step`.
    Fixed,
    /// The step follows the state (see the module docs).
    Adaptive(AdaptiveRule),
}

/// The settings of adaptive stepping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveRule {
    /// Safety fraction of the stable step (`time.dt_fraction`).
    pub fraction: f64,
    /// Window length W in time steps (`time.adapt_every`).
    pub window: u64,
    /// Upper bound of the step: the scene's critical step (s).
    pub dt_max: f64,
    /// Below this step (s) the run stops as diverged.
    pub dt_min: f64,
    /// End time (s).
    pub end: f64,
    /// The scene's contact modes.
    pub model: StepModel,
    /// Smallest particle radius (m): no particle moves more than a tenth of it per step.
    pub r_min: f64,
    /// Largest particle radius (m), to turn overlap ratios into overlaps.
    pub r_max: f64,
    /// |gravity| (m/s²), to allow for speed gained during the lag.
    pub gravity: f64,
    /// Largest wall speed (m/s).
    pub wall_speed: f64,
}

impl AdaptiveRule {
    /// The time step for a window whose global state two windows earlier was `probe`:
    /// min(dt_max, fraction × stable step at that state, r_min / (10 v)). The speed is
    /// raised by what gravity can add over three windows at `dt_max` and by the fastest
    /// wall, and taken as that of an impact on a resting particle or a wall; two particles
    /// meeting head-on at twice that speed have a stable step only 13 % shorter (Hertz:
    /// ∝ v^(−1/5)), well inside the safety fraction.
    pub fn step_for(&self, probe: Probe) -> f64 {
        let lag = 3.0 * self.window as f64 * self.dt_max;
        let v_rel = probe.speed + self.gravity * lag + self.wall_speed;
        let overlap = probe.overlap_ratio * self.r_max;
        let mut h = self
            .dt_max
            .min(self.fraction * self.model.stable_step(v_rel, overlap));
        if v_rel > 0.0 {
            h = h.min(0.1 * self.r_min / v_rel);
        }
        h
    }
}

/// What a block saw of its state: the largest particle speed (m/s) and overlap ratio.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Probe {
    /// Largest particle speed (m/s).
    pub speed: f64,
    /// Largest overlap / smaller radius.
    pub overlap_ratio: f64,
}

impl Probe {
    /// The element-wise maximum.
    pub fn max(self, other: Probe) -> Probe {
        Probe {
            speed: self.speed.max(other.speed),
            overlap_ratio: self.overlap_ratio.max(other.overlap_ratio),
        }
    }
}

/// A block's clock (part of its packed state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// Time at the start of the current time step (s); adaptive runs only.
    t_full: f64,
    /// The current time step (s).
    h: f64,
    /// The size of the previous (sub)step (s).
    dt_prev: f64,
    /// The run's last actor step, once an adaptive run knows it.
    last: Option<u64>,
    /// Probe of the current window, this block only.
    window: Probe,
    /// Maximum of the previous window's probes, as far as it has spread.
    spreading: Probe,
}

impl Clock {
    /// The clock at step 0 of a run with `params`.
    pub fn new(params: &BlockParams) -> Clock {
        let h = params.dt;
        Clock {
            t_full: 0.0,
            h,
            dt_prev: h * weights(params.integrator)[0],
            last: None,
            window: Probe::default(),
            spreading: Probe::default(),
        }
    }

    /// Takes in a neighbour's spreading probe (every message carries one).
    pub fn receive(&mut self, probe: Probe) {
        self.spreading = self.spreading.max(probe);
    }

    /// The probe this block passes on in its messages.
    pub fn spreading(&self) -> Probe {
        self.spreading
    }

    /// Records this step's probe.
    pub fn observe(&mut self, probe: Probe) {
        self.window = self.window.max(probe);
    }

    /// At the start of actor step `step` (after its messages were taken in): switches
    /// windows and sizes the step in an adaptive run, and decides whether the next time
    /// step is the last. Fails if the adaptive step fell below its floor.
    pub fn begin_step(&mut self, params: &BlockParams, step: u64) -> Result<(), BlockError> {
        let StepRule::Adaptive(rule) = &params.step_rule else {
            return Ok(());
        };
        let k = substeps(params.integrator);
        if step % k != 0 || self.last.is_some_and(|l| step >= l) {
            return Ok(());
        }
        let n = step / k;
        if n > 0 && n % rule.window == 0 {
            if n >= 2 * rule.window {
                self.h = rule.step_for(self.spreading);
                if self.h < rule.dt_min {
                    return Err(BlockError::Diverged {
                        step,
                        particle: u64::MAX,
                        detail: format!(
                            "the adaptive time step fell to {:.3e} s, below its floor {:.3e} s \
                             (largest speed {:.3e} m/s, overlap ratio {:.3e})",
                            self.h, rule.dt_min, self.spreading.speed, self.spreading.overlap_ratio
                        ),
                        cause: "particles are accelerating without bound: check the forces, \
                                walls and materials"
                            .into(),
                    });
                }
            }
            self.spreading = std::mem::take(&mut self.window);
        }
        if self.last.is_none() && self.t_full + self.h >= rule.end {
            self.h = rule.end - self.t_full;
            self.last = Some(step + k);
        }
        Ok(())
    }

    /// The size (s) of actor step `step`'s drift.
    pub fn dt(&self, params: &BlockParams, step: u64) -> f64 {
        let w = weights(params.integrator);
        let h = self.h;
        if w.len() == 1 {
            h
        } else {
            h * w[(step % w.len() as u64) as usize]
        }
    }

    /// The current time step (s): `BlockParams::dt` with fixed steps.
    pub fn step_size(&self) -> f64 {
        self.h
    }

    /// The size (s) of the step before this one (the half kick completing the velocities,
    /// the contact displacement increments).
    pub fn dt_prev(&self) -> f64 {
        self.dt_prev
    }

    /// The time (s) at actor step `step`.
    pub fn time(&self, params: &BlockParams, step: u64) -> f64 {
        let k = substeps(params.integrator);
        let offset = |h: f64| {
            if k == 1 {
                0.0
            } else {
                FOREST_RUTH.1[(step % k) as usize] * h
            }
        };
        match params.step_rule {
            StepRule::Fixed => {
                let n = step / k;
                if k == 1 {
                    n as f64 * params.dt
                } else {
                    n as f64 * params.dt + offset(params.dt)
                }
            }
            StepRule::Adaptive(_) => self.t_full + offset(self.h),
        }
    }

    /// The time step index of actor step `step` if it stands at a whole time step.
    pub fn whole_step(&self, params: &BlockParams, step: u64) -> Option<u64> {
        let k = substeps(params.integrator);
        (step % k == 0).then_some(step / k)
    }

    /// Whether actor step `step` is the run's last (it completes the velocities, reports
    /// and does not drift).
    pub fn is_last(&self, params: &BlockParams, step: u64) -> bool {
        match params.step_rule {
            StepRule::Fixed => step == params.last_step,
            StepRule::Adaptive(_) => self.last == Some(step),
        }
    }

    /// After actor step `step` drifted by `dt`: advances the clock.
    pub fn end_step(&mut self, params: &BlockParams, step: u64, dt: f64) {
        self.dt_prev = dt;
        let k = substeps(params.integrator);
        if step % k == k - 1 {
            self.t_full += self.h;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::submodel::PowerLaw;
    use crate::physics::ContactMode;

    fn adaptive(end: f64, window: u64) -> AdaptiveRule {
        AdaptiveRule {
            fraction: 0.2,
            window,
            dt_max: 1e-4,
            dt_min: 1e-9,
            end,
            model: StepModel {
                modes: vec![ContactMode {
                    m_eff: 1e-6,
                    zeta: 0.0,
                    // Hertz-like: F = c δ^1.5.
                    force: PowerLaw {
                        coefficient: 1e6,
                        exponent: 1.5,
                    },
                    attraction: 0.0,
                }],
                fixed_bound: f64::INFINITY,
            },
            r_min: 1e-3,
            r_max: 1e-3,
            gravity: 0.0,
            wall_speed: 0.0,
        }
    }

    #[test]
    fn forest_ruth_substeps_make_one_step() {
        let (w, c) = FOREST_RUTH;
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert_eq!(c[1], w[0]);
        assert!((c[2] + w[2] - 1.0).abs() < 1e-15);
        let mut p = super::super::tests::params([1, 1, 1], 30);
        p.integrator = Integrator::ForestRuth;
        let clock = Clock::new(&p);
        assert_eq!(clock.time(&p, 9), 3.0 * p.dt);
        assert_eq!(clock.whole_step(&p, 9), Some(3));
        assert_eq!(clock.whole_step(&p, 10), None);
        assert!(clock.dt(&p, 4) < 0.0, "the middle substep runs backwards");
    }

    #[test]
    fn the_step_follows_the_speed_and_stays_within_the_critical_step() {
        let rule = adaptive(1.0, 5);
        let at_rest = rule.step_for(Probe::default());
        assert_eq!(at_rest, rule.dt_max);
        let slow = rule.step_for(Probe {
            speed: 0.1,
            overlap_ratio: 0.0,
        });
        let fast = rule.step_for(Probe {
            speed: 10.0,
            overlap_ratio: 0.0,
        });
        assert!(fast < slow && slow <= rule.dt_max, "{fast} {slow}");
        // A deep overlap stiffens the contact even at rest.
        let pressed = rule.step_for(Probe {
            speed: 0.0,
            overlap_ratio: 0.05,
        });
        assert!(pressed < at_rest);
    }

    #[test]
    fn an_adaptive_run_lands_on_its_end_time() {
        let mut p = super::super::tests::params([1, 1, 1], u64::MAX);
        let end = 1e-3;
        p.dt = 3e-6;
        p.step_rule = StepRule::Adaptive(adaptive(end, 4));
        let mut clock = Clock::new(&p);
        let mut step = 0;
        loop {
            clock.begin_step(&p, step).expect("no floor reached");
            if clock.is_last(&p, step) {
                break;
            }
            // A slow, steady state: the step grows after two windows.
            clock.observe(Probe {
                speed: 0.01,
                overlap_ratio: 0.0,
            });
            clock.receive(clock.spreading());
            let dt = clock.dt(&p, step);
            clock.end_step(&p, step, dt);
            step += 1;
            assert!(step < 10_000, "never ended");
        }
        let t = clock.time(&p, step);
        assert!((t - end).abs() < 1e-15, "ended at {t}, not {end}");
        assert!(
            step < (end / 3e-6) as u64,
            "{step} steps: the step never grew"
        );
    }
}

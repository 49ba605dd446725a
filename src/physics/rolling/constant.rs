//! Constant-torque rolling resistance (model A of Ai et al. 2011, Powder Technol.
//! 206:269; LIGGGHTS `rolling_friction cdt`): M = −μr R* |Fn| ω̂_roll.
//!
//! The torque has constant magnitude and only its direction follows the rolling velocity, so
//! it cannot bring a rolling pair exactly to rest: once ω_roll is about as small as the
//! change the torque makes in one step (μr R* |Fn| dt / I), it flips sign every step and
//! ω_roll jitters around zero with that amplitude. Limiting the torque so that it cannot
//! reverse ω_roll within a step would need the particles' inertia, which the law does not
//! see; grainflow instead returns zero below the threshold [`ROLLING_OMEGA_EPS`] and
//! documents the jitter. Scenes that need resting rolling contacts should use
//! [`Epsd`](super::Epsd), whose spring holds a static torque. No history, no time-step
//! bound.

use glam::DVec3;

use crate::physics::mixing::arithmetic_mean;
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{tangent_part, ContactState, Rolling};
use crate::physics::timestep::{CriticalStep, PairBound};

/// Below this rolling angular speed (rad/s) the constant torque is zero (its direction is
/// undefined at rest).
pub const ROLLING_OMEGA_EPS: f64 = 1.0e-12;

/// Constant-torque rolling resistance.
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantTorque;

/// Pair coefficients of [`ConstantTorque`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantTorqueCoeffs {
    /// Rolling friction coefficient μr (dimensionless), arithmetic mean.
    pub mu_r: f64,
}

impl Rolling for ConstantTorque {
    type Coeffs = ConstantTorqueCoeffs;
    type History = ();
    const NAME: &'static str = "constant-torque";
    const PRESENT: bool = true;

    fn mix(a: &MaterialProps, b: &MaterialProps) -> ConstantTorqueCoeffs {
        ConstantTorqueCoeffs {
            mu_r: arithmetic_mean(a.rolling_friction, b.rolling_friction),
        }
    }

    #[inline(always)]
    fn torque(c: &ConstantTorqueCoeffs, s: &ContactState<'_>, _: &mut ()) -> DVec3 {
        let w = tangent_part(s.kin.w_rel, s.kin.n);
        let wmag = w.length();
        if wmag > ROLLING_OMEGA_EPS {
            let m = c.mu_r * s.kin.r_eff * s.normal_force.abs();
            w * (-m / wmag)
        } else {
            DVec3::ZERO
        }
    }

    fn time_step_bound(_: &ConstantTorqueCoeffs, _: &PairBound<'_>) -> Option<CriticalStep> {
        None
    }
}

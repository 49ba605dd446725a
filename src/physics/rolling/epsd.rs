//! Elastic–plastic spring rolling resistance (model C of Ai et al. 2011, Powder Technol.
//! 206:269, in its undamped form, LIGGGHTS `rolling_friction epsd2`).
//!
//! Per step, with ω_roll the rolling part of ω_i − ω_j and the history M (N·m):
//! 1. M −= (M·n) n (keep the stored torque in the current tangent plane; LIGGGHTS does not,
//!    which lets a twisting component accumulate when contacts rotate);
//! 2. M −= kr ω_roll dt, kr = 2.25 kn μr² R*² (N·m/rad), kn the normal *secant* stiffness
//!    (`kn` for Hooke, 4/3 E* sqrt(R*δ) for Hertz, LIGGGHTS' `sidata.kn`);
//! 3. if |M| > μr R* |Fn|, M is scaled to that limit (full mobilisation, plastic rolling).
//!
//! The returned torque is M. The viscous rolling dashpot of Ai et al. (needing the rolling
//! inertia) is not implemented: its damping is zero, as in `epsd2`. The history is reset by
//! the force kernel when the contact ends.
//!
//! Time-step bound (linear normal law only): the rolling oscillator
//! ω_r = sqrt(kr / I*), 1/I* = 1/I_i + 1/I_j (I = 2/5 m r², solid spheres; I* = I_i for a
//! wall), dt = 2/ω_r. Compared with the normal oscillator, ω_r²/ω0² = 5.625 μr² for a
//! wall contact and 1.41 μr² for two equal spheres, so it only binds for μr ≳ 0.42.

use glam::DVec3;

use crate::physics::mixing::arithmetic_mean;
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{tangent_part, ContactState, Rolling};
use crate::physics::timestep::{CriticalStep, PairBound};

/// The factor of the rolling stiffness kr = 2.25 kn μr² R*² (Ai et al. 2011; LIGGGHTS).
pub const EPSD_STIFFNESS_FACTOR: f64 = 2.25;

/// Elastic–plastic spring rolling resistance (EPSD, undamped).
#[derive(Debug, Clone, Copy, Default)]
pub struct Epsd;

/// Pair coefficients of [`Epsd`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpsdCoeffs {
    /// Rolling friction coefficient μr (dimensionless), arithmetic mean.
    pub mu_r: f64,
}

impl Rolling for Epsd {
    type Coeffs = EpsdCoeffs;
    /// The spring's rolling torque on `i` (N·m).
    type History = DVec3;
    const NAME: &'static str = "epsd";
    const PRESENT: bool = true;

    fn mix(a: &MaterialProps, b: &MaterialProps) -> EpsdCoeffs {
        EpsdCoeffs {
            mu_r: arithmetic_mean(a.rolling_friction, b.rolling_friction),
        }
    }

    #[inline(always)]
    fn torque(c: &EpsdCoeffs, s: &ContactState<'_>, m: &mut DVec3) -> DVec3 {
        let n = s.kin.n;
        let r = s.kin.r_eff;
        let w = tangent_part(s.kin.w_rel, n);
        let kr = EPSD_STIFFNESS_FACTOR * s.normal.stiffness * c.mu_r * c.mu_r * r * r;
        *m = tangent_part(*m, n);
        *m -= w * (kr * s.dt);
        let limit = s.normal_force.abs() * r * c.mu_r;
        let mag = m.length();
        if mag > limit {
            *m *= limit / mag;
        }
        *m
    }

    fn time_step_bound(c: &EpsdCoeffs, pair: &PairBound<'_>) -> Option<CriticalStep> {
        let kn = pair.kn_linear?;
        let r = pair.r_eff;
        let kr = EPSD_STIFFNESS_FACTOR * kn * c.mu_r * c.mu_r * r * r;
        if kr <= 0.0 {
            return None;
        }
        let omega = (kr / pair.inertia_eff).sqrt();
        Some(CriticalStep {
            dt: 2.0 / omega,
            reason: format!(
                "epsd rolling oscillator of materials {}–{}: I* = {:.4e} kg·m², kr = {:.4e} N·m; \
                 dt = 2 sqrt(I*/kr)",
                pair.materials.0, pair.materials.1, pair.inertia_eff, kr
            ),
        })
    }
}

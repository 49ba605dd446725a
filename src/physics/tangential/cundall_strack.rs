//! Linear tangential history spring (Cundall & Strack 1979), as LAMMPS `gran/hooke/history`:
//! Ft = −(kt ξ + ct v_slip), |Ft| ≤ μ|Fn|, with ct = r · c where c is the normal damping
//! coefficient and r the tangential damping ratio (LAMMPS `gammat = r · gamman`).
//!
//! Pair coefficients: kt harmonic mean; μ and r arithmetic means.
//!
//! Time-step bound: the tangential oscillator of two solid spheres. A tangential force F on
//! the contact point accelerates the slip by F (1/m* + r_i²/I_i + r_j²/I_j) = 3.5 F/m*
//! (I = 2/5 m r², the same for a wall contact), so ω_t = sqrt(3.5 kt/m*) and
//! ζ_t = 3.5 ct/(2 m* ω_t); the bound is (2/ω_t)(sqrt(1+ζ_t²) − ζ_t). With the default
//! kt = 2/7 kn, ω_t = ω0: the tangential mode is exactly as stiff as the normal one.

use glam::DVec3;

use super::history_spring;
use crate::physics::mixing::{arithmetic_mean, harmonic_mean};
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{ContactState, Tangential};
use crate::physics::timestep::{damped_verlet_bound, CriticalStep, PairBound};

/// Linear tangential spring with history and Coulomb limit (for [`Hooke`](crate::physics::normal::Hooke)).
#[derive(Debug, Clone, Copy, Default)]
pub struct CundallStrack;

/// Pair coefficients of [`CundallStrack`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CundallStrackCoeffs {
    /// Tangential stiffness kt (N/m), harmonic mean.
    pub kt: f64,
    /// Friction coefficient μ, arithmetic mean.
    pub mu: f64,
    /// Tangential damping as a fraction of the normal damping coefficient, arithmetic mean.
    pub damping_ratio: f64,
}

impl Tangential for CundallStrack {
    type Coeffs = CundallStrackCoeffs;
    /// Accumulated tangential displacement ξ (m).
    type History = DVec3;
    const NAME: &'static str = "cundall-strack";
    const PRESENT: bool = true;

    fn mix(a: &MaterialProps, b: &MaterialProps) -> CundallStrackCoeffs {
        CundallStrackCoeffs {
            kt: harmonic_mean(a.kt, b.kt),
            mu: arithmetic_mean(a.friction, b.friction),
            damping_ratio: arithmetic_mean(a.tangential_damping_ratio, b.tangential_damping_ratio),
        }
    }

    #[inline(always)]
    fn force(c: &CundallStrackCoeffs, s: &ContactState<'_>, xi: &mut DVec3) -> DVec3 {
        let ct = c.damping_ratio * s.damping;
        let limit = c.mu * s.normal_force.abs();
        history_spring(xi, s.kin.slip_velocity(), s.kin.n, c.kt, ct, limit, s.dt)
    }

    fn time_step_bound(c: &CundallStrackCoeffs, pair: &PairBound<'_>) -> Option<CriticalStep> {
        let omega = (3.5 * c.kt / pair.m_eff).sqrt();
        let cn = match pair.kn_linear {
            Some(kn) => 2.0 * pair.zeta * (pair.m_eff * kn).sqrt(),
            None => 0.0,
        };
        let ct = c.damping_ratio * cn;
        let zeta_t = 3.5 * ct / (2.0 * pair.m_eff * omega);
        Some(CriticalStep {
            dt: damped_verlet_bound(omega, zeta_t),
            reason: format!(
                "cundall-strack tangential oscillator of materials {}–{}: m* = {:.4e} kg, \
                 kt = {:.4e} N/m, ζt = {:.4}; ωt = sqrt(3.5 kt/m*), dt = 2/ωt·(sqrt(1+ζt²) − ζt)",
                pair.materials.0, pair.materials.1, pair.m_eff, c.kt, zeta_t
            ),
        })
    }
}

//! Viscous damping of the linear spring: F_d = −c vn, c = 2 ζ sqrt(m* kn),
//! ζ = −ln e / sqrt(ln²e + π²).
//!
//! This gives the linear oscillator exactly the restitution e when the contact is taken to
//! end at δ = 0 (the half period π/ω_d, ω_d = ω0 sqrt(1−ζ²)), which is the LAMMPS convention
//! (no clipping of the attractive force at the end of the contact). In LAMMPS terms
//! (`gran/hooke`), `gamman = c / m*`. The normal force is not clipped at zero.

use crate::physics::mixing::{arithmetic_mean, beta_from_restitution};
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{Damping, NormalState};

/// Restitution-based viscous damping of the Hooke spring.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearViscous;

/// Pair coefficients of [`LinearViscous`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearViscousCoeffs {
    /// Pair restitution e (arithmetic mean), dimensionless.
    pub restitution: f64,
    /// Damping ratio ζ = −ln e/sqrt(ln²e + π²) ≥ 0.
    pub zeta: f64,
}

impl LinearViscousCoeffs {
    /// Coefficients for a pair restitution `e` ∈ (0, 1].
    pub fn from_restitution(e: f64) -> Self {
        LinearViscousCoeffs {
            restitution: e,
            zeta: -beta_from_restitution(e),
        }
    }
}

impl Damping for LinearViscous {
    type Coeffs = LinearViscousCoeffs;
    const NAME: &'static str = "viscous";

    fn mix(a: &MaterialProps, b: &MaterialProps) -> LinearViscousCoeffs {
        LinearViscousCoeffs::from_restitution(arithmetic_mean(a.restitution, b.restitution))
    }

    #[inline(always)]
    fn coefficient(c: &LinearViscousCoeffs, s: &NormalState, m_eff: f64) -> f64 {
        2.0 * c.zeta * (m_eff * s.tangent_stiffness).sqrt()
    }

    fn damping_ratio(c: &LinearViscousCoeffs) -> f64 {
        c.zeta
    }
}

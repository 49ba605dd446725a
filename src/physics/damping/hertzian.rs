//! Viscous damping of the Hertz spring as in LIGGGHTS (`model hertz`) and EDEM (after Tsuji
//! et al. 1992): F_d = −c vn with c = −2 sqrt(5/6) β sqrt(Sn m*), Sn = 2 E* sqrt(R* δ),
//! β = ln e / sqrt(ln²e + π²) ≤ 0.
//!
//! The formula transposes the linear oscillator's damping to the Hertz tangent stiffness.
//! Its realised restitution was measured by `physics::tests::restitution` (velocity
//! Verlet, normal force *not* clipped at zero, contact ending at δ = 0): the deviation from
//! the input e shrinks in proportion to dt and is below 0.11 % at dt = tc/2000 for every
//! e ∈ [0.1, 0.99] (−0.106 % at e = 0.1, −0.022 % at 0.3, −0.004 % at 0.5, +0.001 % at 0.7,
//! +0.000 % at 0.9) and below 0.03 % at tc/8000; it does not depend on the impact speed
//! (the damped Hertz oscillator is self-similar). So without clipping the LIGGGHTS form is
//! accurate and needs no calibration option. *With* clipping (F = max(0, Fn), as some codes
//! do) the same run gives e = 0.253 for 0.1 (+153 %), 0.397 for 0.3 (+32 %), 0.550 for
//! 0.5 (+10 %), 0.718 for 0.7 (+2.6 %), 0.902 for 0.9 (+0.2 %): a further reason grainflow
//! does not clip.

use crate::physics::mixing::{arithmetic_mean, beta_from_restitution};
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{Damping, NormalState};

/// sqrt(5/6), the constant of the LIGGGHTS/EDEM Hertz damping.
pub const SQRT_5_6: f64 = 0.912_870_929_175_276_9;

/// Restitution-based viscous damping of the Hertz spring (LIGGGHTS/EDEM form).
#[derive(Debug, Clone, Copy, Default)]
pub struct HertzViscous;

/// Pair coefficients of [`HertzViscous`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzViscousCoeffs {
    /// Pair restitution e (arithmetic mean), dimensionless.
    pub restitution: f64,
    /// β = ln e/sqrt(ln²e + π²) ≤ 0.
    pub beta: f64,
}

impl HertzViscousCoeffs {
    /// Coefficients for a pair restitution `e` ∈ (0, 1].
    pub fn from_restitution(e: f64) -> Self {
        HertzViscousCoeffs {
            restitution: e,
            beta: beta_from_restitution(e),
        }
    }
}

impl Damping for HertzViscous {
    type Coeffs = HertzViscousCoeffs;
    const NAME: &'static str = "hertz-viscous";

    fn mix(a: &MaterialProps, b: &MaterialProps) -> HertzViscousCoeffs {
        HertzViscousCoeffs::from_restitution(arithmetic_mean(a.restitution, b.restitution))
    }

    #[inline(always)]
    fn coefficient(c: &HertzViscousCoeffs, s: &NormalState, m_eff: f64) -> f64 {
        // LIGGGHTS order: -2.*sqrtFiveOverSix*betaeff*sqrt(Sn*meff).
        -2.0 * SQRT_5_6 * c.beta * (s.tangent_stiffness * m_eff).sqrt()
    }

    /// −β, the damping ratio the same e gives the linear oscillator (an indication only; the
    /// Hertz bound is the Rayleigh step, which ignores damping).
    fn damping_ratio(c: &HertzViscousCoeffs) -> f64 {
        -c.beta
    }
}

//! Hertz–Mindlin no-slip tangential spring with history, as LIGGGHTS `tangential history`
//! with `model hertz`: kt = 8 G* sqrt(R* δ), ct = −2 sqrt(5/6) β sqrt(St m*), St = kt,
//! |Ft| ≤ μ|Fn| (Mindlin 1949; Di Renzo & Di Maio 2004).
//!
//! The update is [`history_spring`] (LAMMPS order) with these δ-dependent kt and ct. Unlike
//! LIGGGHTS, which drops the dashpot while sliding and rescales ξ to μ|Fn|/kt, the sliding
//! branch keeps LAMMPS' rescaling ξ = (μ|Fn|/|Ft|)(ξ + ct v/kt) − ct v/kt, which makes the
//! stored spring consistent with the limited force including its dashpot part. ξ is not
//! rescaled when kt changes with δ (incremental form, as LIGGGHTS).
//!
//! Pair coefficients: G* = 1/(2(2−ν_a)(1+ν_a)/E_a + 2(2−ν_b)(1+ν_b)/E_b), μ and e
//! arithmetic means. No own time-step bound (the Rayleigh step of [`Hertz`] covers it).
//!
//! [`Hertz`]: crate::physics::normal::Hertz

use glam::DVec3;

use super::history_spring;
use crate::physics::damping::SQRT_5_6;
use crate::physics::mixing::{arithmetic_mean, beta_from_restitution, effective_shear};
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{ContactState, Tangential};
use crate::physics::timestep::{CriticalStep, PairBound};

/// Hertz–Mindlin tangential spring with history and Coulomb limit (for [`Hertz`]).
///
/// [`Hertz`]: crate::physics::normal::Hertz
#[derive(Debug, Clone, Copy, Default)]
pub struct Mindlin;

/// Pair coefficients of [`Mindlin`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MindlinCoeffs {
    /// Effective shear modulus G* (Pa).
    pub g_star: f64,
    /// Friction coefficient μ, arithmetic mean.
    pub mu: f64,
    /// β = ln e/sqrt(ln²e + π²) of the pair restitution (≤ 0).
    pub beta: f64,
}

impl Tangential for Mindlin {
    type Coeffs = MindlinCoeffs;
    /// Accumulated tangential displacement ξ (m).
    type History = DVec3;
    const NAME: &'static str = "mindlin";
    const PRESENT: bool = true;

    fn mix(a: &MaterialProps, b: &MaterialProps) -> MindlinCoeffs {
        MindlinCoeffs {
            g_star: effective_shear(a.young, a.poisson, b.young, b.poisson),
            mu: arithmetic_mean(a.friction, b.friction),
            beta: beta_from_restitution(arithmetic_mean(a.restitution, b.restitution)),
        }
    }

    #[inline(always)]
    fn force(c: &MindlinCoeffs, s: &ContactState<'_>, xi: &mut DVec3) -> DVec3 {
        let kt = 8.0 * c.g_star * s.normal.contact_radius;
        let ct = -2.0 * SQRT_5_6 * c.beta * (kt * s.kin.m_eff).sqrt();
        let limit = c.mu * s.normal_force.abs();
        history_spring(xi, s.kin.slip_velocity(), s.kin.n, kt, ct, limit, s.dt)
    }

    fn time_step_bound(_: &MindlinCoeffs, _: &PairBound<'_>) -> Option<CriticalStep> {
        None
    }
}

//! Hertz normal spring: F_el = 4/3 E* sqrt(R* δ) δ (Hertz 1882; as LIGGGHTS
//! `model hertz` and LAMMPS `granular hertz/material`).
//!
//! Pair modulus: E* = 1/((1−ν_a²)/E_a + (1−ν_b²)/E_b), see
//! [`effective_young`](crate::physics::mixing::effective_young). The secant stiffness
//! kn = 4/3 E* sqrt(R*δ) and the tangent stiffness Sn = 2 E* sqrt(R*δ) are handed on to the
//! damping and rolling slots. The sqrt argument is clamped at 0 so a call at δ ≤ 0 returns a
//! finite (zero-stiffness) state instead of NaN.
//!
//! Time-step bound: the Rayleigh step of each particle material at its smallest radius,
//! π R sqrt(ρ/G) / (0.1631 ν + 0.8766), G = E/(2(1+ν)) (Li, Xu & Thornton 2005, Powder
//! Technol. 160:219; the usual EDEM/LIGGGHTS guidance is to run at 10–30 % of it).

use crate::physics::law::ContactKinematics;
use crate::physics::mixing::effective_young;
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{Normal, NormalState, PowerLaw};
use crate::physics::timestep::{rayleigh_step, CriticalStep, PairBound};

/// Hertz normal spring F_el = 4/3 E* sqrt(R* δ) δ.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hertz;

/// Pair coefficients of [`Hertz`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzCoeffs {
    /// Effective Young's modulus E* (Pa).
    pub e_star: f64,
}

impl Normal for Hertz {
    type Coeffs = HertzCoeffs;
    const NAME: &'static str = "hertz";

    fn mix(a: &MaterialProps, b: &MaterialProps) -> HertzCoeffs {
        HertzCoeffs {
            e_star: effective_young(a.young, a.poisson, b.young, b.poisson),
        }
    }

    #[inline(always)]
    fn elastic(c: &HertzCoeffs, k: &ContactKinematics) -> NormalState {
        let a = (k.r_eff * k.overlap).max(0.0).sqrt();
        // Same evaluation order as LIGGGHTS: kn = 4./3.*Yeff*sqrtval; Fn = kn*deltan.
        let kn = 4.0 / 3.0 * c.e_star * a;
        NormalState {
            elastic: kn * k.overlap,
            stiffness: kn,
            tangent_stiffness: 2.0 * c.e_star * a,
            contact_radius: a,
        }
    }

    fn linear_stiffness(_: &HertzCoeffs) -> Option<f64> {
        None
    }

    fn force_law(c: &HertzCoeffs, r_eff: f64) -> PowerLaw {
        PowerLaw {
            coefficient: 4.0 / 3.0 * c.e_star * r_eff.sqrt(),
            exponent: 1.5,
        }
    }

    /// The smaller Rayleigh step of the pair's particle sides.
    fn time_step_bound(_: &HertzCoeffs, pair: &PairBound<'_>) -> Option<CriticalStep> {
        let mut best: Option<CriticalStep> = None;
        for (side, index) in pair.sides.iter().zip([pair.materials.0, pair.materials.1]) {
            let Some(side) = side else { continue };
            let p = side.props;
            let dt = rayleigh_step(side.extent.min_radius, p.density, p.young, p.poisson);
            let better = match &best {
                None => true,
                Some(b) => dt < b.dt,
            };
            if better {
                best = Some(CriticalStep {
                    dt,
                    reason: format!(
                        "hertz Rayleigh step of material {index}: R = {:.4e} m, ρ = {:.4e} kg/m³, \
                         E = {:.4e} Pa, ν = {}; dt = π R sqrt(ρ/G)/(0.1631 ν + 0.8766)",
                        side.extent.min_radius, p.density, p.young, p.poisson
                    ),
                });
            }
        }
        best
    }
}

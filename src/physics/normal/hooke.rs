//! Linear normal spring (Hooke, Cundall & Strack 1979): F_el = kn δ.
//!
//! Pair stiffness: harmonic mean of the two materials' `kn` (see
//! [`harmonic_mean`](crate::physics::mixing::harmonic_mean)), so a one-material scene keeps
//! its `kn` exactly. Time-step bound: the velocity-Verlet stability limit of the damped
//! linear oscillator, see [`damped_verlet_bound`].

use crate::physics::law::ContactKinematics;
use crate::physics::mixing::harmonic_mean;
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{Normal, NormalState, PowerLaw};
use crate::physics::timestep::{damped_verlet_bound, CriticalStep, PairBound};

/// Linear normal spring F_el = kn δ (LAMMPS `gran/hooke`, `hooke` normal sub-model).
#[derive(Debug, Clone, Copy, Default)]
pub struct Hooke;

/// Pair coefficients of [`Hooke`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HookeCoeffs {
    /// Normal stiffness kn (N/m), harmonic mean of the materials' `kn`.
    pub kn: f64,
}

impl Normal for Hooke {
    type Coeffs = HookeCoeffs;
    const NAME: &'static str = "hooke";

    fn mix(a: &MaterialProps, b: &MaterialProps) -> HookeCoeffs {
        HookeCoeffs {
            kn: harmonic_mean(a.kn, b.kn),
        }
    }

    #[inline(always)]
    fn elastic(c: &HookeCoeffs, k: &ContactKinematics) -> NormalState {
        NormalState {
            elastic: c.kn * k.overlap,
            stiffness: c.kn,
            tangent_stiffness: c.kn,
            contact_radius: 0.0,
        }
    }

    fn linear_stiffness(c: &HookeCoeffs) -> Option<f64> {
        Some(c.kn)
    }

    fn force_law(c: &HookeCoeffs, _r_eff: f64) -> PowerLaw {
        PowerLaw {
            coefficient: c.kn,
            exponent: 1.0,
        }
    }

    /// ω0 = sqrt(kn/m*), dt = (2/ω0)(sqrt(1+ζ²) − ζ) for the pair's lightest particles.
    fn time_step_bound(c: &HookeCoeffs, pair: &PairBound<'_>) -> Option<CriticalStep> {
        let omega = (c.kn / pair.m_eff).sqrt();
        let dt = damped_verlet_bound(omega, pair.zeta);
        Some(CriticalStep {
            dt,
            reason: format!(
                "hooke normal oscillator of materials {}–{}: m* = {:.4e} kg, kn = {:.4e} N/m, \
                 ζ = {:.4}; dt = 2/ω0·(sqrt(1+ζ²) − ζ)",
                pair.materials.0, pair.materials.1, pair.m_eff, c.kn, pair.zeta
            ),
        })
    }
}

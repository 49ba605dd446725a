//! Validation tests of the contact laws: analytic impacts (Chung & Ooi 2011), restitution,
//! friction and rolling limits, mixing tables, time-step bounds and robustness.
//!
//! The impacts are driven by [`integrator::run_impact`], a one-contact, one-dimensional
//! velocity-Verlet integrator (LAMMPS' half-step order) that builds
//! [`ContactKinematics`](super::ContactKinematics) each step exactly as the force kernel
//! will.
mod cohesion;
mod friction;
mod impact;
mod integrator;
mod lammps;
mod props;
mod restitution;
mod tables;

use super::spec::MaterialProps;

/// A Hertz material (E, ν, ρ) with restitution `e` and friction `mu`.
fn hertz_material(young: f64, poisson: f64, density: f64, e: f64, mu: f64) -> MaterialProps {
    MaterialProps {
        density,
        young,
        poisson,
        restitution: e,
        friction: mu,
        ..MaterialProps::default()
    }
}

/// A linear material (kn, kt = 2/7 kn) with restitution `e` and friction `mu`.
fn linear_material(kn: f64, e: f64, mu: f64) -> MaterialProps {
    MaterialProps {
        kn,
        kt: kn * 2.0 / 7.0,
        restitution: e,
        friction: mu,
        ..MaterialProps::default()
    }
}

/// Mass (kg) of a sphere of radius `r` (m) and density `rho` (kg/m³).
fn sphere_mass(r: f64, rho: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r * rho
}

/// |a − b| ≤ tol · |b|.
#[track_caller]
fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
    let err = ((a - b) / b).abs();
    assert!(
        err <= tol,
        "{what}: got {a:.9e}, expected {b:.9e}, rel. error {err:.3e} > {tol:e}"
    );
}

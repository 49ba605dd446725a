//! Elastic normal impacts against the closed-form Hertz solution — Chung & Ooi (2011),
//! Granular Matter 13:643, tests 1 (two identical spheres) and 2 (sphere on a rigid
//! plane) — and the linear law's contact duration.
//!
//! Hertz: δmax = (15 m* v²/(16 E* sqrt(R*)))^(2/5), Fmax = 4/3 E* sqrt(R*) δmax^(3/2),
//! tc = 2.868 (m*²/(R* E*² v))^(1/5), v the relative approach speed. Each is asserted
//! within 1 % at dt = tc/1000 (measured errors are ~1e-5 or below; 1 % is the benchmark's
//! tolerance). Materials: alumina (E = 3.8e11 Pa, ν = 0.23, ρ = 4000 kg/m³) and cast iron
//! (E = 1.0e11 Pa, ν = 0.25, ρ = 7000 kg/m³), R = 0.01 m, relative speed 20 m/s for test 1
//! (our reading of the paper's table); aluminium alloy (E = 7.0e10 Pa, ν = 0.33,
//! ρ = 2700 kg/m³) and magnesium alloy (E = 4.0e10 Pa, ν = 0.35, ρ = 1800 kg/m³), R = 0.1 m,
//! 0.2 m/s for test 2, plus the brief's material (E = 4.8e10 Pa, ν = 0.2, ρ = 2800 kg/m³,
//! R = 0.1 m) in both. The check is against the closed form, so the exact paper values do
//! not matter: any consistent material tests the law.

use super::integrator::{Impact, ImpactResult, Partner};
use super::{assert_rel, hertz_material, linear_material, sphere_mass};
use crate::physics::damping::{HertzViscous, LinearViscous};
use crate::physics::mixing::{beta_from_restitution, effective_young};
use crate::physics::normal::{Hertz, Hooke};
use crate::physics::rolling::NoRolling;
use crate::physics::tangential::NoTangential;
use crate::physics::{Composed, MaterialProps};

type HertzLaw = Composed<Hertz, HertzViscous, NoTangential, NoRolling>;
type HookeLaw = Composed<Hooke, LinearViscous, NoTangential, NoRolling>;

struct Analytic {
    max_overlap: f64,
    max_force: f64,
    duration: f64,
}

fn hertz_analytic(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> Analytic {
    let max_overlap = (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
    Analytic {
        max_overlap,
        max_force: 4.0 / 3.0 * e_star * r_eff.sqrt() * max_overlap.powf(1.5),
        duration: 2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * v)).powf(0.2),
    }
}

fn check(got: &ImpactResult, want: &Analytic, tol: f64, what: &str) {
    assert_rel(
        got.max_overlap,
        want.max_overlap,
        tol,
        &format!("{what}: δmax"),
    );
    assert_rel(got.max_force, want.max_force, tol, &format!("{what}: Fmax"));
    assert_rel(got.duration, want.duration, tol, &format!("{what}: tc"));
    assert_rel(got.restitution, 1.0, tol, &format!("{what}: e (elastic)"));
}

fn elastic(young: f64, poisson: f64, density: f64) -> MaterialProps {
    hertz_material(young, poisson, density, 1.0, 0.0)
}

/// Chung & Ooi test 1: two identical spheres, elastic.
#[test]
fn chung_ooi_1_two_identical_spheres() {
    let cases = [
        ("alumina", elastic(3.8e11, 0.23, 4000.0), 0.01, 20.0),
        ("cast iron", elastic(1.0e11, 0.25, 7000.0), 0.01, 20.0),
        ("brief material", elastic(4.8e10, 0.2, 2800.0), 0.1, 0.2),
    ];
    for (name, mat, radius, speed) in cases {
        let law = HertzLaw::new(std::slice::from_ref(&mat));
        let mass = sphere_mass(radius, mat.density);
        let impact = Impact {
            mass,
            radius,
            partner: Partner::Sphere { mass, radius },
            materials: (0, 0),
            speed,
        };
        let (m_eff, r_eff) = impact.effective();
        let e_star = mat.young / (2.0 * (1.0 - mat.poisson * mat.poisson));
        let want = hertz_analytic(m_eff, r_eff, e_star, speed);
        let got = impact.run(&law, want.duration / 1000.0, 10_000);
        check(&got, &want, 0.01, name);
        // Far tighter in practice: the integration error at tc/1000 is tiny.
        assert_rel(got.max_overlap, want.max_overlap, 1e-4, name);
    }
}

/// Chung & Ooi test 2: a sphere on a rigid plane (wall convention R* = r, m* = m; the wall
/// material has E = ∞, so E* = E/(1 − ν²)).
#[test]
fn chung_ooi_2_sphere_on_rigid_plane() {
    let cases = [
        ("aluminium alloy", elastic(7.0e10, 0.33, 2700.0)),
        ("magnesium alloy", elastic(4.0e10, 0.35, 1800.0)),
        ("brief material", elastic(4.8e10, 0.2, 2800.0)),
    ];
    for (name, mat) in cases {
        let wall = MaterialProps {
            young: f64::INFINITY,
            ..mat.clone()
        };
        let law = HertzLaw::new(&[mat.clone(), wall]);
        let (radius, speed) = (0.1, 0.2);
        let impact = Impact {
            mass: sphere_mass(radius, mat.density),
            radius,
            partner: Partner::Wall,
            materials: (0, 1),
            speed,
        };
        let e_star = effective_young(mat.young, mat.poisson, f64::INFINITY, mat.poisson);
        assert_rel(
            e_star,
            mat.young / (1.0 - mat.poisson * mat.poisson),
            1e-15,
            "E*",
        );
        let want = hertz_analytic(impact.mass, radius, e_star, speed);
        let got = impact.run(&law, want.duration / 1000.0, 10_000);
        check(&got, &want, 0.01, name);
        assert_rel(got.duration, want.duration, 1e-3, name);
    }
}

/// Linear spring–dashpot: tc = π / sqrt(kn/m* − (c/2m*)²), and the realised restitution is
/// the input (the linear oscillator's damping is exact).
#[test]
fn linear_contact_duration() {
    for e in [1.0, 0.9, 0.5, 0.2] {
        let mat = linear_material(1.0e5, e, 0.0);
        let law = HookeLaw::new(std::slice::from_ref(&mat));
        let (mass, radius) = (0.01, 0.005);
        let impact = Impact {
            mass,
            radius,
            partner: Partner::Sphere { mass, radius },
            materials: (0, 0),
            speed: 1.0,
        };
        let m_eff = mass / 2.0;
        let zeta = -beta_from_restitution(e);
        let c = 2.0 * zeta * (m_eff * mat.kn).sqrt();
        let wd = (mat.kn / m_eff - (c / (2.0 * m_eff)).powi(2)).sqrt();
        let tc = std::f64::consts::PI / wd;
        let got = impact.run(&law, tc / 1000.0, 10_000);
        assert_rel(got.duration, tc, 0.01, &format!("tc at e = {e}"));
        // The damping sees the half-step velocity (LAMMPS order), a first-order lag:
        // measured 3.3e-4 at e = 0.5 and dt = tc/1000.
        assert_rel(got.duration, tc, 1e-3, &format!("tc at e = {e} (tight)"));
        assert_rel(got.restitution, e, 1e-3, &format!("e = {e}"));
    }
}

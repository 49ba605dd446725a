//! Realised restitution versus input (Chung & Ooi 2011 test 3), for the Hooke and Hertz
//! laws, sphere on a wall and two identical spheres, e = 0.1, 0.3, 0.5, 0.7, 0.9.
//!
//! - Hooke (dt = tc/1000): the damping is exact for the linear oscillator; what remains is
//!   the first-order lag of the half-step velocity the damping sees. Measured: ≤ 0.26 %
//!   (e = 0.1), ≤ 0.04 % for e ≥ 0.3. Asserted: 1 % (the brief's bound).
//! - Hertz with the LIGGGHTS/EDEM damping (dt = tc/2000), normal force not clipped:
//!   measured −0.106 % at e = 0.1, −0.022 % at 0.3, −0.004 % at 0.5, +0.001 % at 0.7,
//!   +0.000 % at 0.9, identical at 0.2 and 5 m/s, and ∝ dt (−0.028 % at e = 0.1 and
//!   tc/8000). Asserted: 0.3 % at tc/2000 (≈ 3× the worst measured, still a sharp test: a
//!   damping constant off by 1 % shifts e = 0.3 by ≈ 1 %), 0.05 % at tc/8000, and speed
//!   independence to 1e-6.

use super::integrator::{Impact, Partner};
use super::{assert_rel, hertz_material, linear_material, sphere_mass};
use crate::physics::damping::{HertzViscous, LinearViscous};
use crate::physics::normal::{Hertz, Hooke};
use crate::physics::rolling::NoRolling;
use crate::physics::tangential::NoTangential;
use crate::physics::Composed;

type HertzLaw = Composed<Hertz, HertzViscous, NoTangential, NoRolling>;
type HookeLaw = Composed<Hooke, LinearViscous, NoTangential, NoRolling>;

const RESTITUTIONS: [f64; 5] = [0.1, 0.3, 0.5, 0.7, 0.9];

fn partners(mass: f64, radius: f64) -> [Partner; 2] {
    [Partner::Wall, Partner::Sphere { mass, radius }]
}

#[test]
fn hooke_restitution_is_exact() {
    let (mass, radius, kn) = (0.01, 0.005, 1.0e5);
    for e in RESTITUTIONS {
        let law = HookeLaw::new(&[linear_material(kn, e, 0.0)]);
        for partner in partners(mass, radius) {
            let imp = Impact {
                mass,
                radius,
                partner,
                materials: (0, 0),
                speed: 1.0,
            };
            let (m_eff, _) = imp.effective();
            let tc = std::f64::consts::PI * (m_eff / kn).sqrt();
            let got = imp.run(&law, tc / 1000.0, 100_000);
            assert_rel(
                got.restitution,
                e,
                0.01,
                &format!("hooke e = {e}, {partner:?}"),
            );
        }
    }
}

fn hertz_restitution(e: f64, partner: Partner, speed: f64, steps_per_tc: f64) -> f64 {
    let (young, poisson, rho, radius) = (7.0e10, 0.33, 2700.0, 0.1);
    let law = HertzLaw::new(&[hertz_material(young, poisson, rho, e, 0.0)]);
    let mass = sphere_mass(radius, rho);
    let partner = match partner {
        Partner::Wall => Partner::Wall,
        Partner::Sphere { .. } => Partner::Sphere { mass, radius },
    };
    let imp = Impact {
        mass,
        radius,
        partner,
        materials: (0, 0),
        speed,
    };
    let (m_eff, r_eff) = imp.effective();
    let e_star = young / (2.0 * (1.0 - poisson * poisson));
    let tc = 2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * speed)).powf(0.2);
    imp.run(&law, tc / steps_per_tc, 1_000_000).restitution
}

#[test]
fn hertz_restitution_liggghts_form() {
    for e in RESTITUTIONS {
        for partner in partners(1.0, 1.0) {
            let slow = hertz_restitution(e, partner, 0.2, 2000.0);
            let fast = hertz_restitution(e, partner, 5.0, 2000.0);
            assert_rel(
                slow,
                e,
                3e-3,
                &format!("hertz e = {e}, {partner:?}, tc/2000"),
            );
            assert_rel(
                fast,
                slow,
                1e-6,
                &format!("hertz e = {e}, speed independence"),
            );
            let fine = hertz_restitution(e, partner, 0.2, 8000.0);
            assert_rel(
                fine,
                e,
                5e-4,
                &format!("hertz e = {e}, {partner:?}, tc/8000"),
            );
        }
    }
}

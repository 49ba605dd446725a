//! Tangential (Coulomb limit, sticking spring, projection) and rolling (constant torque,
//! EPSD) behaviour, driven by prescribed kinematics. Tolerances are round-off sized
//! (1e-12 relative) because these are algebraic identities of one step, not integrations.

use glam::DVec3;

use super::{assert_rel, hertz_material, linear_material};
use crate::physics::damping::{HertzViscous, LinearViscous, SQRT_5_6};
use crate::physics::mixing::{beta_from_restitution, effective_shear};
use crate::physics::normal::{Hertz, Hooke};
use crate::physics::rolling::{ConstantTorque, Epsd, NoRolling};
use crate::physics::tangential::{CundallStrack, Mindlin, NoTangential};
use crate::physics::{Composed, ContactKinematics, ContactLaw, MaterialProps};

type HookeCs = Composed<Hooke, LinearViscous, CundallStrack, NoRolling>;
type HertzMindlin = Composed<Hertz, HertzViscous, Mindlin, NoRolling>;
type HookeCdt = Composed<Hooke, LinearViscous, NoTangential, ConstantTorque>;
type HookeEpsd = Composed<Hooke, LinearViscous, CundallStrack, Epsd>;
type HertzEpsd = Composed<Hertz, HertzViscous, NoTangential, Epsd>;

const R_EFF: f64 = 0.005;
const M_EFF: f64 = 0.01;

fn kin(n: DVec3, overlap: f64, v_rel: DVec3, w_rel: DVec3) -> ContactKinematics {
    ContactKinematics {
        n,
        overlap,
        distance: 2.0 * R_EFF * 2.0 - overlap,
        r_eff: R_EFF,
        m_eff: M_EFF,
        v_rel,
        w_lever: DVec3::ZERO,
        w_rel,
        wall: false,
    }
}

fn sliding_respects_coulomb<L: ContactLaw>(law: &L, mu: f64) {
    let mut h = L::History::default();
    let dt = 1.0e-6;
    let mut slid = false;
    for step in 0..4000 {
        let t = step as f64 * dt;
        // Normal velocity oscillates (damping on), the normal turns slowly, slip persists.
        let angle = 200.0 * t;
        let n = DVec3::new(angle.cos(), angle.sin(), 0.0);
        let tangent = DVec3::Z;
        let vn = 0.05 * (3000.0 * t).sin();
        let k = kin(n, 1.0e-4, n * vn + tangent * 0.5, DVec3::ZERO);
        let f = law.force(0, 0, &k, &mut h, dt);
        let fn_mag = f.normal_magnitude;
        let ft = f.force - n * f.force.dot(n);
        let limit = mu * fn_mag;
        assert!(
            ft.length() <= limit * (1.0 + 1e-12) + 1e-12,
            "step {step}: |Ft| = {} > μ|Fn| = {limit}",
            ft.length()
        );
        if ft.length() >= limit * (1.0 - 1e-12) {
            slid = true;
            assert!(ft.dot(tangent) < 0.0, "friction must oppose the slip");
        }
        // Torque lever is n × Ft.
        assert!((f.lever - n.cross(ft)).length() <= 1e-12 * (1.0 + ft.length()));
    }
    assert!(slid, "sliding was never reached");
}

#[test]
fn coulomb_limit_under_sustained_sliding() {
    let mu = 0.4;
    sliding_respects_coulomb(&HookeCs::new(&[linear_material(1.0e5, 0.5, mu)]), mu);
    let hertz = hertz_material(1.0e8, 0.3, 2500.0, 0.5, mu);
    sliding_respects_coulomb(&HertzMindlin::new(&[hertz]), mu);
}

#[test]
fn sticking_spring_is_kt_xi() {
    let mut mat = linear_material(1.0e5, 0.5, 0.5);
    mat.tangential_damping_ratio = 0.0;
    let law = HookeCs::new(&[mat.clone()]);
    let (dt, v, steps) = (1.0e-6, 1.0e-3, 100);
    let mut h = <HookeCs as ContactLaw>::History::default();
    let mut f = crate::physics::ContactForce::default();
    for _ in 0..steps {
        let k = kin(DVec3::X, 1.0e-4, DVec3::Y * v, DVec3::ZERO);
        f = law.force(0, 0, &k, &mut h, dt);
    }
    let xi = steps as f64 * v * dt;
    let ft = f.force.y;
    assert_rel(h.tangential.y, xi, 1e-12, "ξ = Σ v dt");
    assert_rel(ft, -mat.kt * h.tangential.y, 1e-12, "Ft = −kt ξ");
    assert!(ft.abs() < 0.5 * f.normal_magnitude, "should be sticking");

    // With tangential damping: Ft = −(kt ξ + r·c·v), c = 2ζ sqrt(m* kn).
    let mut damped = mat.clone();
    damped.tangential_damping_ratio = 0.5;
    let law = HookeCs::new(&[damped]);
    let mut h = Default::default();
    let k = kin(DVec3::X, 1.0e-4, DVec3::Y * v, DVec3::ZERO);
    let f = law.force(0, 0, &k, &mut h, dt);
    let c = 2.0 * -beta_from_restitution(0.5) * (M_EFF * mat.kn).sqrt();
    assert_rel(
        f.force.y,
        -(mat.kt * v * dt + 0.5 * c * v),
        1e-12,
        "damped Ft",
    );
}

#[test]
fn mindlin_sticking_stiffness() {
    let (young, poisson, e, delta) = (1.0e8, 0.3, 0.7, 1.0e-5);
    let law = HertzMindlin::new(&[hertz_material(young, poisson, 2500.0, e, 0.5)]);
    let (dt, v) = (1.0e-7, 1.0e-3);
    let mut h = Default::default();
    let k = kin(DVec3::X, delta, DVec3::Y * v, DVec3::ZERO);
    let f = law.force(0, 0, &k, &mut h, dt);
    let g = effective_shear(young, poisson, young, poisson);
    let kt = 8.0 * g * (R_EFF * delta).sqrt();
    let ct = -2.0 * SQRT_5_6 * beta_from_restitution(e) * (kt * M_EFF).sqrt();
    assert_rel(f.force.y, -(kt * v * dt + ct * v), 1e-12, "Mindlin Ft");
}

#[test]
fn history_stays_in_tangent_plane_and_rescales_consistently() {
    let mu = 0.3;
    let mut mat = linear_material(1.0e5, 0.6, mu);
    mat.tangential_damping_ratio = 0.5;
    let law = HookeCs::new(&[mat.clone()]);
    let mut h = Default::default();
    let dt = 1.0e-5;
    let mut slid = 0;
    for step in 0..500 {
        let a = 0.003 * step as f64;
        let n = DVec3::new(a.cos(), 0.0, a.sin());
        let v = DVec3::Y * 0.2 + DVec3::new(-a.sin(), 0.0, a.cos()) * 0.1;
        let k = kin(n, 2.0e-4, v, DVec3::ZERO);
        let f = law.force(0, 0, &k, &mut h, dt);
        let xi: DVec3 = h.tangential;
        assert!(
            xi.dot(n).abs() <= 1e-12 * xi.length(),
            "ξ left the tangent plane"
        );
        // After a rescale the stored spring plus dashpot reproduce the limited force.
        let ft = f.force - n * f.force.dot(n);
        if ft.length() >= mu * f.normal_magnitude * (1.0 - 1e-12) {
            let vs = k.slip_velocity();
            let c = 2.0 * -beta_from_restitution(0.6) * (M_EFF * mat.kn).sqrt();
            let again = -(xi * mat.kt + vs * (0.5 * c));
            assert_rel(again.length(), mu * f.normal_magnitude, 1e-9, "rescaled ξ");
            slid += 1;
        }
    }
    assert!(slid > 100, "sliding reached in only {slid} steps");
}

fn rolling_material(mu_r: f64) -> MaterialProps {
    MaterialProps {
        rolling_friction: mu_r,
        ..linear_material(1.0e5, 0.5, 0.5)
    }
}

#[test]
fn constant_torque_magnitude_and_direction() {
    let mu_r = 0.1;
    let law = HookeCdt::new(&[rolling_material(mu_r)]);
    let mut h = Default::default();
    // Approaching, so damping adds to |Fn|; twisting component (along n = x) is ignored.
    let k = kin(DVec3::X, 1.0e-4, DVec3::X * -0.1, DVec3::new(5.0, 3.0, 4.0));
    let f = law.force(0, 0, &k, &mut h, 1.0e-6);
    let c = 2.0 * -beta_from_restitution(0.5) * (M_EFF * 1.0e5).sqrt();
    let fn_total = 1.0e5 * 1.0e-4 + c * 0.1;
    assert_rel(f.normal_magnitude, fn_total, 1e-12, "|Fn| incl. damping");
    let m = mu_r * R_EFF * fn_total;
    assert_rel(f.rolling.length(), m, 1e-12, "|M| = μr R* |Fn|");
    let expect = DVec3::new(0.0, -0.6, -0.8) * m;
    assert!(
        (f.rolling - expect).length() <= 1e-12 * m,
        "{:?}",
        f.rolling
    );
    assert_eq!(f.lever, DVec3::ZERO);
    // Pure twisting and rest: no rolling torque.
    for w in [DVec3::new(7.0, 0.0, 0.0), DVec3::ZERO, DVec3::Y * 1e-13] {
        let k = kin(DVec3::X, 1.0e-4, DVec3::ZERO, w);
        assert_eq!(law.force(0, 0, &k, &mut h, 1.0e-6).rolling, DVec3::ZERO);
    }
}

#[test]
fn epsd_elastic_then_limited_then_unloads() {
    let mu_r = 0.2;
    let kn = 1.0e5;
    let law = HookeEpsd::new(&[rolling_material(mu_r)]);
    let mut h = <HookeEpsd as ContactLaw>::History::default();
    let (dt, w, delta) = (1.0e-5, 2.0, 1.0e-4);
    let kr = 2.25 * kn * mu_r * mu_r * R_EFF * R_EFF;
    let limit = mu_r * R_EFF * kn * delta;
    let k = kin(DVec3::X, delta, DVec3::ZERO, DVec3::Z * w);
    // Elastic: M = −kr ω dt per step.
    for step in 1..=10 {
        let f = law.force(0, 0, &k, &mut h, dt);
        assert_rel(
            f.rolling.z,
            -kr * w * dt * step as f64,
            1e-12,
            "elastic EPSD",
        );
    }
    // Plastic: limited to μr R* |Fn|.
    let mut last = DVec3::ZERO;
    for _ in 0..100_000 {
        last = law.force(0, 0, &k, &mut h, dt).rolling;
        assert!(
            last.length() <= limit * (1.0 + 1e-12),
            "EPSD torque above its limit"
        );
    }
    assert_rel(last.length(), limit, 1e-12, "fully mobilised");
    // Reversal unloads elastically from the limit.
    let back = kin(DVec3::X, delta, DVec3::ZERO, DVec3::Z * -w);
    let f = law.force(0, 0, &back, &mut h, dt);
    assert_rel(
        f.rolling.z,
        -limit + kr * w * dt,
        1e-12,
        "elastic unloading",
    );
}

#[test]
fn epsd_hertz_uses_secant_stiffness() {
    let (young, poisson, mu_r, delta) = (1.0e8, 0.3, 0.1, 1.0e-5);
    let mut mat = hertz_material(young, poisson, 2500.0, 1.0, 0.5);
    mat.rolling_friction = mu_r;
    let law = HertzEpsd::new(&[mat]);
    let mut h = Default::default();
    let (dt, w) = (1.0e-7, 1.0);
    let k = kin(DVec3::X, delta, DVec3::ZERO, DVec3::Y * w);
    let f = law.force(0, 0, &k, &mut h, dt);
    let e_star = young / (2.0 * (1.0 - poisson * poisson));
    let kn = 4.0 / 3.0 * e_star * (R_EFF * delta).sqrt();
    let kr = 2.25 * kn * mu_r * mu_r * R_EFF * R_EFF;
    assert_rel(f.rolling.y, -kr * w * dt, 1e-12, "Hertz EPSD kr");
    assert_rel(f.normal_magnitude, kn * delta, 1e-12, "Hertz Fn");
}

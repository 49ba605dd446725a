//! Cross-check of the Hooke + Cundall–Strack law against an independent re-derivation of
//! LAMMPS `pair gran/hooke/history` in its own variables (un-normalised `del`, `rsqinv`,
//! `ccel`, `gamman = c/m*`, `gammat = r·gamman`), over a random contact history that sticks,
//! slides, rolls and turns. The two differ only in rounding (LAMMPS never normalises n), so
//! forces, torques and the shear history must agree to 1e-12 relative at every step.

use glam::DVec3;

use super::linear_material;
use crate::physics::damping::LinearViscous;
use crate::physics::mixing::beta_from_restitution;
use crate::physics::normal::Hooke;
use crate::physics::rolling::NoRolling;
use crate::physics::tangential::CundallStrack;
use crate::physics::{Composed, ContactKinematics, ContactLaw};
use crate::rng::CounterRng;

type Law = Composed<Hooke, LinearViscous, CundallStrack, NoRolling>;

struct Body {
    x: DVec3,
    v: DVec3,
    w: DVec3,
    r: f64,
    m: f64,
}

struct Lammps {
    kn: f64,
    kt: f64,
    gamman: f64,
    gammat: f64,
    xmu: f64,
    dt: f64,
}

impl Lammps {
    /// Force on i and torque on i, LAMMPS formulas and order.
    fn pair(&self, i: &Body, j: &Body, shear: &mut DVec3) -> (DVec3, DVec3) {
        let del = i.x - j.x;
        let rsq = del.dot(del);
        let r = rsq.sqrt();
        let (rinv, rsqinv) = (1.0 / r, 1.0 / rsq);
        let vr = i.v - j.v;
        let vnnr = vr.dot(del);
        let vt = vr - del * (vnnr * rsqinv);
        let wr = (i.w * i.r + j.w * j.r) * rinv;
        let meff = i.m * j.m / (i.m + j.m);
        let damp = meff * self.gamman * vnnr * rsqinv;
        let ccel = self.kn * (i.r + j.r - r) * rinv - damp;
        let vtr = vt + del.cross(wr);
        *shear += vtr * self.dt;
        let shrmag = shear.length();
        let rsht = shear.dot(del) * rsqinv;
        *shear -= del * rsht;
        let mg = meff * self.gammat;
        let mut fs = -(*shear * self.kt + vtr * mg);
        let fsm = fs.length();
        let fnl = self.xmu * (ccel * r).abs();
        if fsm > fnl {
            if shrmag != 0.0 {
                *shear = (*shear + vtr * mg / self.kt) * (fnl / fsm) - vtr * mg / self.kt;
                fs *= fnl / fsm;
            } else {
                fs = DVec3::ZERO;
            }
        }
        let tor = del.cross(fs) * rinv;
        (del * ccel + fs, -tor * i.r)
    }
}

#[test]
fn hooke_history_matches_lammps_formulas() {
    let (kn, e, mu, ratio) = (2.0e5, 0.4, 0.35, 0.5);
    let mut mat = linear_material(kn, e, mu);
    mat.tangential_damping_ratio = ratio;
    let law = Law::new(&[mat.clone()]);
    let rng = CounterRng::new(7, 1);
    let mut i = Body {
        x: DVec3::new(0.0, 0.0, 0.0199),
        v: DVec3::ZERO,
        w: DVec3::ZERO,
        r: 0.011,
        m: 0.03,
    };
    let j = Body {
        x: DVec3::ZERO,
        v: DVec3::new(0.01, -0.02, 0.0),
        w: DVec3::new(0.0, 3.0, 1.0),
        r: 0.009,
        m: 0.02,
    };
    let meff = i.m * j.m / (i.m + j.m);
    let c = 2.0 * -beta_from_restitution(e) * (meff * kn).sqrt();
    let gamman = c / meff;
    let lmp = Lammps {
        kn,
        kt: mat.kt,
        gamman,
        gammat: ratio * gamman,
        xmu: mu,
        dt: 1.0e-5,
    };
    let (mut ours, mut theirs) = (<Law as ContactLaw>::History::default(), DVec3::ZERO);
    let (mut slid, mut touching) = (0, 0);
    for step in 0..3000u64 {
        // Random walk of i's velocity and spin keeps the contact alive and varied.
        let u = |k: u64| rng.f64_at(4 * step + k) - 0.5;
        i.v += DVec3::new(u(0), u(1), 0.3 * u(2)) * 0.02;
        i.w += DVec3::new(u(2), u(3), u(0)) * 5.0;
        i.x += i.v * lmp.dt;
        let del = i.x - j.x;
        if del.length() >= i.r + j.r {
            i.v = -i.v;
            continue;
        }
        touching += 1;
        let (f_ref, t_ref) = lmp.pair(&i, &j, &mut theirs);
        let distance = del.length();
        let k = ContactKinematics {
            n: del / distance,
            overlap: i.r + j.r - distance,
            distance,
            r_eff: i.r * j.r / (i.r + j.r),
            m_eff: meff,
            v_rel: i.v - j.v,
            w_lever: i.w * i.r + j.w * j.r,
            w_rel: i.w - j.w,
            wall: false,
        };
        let f = law.force(0, 0, &k, &mut ours, lmp.dt);
        let scale = f_ref.length();
        assert!(
            (f.force - f_ref).length() <= 1e-12 * scale,
            "step {step}: force"
        );
        let torque = -f.lever * i.r;
        assert!(
            (torque - t_ref).length() <= 1e-12 * scale * i.r,
            "step {step}: torque"
        );
        let hist: DVec3 = ours.tangential;
        assert!(
            (hist - theirs).length() <= 1e-12 * theirs.length().max(1e-30),
            "step {step}: ξ"
        );
        let ft = f.force - k.n * f.force.dot(k.n);
        if ft.length() >= mu * f.normal_magnitude * (1.0 - 1e-12) {
            slid += 1;
        }
    }
    assert!(touching > 1500, "contact too short-lived: {touching} steps");
    assert!(
        slid > 10 && slid + 10 < touching,
        "should both stick and slide: {slid}"
    );
}

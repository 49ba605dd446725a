//! Pair tables (symmetry, one-material values, Hertz moduli), time-step bounds on numbers
//! computed by hand (Python, 16 digits, in the comments), and the dispatch keyword table.

use super::{assert_rel, hertz_material, linear_material};
use crate::physics::damping::{HertzViscous, LinearViscous};
use crate::physics::normal::{Hertz, Hooke};
use crate::physics::rolling::{ConstantTorque, Epsd};
use crate::physics::tangential::{CundallStrack, Mindlin};
use crate::physics::{
    critical_time_step, describe, dispatch, CohesionModel, ContactKinematics, ContactLaw,
    LawVisitor, MaterialProps, ModelSpec, NormalModel, PairTable, ParticleExtent, RollingModel,
    TangentialModel,
};

fn three_materials() -> Vec<MaterialProps> {
    let mut a = hertz_material(1.0e9, 0.25, 2500.0, 0.9, 0.5);
    a.kn = 1.0e5;
    a.kt = 3.0e4;
    a.rolling_friction = 0.1;
    let mut b = hertz_material(2.0e9, 0.4, 3000.0, 0.5, 0.3);
    b.kn = 3.0e5;
    b.kt = 7.0e4;
    b.rolling_friction = 0.3;
    b.tangential_damping_ratio = 0.2;
    let mut c = hertz_material(f64::INFINITY, 0.3, 7800.0, 0.7, 0.1);
    c.kn = 1.0e7;
    vec![a, b, c]
}

#[test]
fn pair_table_symmetric_and_mixed() {
    let m = three_materials();
    let lin = PairTable::<Hooke, LinearViscous, CundallStrack, Epsd>::new(&m);
    let hz = PairTable::<Hertz, HertzViscous, Mindlin, ConstantTorque>::new(&m);
    assert_eq!(lin.materials(), 3);
    for a in 0..3u16 {
        for b in 0..3u16 {
            assert_eq!(lin.get(a, b), lin.get(b, a), "linear table ({a},{b})");
            assert_eq!(hz.get(a, b), hz.get(b, a), "hertz table ({a},{b})");
        }
    }
    // One material keeps its own values exactly.
    assert_eq!(lin.get(1, 1).normal.kn, 3.0e5);
    assert_eq!(lin.get(1, 1).tangential.kt, 7.0e4);
    assert_eq!(lin.get(1, 1).damping.restitution, 0.5);
    // Harmonic mean of kn: 2·1e5·3e5/4e5 = 1.5e5; kt: 2·3e4·7e4/1e5 = 4.2e4.
    assert_rel(lin.get(0, 1).normal.kn, 1.5e5, 1e-15, "kn mix");
    assert_rel(lin.get(0, 1).tangential.kt, 4.2e4, 1e-15, "kt mix");
    // Arithmetic means of e, μ, μr, damping ratio.
    assert_rel(lin.get(0, 1).damping.restitution, 0.7, 1e-15, "e mix");
    assert_rel(lin.get(0, 1).tangential.mu, 0.4, 1e-15, "μ mix");
    assert_rel(lin.get(0, 1).rolling.mu_r, 0.2, 1e-15, "μr mix");
    assert_rel(
        lin.get(0, 1).tangential.damping_ratio,
        0.35,
        1e-15,
        "ratio mix",
    );
    // E* = 1/(0.9375e-9 + 0.84/2e9) = 736648250.4604052 Pa;
    // G* = 1/(2·1.75·1.25/1e9 + 2·1.6·1.4/2e9) = 151171579.74300832 Pa.
    assert_rel(
        hz.get(0, 1).normal.e_star,
        736_648_250.460_405_2,
        1e-14,
        "E*",
    );
    assert_rel(
        hz.get(0, 1).tangential.g_star,
        151_171_579.743_008_3,
        1e-14,
        "G*",
    );
    // Rigid third material: E* = E_a/(1 − ν_a²).
    assert_rel(
        hz.get(0, 2).normal.e_star,
        1.0e9 / 0.9375,
        1e-15,
        "rigid E*",
    );
}

fn spec(n: NormalModel, t: TangentialModel, r: RollingModel) -> ModelSpec {
    ModelSpec {
        normal: n,
        tangential: t,
        rolling: r,
        cohesion: CohesionModel::None,
    }
}

const SMALL: ParticleExtent = ParticleExtent {
    min_radius: 0.005,
    min_mass: 0.01,
};

#[test]
fn hooke_critical_step_by_hand() {
    let m = [linear_material(1.0e5, 0.5, 0.5)];
    // m* = 0.005, ω0 = sqrt(2e7), ζ = 0.2154537619662468:
    // (2/ω0)(sqrt(1+ζ²) − ζ) = 3.611219015849748e-4 s.
    let s = critical_time_step(
        &spec(
            NormalModel::Hooke,
            TangentialModel::None,
            RollingModel::None,
        ),
        &m,
        &[Some(SMALL)],
    );
    assert_rel(s.dt, 3.611_219_015_849_748e-4, 1e-12, "hooke normal");
    assert!(s.reason.contains("hooke normal") && s.reason.contains("particle–particle"));
    // Tangential, kt = 2/7 kn: ωt = ω0, ζt = 3.5·0.5·ζ = 0.3770440834409319 → 3.0932683223363104e-4 s.
    let s = critical_time_step(
        &spec(
            NormalModel::Hooke,
            TangentialModel::History,
            RollingModel::None,
        ),
        &m,
        &[Some(SMALL)],
    );
    assert_rel(s.dt, 3.093_268_322_336_310_4e-4, 1e-12, "cundall-strack");
    assert!(s.reason.contains("cundall-strack"), "{}", s.reason);
    // EPSD, μr = 1, against a wall of the same material: kr = 2.25·1e5·0.005² = 5.625 N·m,
    // I = 0.4·0.01·0.005² = 1e-7 kg·m², dt = 2/sqrt(kr/I) = 2.666666666666667e-4 s.
    let mut rough = m[0].clone();
    rough.rolling_friction = 1.0;
    let s = critical_time_step(
        &spec(
            NormalModel::Hooke,
            TangentialModel::None,
            RollingModel::ElasticPlastic,
        ),
        &[rough],
        &[Some(SMALL)],
    );
    assert_rel(s.dt, 2.666_666_666_666_667e-4, 1e-12, "epsd");
    assert!(
        s.reason.contains("epsd") && s.reason.contains("particle–wall"),
        "{}",
        s.reason
    );
    // No particles, no bound.
    let s = critical_time_step(
        &spec(
            NormalModel::Hooke,
            TangentialModel::None,
            RollingModel::None,
        ),
        &m,
        &[None],
    );
    assert_eq!(s.dt, f64::INFINITY);
}

#[test]
fn hertz_rayleigh_step_by_hand() {
    let a = hertz_material(1.0e7, 0.3, 2500.0, 0.5, 0.5);
    let b = hertz_material(2.0e7, 0.25, 3000.0, 0.5, 0.5);
    let sp = spec(
        NormalModel::Hertz,
        TangentialModel::History,
        RollingModel::None,
    );
    // G = 1e7/2.6; π·0.01·sqrt(2500/G)/(0.1631·0.3 + 0.8766) = 8.653983255223544e-4 s.
    let big = ParticleExtent {
        min_radius: 0.01,
        min_mass: 0.01,
    };
    let s = critical_time_step(&sp, std::slice::from_ref(&a), &[Some(big)]);
    assert_rel(s.dt, 8.653_983_255_223_544e-4, 1e-12, "rayleigh a");
    assert!(s.describe().contains("Rayleigh"), "{}", s.describe());
    // Material b at R = 4 mm: G = 2e7/2.5; 2.652641728392606e-4 s binds.
    let small_b = ParticleExtent {
        min_radius: 0.004,
        min_mass: 0.001,
    };
    let s = critical_time_step(&sp, &[a, b], &[Some(big), Some(small_b)]);
    assert_rel(s.dt, 2.652_641_728_392_606e-4, 1e-12, "rayleigh b");
    assert!(s.reason.contains("material 1"), "{}", s.reason);
}

struct Check {
    spec: ModelSpec,
}

impl LawVisitor for Check {
    type Output = String;
    fn visit<L: ContactLaw>(self, law: L) -> String {
        let t = self.spec.tangential == TangentialModel::History;
        let r = self.spec.rolling != RollingModel::None;
        let h = t || self.spec.rolling == RollingModel::ElasticPlastic;
        assert_eq!(L::ROTATES, t || r, "{}", law.describe());
        assert_eq!(L::ROLLS, r, "{}", law.describe());
        assert_eq!(L::HAS_HISTORY, h, "{}", law.describe());
        assert_eq!(
            std::mem::size_of::<L::History>() == 0,
            !h,
            "{}",
            law.describe()
        );
        let k = ContactKinematics {
            n: glam::DVec3::Z,
            overlap: 1.0e-4,
            distance: 0.0199,
            r_eff: 0.005,
            m_eff: 0.01,
            v_rel: glam::DVec3::ZERO,
            w_lever: glam::DVec3::ZERO,
            w_rel: glam::DVec3::ZERO,
            wall: false,
        };
        let f = law.force(0, 0, &k, &mut L::History::default(), 1.0e-6);
        let expect = match self.spec.normal {
            NormalModel::Hooke => 1.0e5 * 1.0e-4,
            NormalModel::Hertz => {
                let e_star = 1.0e7 / (2.0 * (1.0 - 0.09));
                4.0 / 3.0 * e_star * (0.005f64 * 1.0e-4).sqrt() * 1.0e-4
            }
        };
        assert_rel(f.force.z, expect, 1e-12, &law.describe());
        law.describe()
    }
}

#[test]
fn dispatch_covers_every_combination() {
    let mut mat = linear_material(1.0e5, 0.5, 0.5);
    mat.young = 1.0e7;
    mat.poisson = 0.3;
    let mut names = std::collections::BTreeSet::new();
    for n in [NormalModel::Hooke, NormalModel::Hertz] {
        for t in [TangentialModel::None, TangentialModel::History] {
            for r in [
                RollingModel::None,
                RollingModel::ConstantTorque,
                RollingModel::ElasticPlastic,
            ] {
                let sp = spec(n, t, r);
                let name = dispatch(&sp, std::slice::from_ref(&mat), Check { spec: sp });
                assert_eq!(name, describe(&sp));
                names.insert(name);
            }
        }
    }
    assert_eq!(names.len(), 12);
    assert!(names.contains("hertz + hertz-viscous + mindlin + epsd"));
    assert!(names.contains("hooke + viscous + none + none"));
}

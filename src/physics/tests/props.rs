//! Property test: for random valid materials, random kinematics (including δ = 0 and
//! ω_rel = 0) and random step sequences, every one of the 18 dispatched laws returns a finite
//! force, lever and rolling torque, never panics, and respects its Coulomb and rolling
//! limits (relative slack 1e-9, plus 1e-12 |F| for the round-off of
//! extracting Ft from the total force).

use glam::DVec3;
use proptest::prelude::*;

use crate::physics::{
    dispatch, CohesionModel, ContactKinematics, ContactLaw, LawVisitor, MaterialProps, ModelSpec,
    NormalModel, RollingModel, TangentialModel,
};

fn material() -> impl Strategy<Value = MaterialProps> {
    (
        (1.0e5f64..1.0e12, -0.9f64..0.49, 0.01f64..=1.0, 0.0f64..2.0),
        (0.0f64..1.0, 1.0f64..1.0e9, 1.0f64..1.0e9, 0.0f64..=1.0),
        any::<bool>(),
        prop_oneof![Just(0.0), 0.0f64..1.0e6],
    )
        .prop_map(
            |((young, poisson, e, mu), (mu_r, kn, kt, ratio), rigid, cohesion)| MaterialProps {
                density: 2500.0,
                young: if rigid { f64::INFINITY } else { young },
                poisson,
                restitution: e,
                friction: mu,
                rolling_friction: mu_r,
                kn,
                kt,
                tangential_damping_ratio: ratio,
                cohesion_energy_density: cohesion,
            },
        )
}

fn vector(scale: f64) -> impl Strategy<Value = DVec3> {
    (-scale..scale, -scale..scale, -scale..scale).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn kinematics() -> impl Strategy<Value = ContactKinematics> {
    (
        vector(1.0),
        (1.0e-5f64..1.0, 0.0f64..0.2, 1.0e-9f64..1.0e3),
        vector(100.0),
        vector(100.0),
        prop_oneof![Just(DVec3::ZERO), vector(1000.0)],
        any::<bool>(),
    )
        .prop_map(|(n, (r_eff, frac, m_eff), v_rel, w_lever, w_rel, wall)| {
            let n = if n.length() > 1e-3 {
                n.normalize()
            } else {
                DVec3::Z
            };
            let overlap = frac * r_eff;
            ContactKinematics {
                n,
                overlap,
                distance: if wall {
                    r_eff - overlap
                } else {
                    4.0 * r_eff - overlap
                },
                r_eff,
                m_eff,
                v_rel,
                w_lever,
                w_rel,
                wall,
            }
        })
}

struct Run {
    steps: Vec<(u16, u16, ContactKinematics)>,
    dt: f64,
    materials: Vec<MaterialProps>,
}

impl LawVisitor for Run {
    type Output = Result<(), String>;
    fn visit<L: ContactLaw>(self, law: L) -> Result<(), String> {
        let mut h = L::History::default();
        for (mi, mj, k) in &self.steps {
            let f = law.force(*mi, *mj, k, &mut h, self.dt);
            let finite = f.force.is_finite()
                && f.lever.is_finite()
                && f.rolling.is_finite()
                && f.normal_magnitude.is_finite();
            if !finite {
                return Err(format!("{}: non-finite {f:?} for {k:?}", law.describe()));
            }
            let (a, b) = (&self.materials[*mi as usize], &self.materials[*mj as usize]);
            let ft = f.force - k.n * f.force.dot(k.n);
            let mu = if a.friction == b.friction {
                a.friction
            } else {
                0.5 * (a.friction + b.friction)
            };
            // Extracting Ft from the total force leaves round-off of the size of |F|·ε.
            let slack = 1e-12 * f.force.length();
            if ft.length() > mu * f.normal_magnitude * (1.0 + 1e-9) + slack {
                return Err(format!("{}: |Ft| {} > μ|Fn|", law.describe(), ft.length()));
            }
            let mu_r = 0.5 * (a.rolling_friction + b.rolling_friction);
            let limit = mu_r * k.r_eff * f.normal_magnitude;
            if f.rolling.length() > limit * (1.0 + 1e-9) + 1e-300 {
                return Err(format!(
                    "{}: rolling {} > {limit}",
                    law.describe(),
                    f.rolling.length()
                ));
            }
        }
        Ok(())
    }
}

proptest! {
    // No regression file: the test must not write outside the source tree it owns.
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn laws_are_finite_and_limited(
        materials in proptest::collection::vec(material(), 1..4),
        steps in proptest::collection::vec((any::<u16>(), any::<u16>(), kinematics()), 1..24),
        dt in 1.0e-9f64..1.0e-3,
        which in 0usize..18,
    ) {
        // A rigid (E = ∞) material may only be a wall's: `i` is never rigid, and material 0
        // never is, so every pair has a finite E*.
        let mut materials = materials;
        materials[0].young = materials[0].young.min(1.0e12);
        let n = materials.len() as u16;
        let rigid = |m: u16| materials[m as usize].young.is_infinite();
        let steps = steps
            .into_iter()
            .map(|(a, b, k)| {
                let a = if rigid(a % n) { 0 } else { a % n };
                (a, b % n, k)
            })
            .collect();
        // 0..12: every normal, tangential and rolling model, dry; 12..18: hertz with cohesion.
        let (normal, cohesion, which) = if which < 12 {
            ([NormalModel::Hooke, NormalModel::Hertz][which % 2], CohesionModel::None, which)
        } else {
            (NormalModel::Hertz, CohesionModel::Sjkr, 2 * (which - 12))
        };
        let spec = ModelSpec {
            normal,
            tangential: [TangentialModel::None, TangentialModel::History][(which / 2) % 2],
            rolling: [
                RollingModel::None,
                RollingModel::ConstantTorque,
                RollingModel::ElasticPlastic,
            ][which / 4],
            cohesion,
        };
        let run = Run { steps, dt, materials: materials.clone() };
        let out = dispatch(&spec, &materials, run);
        prop_assert!(out.is_ok(), "{}", out.unwrap_err());
    }
}

//! The physics of the adaptive time step: how stiff a scene's contacts can get in a given
//! state, hence the largest step that stays stable there.
//!
//! A linear spring has one stable step whatever happens; a Hertz contact stiffens as it
//! closes (Sn = 2 E* sqrt(R* δ)), so the stable step depends on how deep contacts go,
//! which depends on how fast particles meet. [`StepModel`] keeps, for the smallest particles
//! of every material configuration (the same ones the critical step covers), the normal
//! oscillation mode of a contact as plain data, so a block can evaluate
//! [`StepModel::stable_step`] without knowing the law's types.
//!
//! For a state (largest impact speed v, deepest overlap δ₀): the deepest overlap an impact
//! at v reaches, from ½ m* v² = ∫₀^δ F, is δ = ((q+1) m* v²/(2c))^{1/(q+1)} for F = c δ^q
//! (with a cohesion's attraction a δ, its work a δ²/2 joins the kinetic energy);
//! the tangent stiffness k = c q δ^(q−1) at max(δ, δ₀) gives ω = sqrt(k/m*) and the damped
//! velocity-Verlet limit (2/ω)(sqrt(1+ζ²) − ζ). The tangential and rolling sub-models keep
//! the bounds of the critical step: constant for the linear springs (Cundall–Strack, EPSD);
//! none for the Mindlin spring, as for the fixed step — its stiffness is 0.82 of the normal
//! one at the same overlap, but it is capped by Coulomb friction, and the stability search
//! on the test pour (Hertz–Mindlin, E = 5 MPa, impacts at 0.1–0.3 m/s) finds divergence at
//! 5.7e-5 s where this normal mode predicts 5.8–7.2e-5 s and a Mindlin mode would predict
//! 3.4–4.2e-5 s.

use serde::{Deserialize, Serialize};

use super::dispatch::{visit_sub_models, SubModelVisitor};
use super::spec::{MaterialProps, ModelSpec};
use super::submodel::{Cohesion, Damping, Normal, PowerLaw, Rolling, Tangential};
use super::table::PairTable;
use super::timestep::{damped_verlet_bound, for_each_config, ParticleExtent};

/// One way a contact of the smallest particles of one material configuration oscillates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactMode {
    /// Effective mass m* (kg).
    pub m_eff: f64,
    /// Damping ratio ζ of the mode.
    pub zeta: f64,
    /// The normal elastic force law F(δ) (N): how deep an impact goes.
    pub force: PowerLaw,
    /// A cohesion's attraction per unit overlap (N/m; 0 dry), whose work deepens impacts.
    pub attraction: f64,
}

impl ContactMode {
    /// Overlap (m) a head-on impact at relative speed `v` (m/s) reaches, undamped: where
    /// the spring's work c δ^(q+1)/(q+1) equals ½ m* v² plus the attraction's a δ²/2
    /// (with cohesion even a contact closing from rest goes that deep).
    pub fn impact_overlap(&self, v: f64) -> f64 {
        let q = self.force.exponent;
        let c = self.force.coefficient;
        let a = self.attraction;
        if c <= 0.0 {
            return 0.0;
        }
        let kinetic = 0.5 * self.m_eff * v * v;
        // A linear spring never carries an attraction (the scene refuses cohesion there).
        if a <= 0.0 || q <= 1.0 {
            if v <= 0.0 {
                return 0.0;
            }
            return ((q + 1.0) * self.m_eff * v * v / (2.0 * c)).powf(1.0 / (q + 1.0));
        }
        // Spring work less attraction work less the kinetic energy: negative up to the
        // root, then growing (q + 1 > 2); bracket it by doubling, then bisect.
        let excess = |d: f64| c * d.powf(q + 1.0) / (q + 1.0) - 0.5 * a * d * d - kinetic;
        let mut hi = ((q + 1.0) * a / (2.0 * c))
            .powf(1.0 / (q - 1.0))
            .max(1e-300);
        if kinetic > 0.0 {
            hi = hi.max(((q + 1.0) * kinetic / c).powf(1.0 / (q + 1.0)));
        }
        while excess(hi) < 0.0 {
            hi *= 2.0;
        }
        let mut lo = 0.0;
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if excess(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }

    /// The stable step (s) of this mode at overlap `delta` (m); infinite without stiffness.
    pub fn stable_step(&self, delta: f64) -> f64 {
        let k = self.force.derivative().at(delta);
        if k <= 0.0 || self.m_eff <= 0.0 {
            return f64::INFINITY;
        }
        damped_verlet_bound((k / self.m_eff).sqrt(), self.zeta)
    }
}

/// A scene's contact modes, for the adaptive time step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepModel {
    /// State-dependent modes.
    pub modes: Vec<ContactMode>,
    /// The smallest bound (s) of the tangential and rolling sub-models (state-independent);
    /// infinite if none.
    pub fixed_bound: f64,
}

impl StepModel {
    /// The modes of the law `spec` selects, for `materials` whose smallest particles are
    /// `extents` (see [`crate::physics::critical_time_step`]).
    pub fn new(
        spec: &ModelSpec,
        materials: &[MaterialProps],
        extents: &[Option<ParticleExtent>],
    ) -> StepModel {
        struct Build<'a> {
            materials: &'a [MaterialProps],
            extents: &'a [Option<ParticleExtent>],
        }
        impl SubModelVisitor for Build<'_> {
            type Output = StepModel;
            fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(
                self,
            ) -> StepModel {
                let table = PairTable::<N, D, T, R, C>::new(self.materials);
                let mut model = StepModel {
                    modes: Vec::new(),
                    fixed_bound: f64::INFINITY,
                };
                for_each_config(self.materials, self.extents, |a, b, pair, _| {
                    let pc = table.get(a as u16, b as u16);
                    let zeta = D::damping_ratio(&pc.damping);
                    model.modes.push(ContactMode {
                        m_eff: pair.m_eff,
                        zeta,
                        force: N::force_law(&pc.normal, pair.r_eff),
                        attraction: C::attraction_per_overlap(&pc.cohesion, pair.r_eff),
                    });
                    let pair = super::timestep::PairBound {
                        zeta,
                        kn_linear: N::linear_stiffness(&pc.normal),
                        ..*pair
                    };
                    let bounds = [
                        T::time_step_bound(&pc.tangential, &pair),
                        R::time_step_bound(&pc.rolling, &pair),
                    ];
                    for b in bounds.into_iter().flatten() {
                        model.fixed_bound = model.fixed_bound.min(b.dt);
                    }
                });
                model
            }
        }
        visit_sub_models(spec, Build { materials, extents })
    }

    /// The largest stable step (s) when particles meet at relative speeds up to `v_rel`
    /// (m/s) and overlaps already reach `overlap` (m): the smallest bound over modes (at
    /// the deeper of the impact overlap and `overlap`) and fixed bounds.
    pub fn stable_step(&self, v_rel: f64, overlap: f64) -> f64 {
        self.modes.iter().fold(self.fixed_bound, |best, m| {
            let delta = m.impact_overlap(v_rel).max(overlap);
            best.min(m.stable_step(delta))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::spec::{CohesionModel, NormalModel, RollingModel, TangentialModel};
    use crate::sim::plan::sphere_mass;

    fn glass() -> MaterialProps {
        MaterialProps {
            density: 2500.0,
            young: 1e8,
            poisson: 0.3,
            restitution: 1.0,
            friction: 0.0,
            kn: 1e3,
            ..MaterialProps::default()
        }
    }

    fn model(normal: NormalModel) -> StepModel {
        let spec = ModelSpec {
            normal,
            tangential: TangentialModel::None,
            rolling: RollingModel::None,
            cohesion: CohesionModel::None,
        };
        let r = 1e-3;
        let m = sphere_mass(r, 2500.0);
        StepModel::new(
            &spec,
            &[glass()],
            &[Some(ParticleExtent {
                min_radius: r,
                min_mass: m,
            })],
        )
    }

    #[test]
    fn linear_springs_have_one_step_whatever_the_state() {
        let m = model(NormalModel::Hooke);
        let a = m.stable_step(0.0, 0.0);
        let b = m.stable_step(5.0, 1e-4);
        assert_eq!(a, b);
        // Particle–wall: 2 sqrt(m/k) undamped (restitution 1).
        let mass = sphere_mass(1e-3, 2500.0);
        let want = 2.0 * (mass / 1e3).sqrt() / 2f64.sqrt();
        // The particle–particle mode (m* = m/2) is the tighter one.
        assert!((a - want).abs() < 1e-12 * want, "{a} vs {want}");
    }

    #[test]
    fn hertz_impact_depth_and_step_match_the_analytic_impact() {
        let m = model(NormalModel::Hertz);
        let pp = m.modes[1];
        let v = 1.0;
        // Hertz impact: δmax = (15 m* v² / (16 E* sqrt(R*)))^(2/5).
        let e_star = 1e8 / (2.0 * (1.0 - 0.09));
        let r_eff: f64 = 0.5e-3;
        let want = (15.0 * pp.m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
        let got = pp.impact_overlap(v);
        assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
        // The step shrinks as the impact speed grows (stiffer at depth), as v^(-1/5).
        let slow = m.stable_step(0.1, 0.0);
        let fast = m.stable_step(10.0, 0.0);
        let ratio = slow / fast;
        assert!((ratio - 100f64.powf(0.2)).abs() < 1e-6, "{ratio}");
        // No contact, no motion: nothing bounds the step.
        assert!(m.stable_step(0.0, 0.0).is_infinite());
    }

    #[test]
    fn a_cohesive_impact_goes_deeper_by_the_attractions_work() {
        let mut wet = glass();
        wet.cohesion_energy_density = 2e5;
        let spec = ModelSpec {
            normal: NormalModel::Hertz,
            tangential: TangentialModel::None,
            rolling: RollingModel::None,
            cohesion: CohesionModel::Sjkr,
        };
        let r = 1e-3;
        let extent = ParticleExtent {
            min_radius: r,
            min_mass: sphere_mass(r, 2500.0),
        };
        let m = StepModel::new(&spec, &[wet], &[Some(extent)]);
        let pp = m.modes[1];
        let (c, a) = (pp.force.coefficient, pp.attraction);
        assert!((a - 2.0 * std::f64::consts::PI * 2e5 * 0.5e-3).abs() < 1e-9 * a);
        // From rest the contact snaps shut to (5/4)² of its rest overlap (a/c)².
        let rest = (a / c) * (a / c);
        let snap = pp.impact_overlap(0.0);
        assert!(
            (snap / (1.5625 * rest) - 1.0).abs() < 1e-12,
            "{snap} vs {rest}"
        );
        // At speed: the spring's work is the kinetic energy plus the attraction's.
        for v in [0.01, 0.3, 3.0] {
            let d = pp.impact_overlap(v);
            let work = c * d.powf(2.5) / 2.5;
            let wanted = 0.5 * pp.m_eff * v * v + 0.5 * a * d * d;
            assert!(
                (work / wanted - 1.0).abs() < 1e-12,
                "v {v}: {work} vs {wanted}"
            );
            assert!(d > model(NormalModel::Hertz).modes[1].impact_overlap(v));
        }
        // Resting contacts now bound the step.
        assert!(m.stable_step(0.0, 0.0).is_finite());
    }
}

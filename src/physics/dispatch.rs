//! From the scene's [`ModelSpec`] to a monomorphised law: the one keyword table.
//!
//! [`dispatch`] is called once per run (or per step, it is cheap); it matches the spec once
//! and calls the visitor with the concrete [`Composed`] type, so the force kernel the
//! visitor instantiates contains no branch on the model. The supported combinations are
//! normal {hooke, hertz} × tangential {none, history} × rolling {none, constant, epsd},
//! and with hertz cohesion {none, sjkr} (a scene refuses cohesion with hooke, see
//! [`super::cohesion`]):
//!
//! | spec                | normal  | damping         | tangential (history) |
//! |---------------------|---------|-----------------|----------------------|
//! | `NormalModel::Hooke`| `Hooke` | `LinearViscous` | `CundallStrack`      |
//! | `NormalModel::Hertz`| `Hertz` | `HertzViscous`  | `Mindlin`            |
//!
//! `TangentialModel::None` → `NoTangential`; `RollingModel::{None, ConstantTorque,
//! ElasticPlastic}` → `NoRolling`, `ConstantTorque`, `Epsd`; `CohesionModel::{None, Sjkr}`
//! → `NoCohesion`, `Sjkr`.

use super::cohesion::{NoCohesion, Sjkr};
use super::composed::Composed;
use super::damping::{HertzViscous, LinearViscous};
use super::law::ContactLaw;
use super::normal::{Hertz, Hooke};
use super::rolling::{ConstantTorque, Epsd, NoRolling};
use super::spec::{
    CohesionModel, MaterialProps, ModelSpec, NormalModel, RollingModel, TangentialModel,
};
use super::submodel::{Cohesion, Damping, Normal, Rolling, Tangential};
use super::tangential::{CundallStrack, Mindlin, NoTangential};

/// Receives the monomorphised law chosen by [`dispatch`].
pub trait LawVisitor {
    /// What the visit returns (e.g. the result of a run).
    type Output;
    /// Called once with the concrete law.
    fn visit<L: ContactLaw>(self, law: L) -> Self::Output;
}

/// Receives the five sub-model types chosen by a [`ModelSpec`], without building a law
/// (used by [`dispatch`], [`describe`] and the time-step bound).
pub trait SubModelVisitor {
    /// What the visit returns.
    type Output;
    /// Called once with the concrete sub-model types.
    fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(self) -> Self::Output;
}

/// Builds the law selected by `spec` (coefficient table from `materials`, particle and wall
/// materials in scene order) and hands it to `visitor`.
pub fn dispatch<V: LawVisitor>(
    spec: &ModelSpec,
    materials: &[MaterialProps],
    visitor: V,
) -> V::Output {
    struct Build<'a, V> {
        materials: &'a [MaterialProps],
        visitor: V,
    }
    impl<V: LawVisitor> SubModelVisitor for Build<'_, V> {
        type Output = V::Output;
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(self) -> V::Output {
            self.visitor
                .visit(Composed::<N, D, T, R, C>::new(self.materials))
        }
    }
    visit_sub_models(spec, Build { materials, visitor })
}

/// Calls `visitor` with the sub-model types selected by `spec` (the keyword table).
///
/// Panics on hooke with cohesion, which the scene refuses (a linear spring has no rest
/// point under the attraction).
pub fn visit_sub_models<V: SubModelVisitor>(spec: &ModelSpec, visitor: V) -> V::Output {
    match (spec.normal, spec.cohesion) {
        (NormalModel::Hooke, CohesionModel::None) => {
            with_tangential::<Hooke, LinearViscous, CundallStrack, NoCohesion, V>(spec, visitor)
        }
        (NormalModel::Hooke, CohesionModel::Sjkr) => {
            panic!("cohesion needs the hertz normal model (the scene refuses it with hooke)")
        }
        (NormalModel::Hertz, CohesionModel::None) => {
            with_tangential::<Hertz, HertzViscous, Mindlin, NoCohesion, V>(spec, visitor)
        }
        (NormalModel::Hertz, CohesionModel::Sjkr) => {
            with_tangential::<Hertz, HertzViscous, Mindlin, Sjkr, V>(spec, visitor)
        }
    }
}

fn with_tangential<N: Normal, D: Damping, TH: Tangential, C: Cohesion, V: SubModelVisitor>(
    spec: &ModelSpec,
    visitor: V,
) -> V::Output {
    match spec.tangential {
        TangentialModel::None => with_rolling::<N, D, NoTangential, C, V>(spec, visitor),
        TangentialModel::History => with_rolling::<N, D, TH, C, V>(spec, visitor),
    }
}

fn with_rolling<N: Normal, D: Damping, T: Tangential, C: Cohesion, V: SubModelVisitor>(
    spec: &ModelSpec,
    visitor: V,
) -> V::Output {
    match spec.rolling {
        RollingModel::None => visitor.visit::<N, D, T, NoRolling, C>(),
        RollingModel::ConstantTorque => visitor.visit::<N, D, T, ConstantTorque, C>(),
        RollingModel::ElasticPlastic => visitor.visit::<N, D, T, Epsd, C>(),
    }
}

/// The name of the law `spec` selects, e.g. `hertz + hertz-viscous + mindlin + epsd`
/// (the same string as the law's [`ContactLaw::describe`]).
pub fn describe(spec: &ModelSpec) -> String {
    struct Name;
    impl SubModelVisitor for Name {
        type Output = String;
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(self) -> String {
            Composed::<N, D, T, R, C>::name()
        }
    }
    visit_sub_models(spec, Name)
}

/// Which costly terms a composed law includes (see [`terms`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LawTerms {
    /// Tangential spring with per-contact history.
    pub history: bool,
    /// Angular velocities are integrated (something exerts torques).
    pub rotation: bool,
    /// Rolling resistance torque.
    pub rolling: bool,
    /// Cohesion's attraction.
    pub cohesion: bool,
}

/// The terms of the law `spec` selects, from the law's own constants.
pub fn terms(spec: &ModelSpec) -> LawTerms {
    struct Terms;
    impl SubModelVisitor for Terms {
        type Output = LawTerms;
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(self) -> LawTerms {
            LawTerms {
                history: <Composed<N, D, T, R, C> as ContactLaw>::HAS_HISTORY,
                rotation: <Composed<N, D, T, R, C> as ContactLaw>::ROTATES,
                rolling: <Composed<N, D, T, R, C> as ContactLaw>::ROLLS,
                cohesion: C::PRESENT,
            }
        }
    }
    visit_sub_models(spec, Terms)
}

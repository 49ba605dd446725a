//! From the scene's [`ModelSpec`] to a monomorphised law: the one keyword table.
//!
//! [`dispatch`] is called once per run (or per step, it is cheap); it matches the spec once
//! and calls the visitor with the concrete [`Composed`] type, so the force kernel the
//! visitor instantiates contains no branch on the model. The supported combinations are
//! normal {hooke, hertz} × tangential {none, history} × rolling {none, constant, epsd}:
//!
//! | spec                | normal  | damping         | tangential (history) |
//! |---------------------|---------|-----------------|----------------------|
//! | `NormalModel::Hooke`| `Hooke` | `LinearViscous` | `CundallStrack`      |
//! | `NormalModel::Hertz`| `Hertz` | `HertzViscous`  | `Mindlin`            |
//!
//! `TangentialModel::None` → `NoTangential`; `RollingModel::{None, ConstantTorque,
//! ElasticPlastic}` → `NoRolling`, `ConstantTorque`, `Epsd`.

use super::composed::Composed;
use super::damping::{HertzViscous, LinearViscous};
use super::law::ContactLaw;
use super::normal::{Hertz, Hooke};
use super::rolling::{ConstantTorque, Epsd, NoRolling};
use super::spec::{MaterialProps, ModelSpec, NormalModel, RollingModel, TangentialModel};
use super::submodel::{Damping, Normal, Rolling, Tangential};
use super::tangential::{CundallStrack, Mindlin, NoTangential};

/// Receives the monomorphised law chosen by [`dispatch`].
pub trait LawVisitor {
    /// What the visit returns (e.g. the result of a run).
    type Output;
    /// Called once with the concrete law.
    fn visit<L: ContactLaw>(self, law: L) -> Self::Output;
}

/// Receives the four sub-model types chosen by a [`ModelSpec`], without building a law
/// (used by [`dispatch`], [`describe`] and the time-step bound).
pub trait SubModelVisitor {
    /// What the visit returns.
    type Output;
    /// Called once with the concrete sub-model types.
    fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling>(self) -> Self::Output;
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
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling>(self) -> V::Output {
            self.visitor
                .visit(Composed::<N, D, T, R>::new(self.materials))
        }
    }
    visit_sub_models(spec, Build { materials, visitor })
}

/// Calls `visitor` with the sub-model types selected by `spec` (the keyword table).
pub fn visit_sub_models<V: SubModelVisitor>(spec: &ModelSpec, visitor: V) -> V::Output {
    match spec.normal {
        NormalModel::Hooke => {
            with_tangential::<Hooke, LinearViscous, CundallStrack, V>(spec, visitor)
        }
        NormalModel::Hertz => with_tangential::<Hertz, HertzViscous, Mindlin, V>(spec, visitor),
    }
}

fn with_tangential<N: Normal, D: Damping, TH: Tangential, V: SubModelVisitor>(
    spec: &ModelSpec,
    visitor: V,
) -> V::Output {
    match spec.tangential {
        TangentialModel::None => with_rolling::<N, D, NoTangential, V>(spec, visitor),
        TangentialModel::History => with_rolling::<N, D, TH, V>(spec, visitor),
    }
}

fn with_rolling<N: Normal, D: Damping, T: Tangential, V: SubModelVisitor>(
    spec: &ModelSpec,
    visitor: V,
) -> V::Output {
    match spec.rolling {
        RollingModel::None => visitor.visit::<N, D, T, NoRolling>(),
        RollingModel::ConstantTorque => visitor.visit::<N, D, T, ConstantTorque>(),
        RollingModel::ElasticPlastic => visitor.visit::<N, D, T, Epsd>(),
    }
}

/// The name of the law `spec` selects, e.g. `hertz + hertz-viscous + mindlin + epsd`
/// (the same string as the law's [`ContactLaw::describe`]).
pub fn describe(spec: &ModelSpec) -> String {
    struct Name;
    impl SubModelVisitor for Name {
        type Output = String;
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling>(self) -> String {
            Composed::<N, D, T, R>::name()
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
}

/// The terms of the law `spec` selects, from the law's own constants.
pub fn terms(spec: &ModelSpec) -> LawTerms {
    struct Terms;
    impl SubModelVisitor for Terms {
        type Output = LawTerms;
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling>(self) -> LawTerms {
            LawTerms {
                history: <Composed<N, D, T, R> as ContactLaw>::HAS_HISTORY,
                rotation: <Composed<N, D, T, R> as ContactLaw>::ROTATES,
                rolling: <Composed<N, D, T, R> as ContactLaw>::ROLLS,
            }
        }
    }
    visit_sub_models(spec, Terms)
}

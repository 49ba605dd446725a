//! Contact physics: material properties, the contact-law interface and its sub-models.
//!
//! A tour:
//! - [`spec`]: what a scene asks for ([`MaterialProps`], [`ModelSpec`]);
//! - [`law`]: what the force kernel calls ([`ContactLaw`], [`ContactKinematics`],
//!   [`ContactForce`]);
//! - [`submodel`]: the five slots (normal, damping, tangential, rolling, cohesion) a law is
//!   composed of, implemented in [`normal`], [`damping`], [`tangential`], [`rolling`] and
//!   [`cohesion`], one file per sub-model; [`mixing`] holds the pair mixing rules;
//! - [`table`]: per-material-pair coefficients; [`composed`]: the [`Composed`] law;
//! - [`mod@dispatch`]: spec → monomorphised law, once per run ([`dispatch()`], [`LawVisitor`]);
//! - [`timestep`]: the critical time step ([`critical_time_step`]); [`adaptive`]: the
//!   state-dependent stable step of the adaptive time step ([`StepModel`]).
pub mod adaptive;
pub mod cohesion;
pub mod composed;
pub mod damping;
pub mod dispatch;
pub mod law;
pub mod mixing;
pub mod normal;
pub mod rolling;
pub mod spec;
pub mod submodel;
pub mod table;
pub mod tangential;
pub mod timestep;

#[cfg(test)]
mod tests;

pub use adaptive::{ContactMode, StepModel};
pub use composed::{Composed, ComposedHistory};
pub use dispatch::{describe, dispatch, terms, LawTerms, LawVisitor};
pub use law::{ContactForce, ContactKinematics, ContactLaw};
pub use spec::{
    CohesionModel, MaterialProps, ModelSpec, NormalModel, RollingModel, TangentialModel,
};
pub use table::{PairCoeffs, PairTable};
pub use timestep::{critical_time_step, CriticalStep, ParticleExtent};

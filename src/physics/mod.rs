//! Contact physics: material properties, the contact-law interface and its sub-models.
pub mod law;
pub mod spec;

pub use law::{ContactForce, ContactKinematics, ContactLaw};
pub use spec::{MaterialProps, ModelSpec, NormalModel, RollingModel, TangentialModel};

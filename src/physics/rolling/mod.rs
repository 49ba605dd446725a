//! Rolling-resistance sub-models (slot 5): [`NoRolling`], the [`ConstantTorque`] model and
//! the elastic–plastic spring–dashpot [`Epsd`].
//!
//! Both non-trivial models act on the *rolling* part of the relative angular velocity,
//! ω_roll = ω_rel − (ω_rel·n) n with ω_rel = ω_i − ω_j
//! ([`ContactKinematics::w_rel`](crate::physics::ContactKinematics::w_rel)): the twisting
//! component about n is removed, as LIGGGHTS' `rolling_friction cdt/epsd2` do. The limit
//! torque is μr R* |Fn| with μr the arithmetic mean of the two materials'
//! `rolling_friction` and |Fn| the total normal force. The returned torque acts on `i`; `j`
//! receives its opposite.
mod constant;
mod epsd;
mod none;

pub use constant::{ConstantTorque, ConstantTorqueCoeffs, ROLLING_OMEGA_EPS};
pub use epsd::{Epsd, EpsdCoeffs, EPSD_STIFFNESS_FACTOR};
pub use none::NoRolling;

//! The absent cohesion slot: dry contacts.

use crate::physics::law::ContactKinematics;
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::Cohesion;

/// No cohesion.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoCohesion;

impl Cohesion for NoCohesion {
    type Coeffs = ();
    const NAME: &'static str = "none";
    const PRESENT: bool = false;

    fn mix(_: &MaterialProps, _: &MaterialProps) {}

    #[inline(always)]
    fn attraction(_: &(), _: &ContactKinematics) -> f64 {
        0.0
    }

    fn attraction_per_overlap(_: &(), _: f64) -> f64 {
        0.0
    }
}

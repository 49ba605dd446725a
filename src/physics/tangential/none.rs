//! The absent tangential slot: no force, no history (`()`), no rotation caused by contacts.

use glam::DVec3;

use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{ContactState, Tangential};
use crate::physics::timestep::{CriticalStep, PairBound};

/// No tangential force (frictionless scene).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTangential;

impl Tangential for NoTangential {
    type Coeffs = ();
    type History = ();
    const NAME: &'static str = "none";
    const PRESENT: bool = false;

    fn mix(_: &MaterialProps, _: &MaterialProps) {}

    #[inline(always)]
    fn force(_: &(), _: &ContactState<'_>, _: &mut ()) -> DVec3 {
        DVec3::ZERO
    }

    fn time_step_bound(_: &(), _: &PairBound<'_>) -> Option<CriticalStep> {
        None
    }
}

//! The absent rolling slot: no torque, no history.

use glam::DVec3;

use crate::physics::spec::MaterialProps;
use crate::physics::submodel::{ContactState, Rolling};
use crate::physics::timestep::{CriticalStep, PairBound};

/// No rolling resistance.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoRolling;

impl Rolling for NoRolling {
    type Coeffs = ();
    type History = ();
    const NAME: &'static str = "none";
    const PRESENT: bool = false;

    fn mix(_: &MaterialProps, _: &MaterialProps) {}

    #[inline(always)]
    fn torque(_: &(), _: &ContactState<'_>, _: &mut ()) -> DVec3 {
        DVec3::ZERO
    }

    fn time_step_bound(_: &(), _: &PairBound<'_>) -> Option<CriticalStep> {
        None
    }
}

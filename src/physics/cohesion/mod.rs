//! Cohesion sub-models (slot 6): [`NoCohesion`] and the simplified JKR model [`Sjkr`].
//!
//! A cohesion model adds an attractive normal force while two bodies overlap. It does not
//! enter the Coulomb and rolling limits: those see the repulsive normal force (elastic and
//! damping), which under cohesion is the load the contact actually carries, so a sticky
//! contact keeps its friction.
mod none;
mod sjkr;

pub use none::NoCohesion;
pub use sjkr::{
    contact_area, pair_constants, pull_off_force, rest_overlap_ratio, well_energy, Sjkr, SjkrCoeffs,
};

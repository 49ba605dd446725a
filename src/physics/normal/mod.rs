//! Normal elastic sub-models (slot 1): [`Hooke`] (linear spring) and [`Hertz`].
mod hertz;
mod hooke;

pub use hertz::{Hertz, HertzCoeffs};
pub use hooke::{Hooke, HookeCoeffs};

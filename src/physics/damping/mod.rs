//! Normal damping sub-models (slot 2), both parametrised by the pair restitution
//! coefficient e (arithmetic mean of the two materials'):
//! [`LinearViscous`] for the Hooke spring, [`HertzViscous`] for the Hertz spring.
mod hertzian;
mod linear;

pub use hertzian::{HertzViscous, HertzViscousCoeffs, SQRT_5_6};
pub use linear::{LinearViscous, LinearViscousCoeffs};

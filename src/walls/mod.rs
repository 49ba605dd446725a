//! Walls: planes and axis-aligned boxes, handled analytically as flat faces.
pub mod face;
pub mod spec;

pub use face::{faces, WallError, WallFace};
pub use spec::{WallMotion, WallShape, WallSpec};

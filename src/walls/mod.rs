//! Walls: planes, axis-aligned boxes and cylinders, handled analytically as faces; fixed,
//! translating, or turning onto themselves (drums, turntables).
pub mod face;
pub mod spec;

pub use face::{faces, FaceShape, WallError, WallFace};
pub use spec::{WallMotion, WallShape, WallSpec};

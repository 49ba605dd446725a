//! Walls: planes, axis-aligned boxes, cylinders and cone bands (hoppers), handled
//! analytically as faces; fixed, translating, or turning onto themselves (drums, turntables).
pub mod face;
pub mod spec;

pub use face::{box_corners, faces, Cone, FaceShape, WallError, WallFace};
pub use spec::{WallMotion, WallShape, WallSpec};

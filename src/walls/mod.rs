//! Walls: planes, axis-aligned boxes, cylinders, cone bands (hoppers) and triangle meshes
//! (STL files), handled as faces; fixed, translating, or turning onto themselves (drums,
//! turntables).
pub mod candidates;
pub mod cone;
pub mod face;
pub mod spec;
pub mod stl;
pub mod triangle;

pub use candidates::WallCandidates;
pub use cone::Cone;
pub use face::{box_corners, faces, FaceShape, WallError, WallFace};
pub use spec::{WallMotion, WallShape, WallSpec};
pub use triangle::{Region, Triangle};

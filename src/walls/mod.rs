//! Walls: planes and axis-aligned boxes, analytically.
pub mod spec;
pub use spec::{WallMotion, WallShape, WallSpec};

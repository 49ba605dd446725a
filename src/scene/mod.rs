//! Scenes: TOML files parsed, validated and turned into a [`Scene`].
pub mod model;
pub use model::*;

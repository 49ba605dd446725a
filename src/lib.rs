//! # grainflow
//!
//! A soft-sphere Discrete Element Method simulator of granular flows.
#![warn(missing_docs, unreachable_pub)]

pub mod physics;
pub mod rng;
pub mod scene;
pub mod walls;

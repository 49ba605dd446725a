//! # grainflow
//!
//! A soft-sphere Discrete Element Method simulator of granular flows.
#![warn(missing_docs, unreachable_pub)]

pub mod block;
pub mod neighbour;
pub mod output;
pub mod particles;
pub mod physics;
pub mod rng;
pub mod scene;
pub mod sim;
pub mod sweep;
pub mod walls;

//! # grainflow-runtime
//!
//! A generic actor runtime with over-decomposition. It knows nothing of particles: it runs
//! many [`Actor`]s (far more than cores), each talking to a fixed set of neighbours by
//! messages, step after step.
//!
//! A tour:
//! - [`actor`]: the [`Actor`] trait, the step contract (one message per neighbour per step)
//!   and why it makes the engine dataflow-driven;
//! - [`snapshot`]: packing whole actor states for migration and checkpoints;
//! - [`exec`]: executors; [`exec::LocalExecutor`] runs actors on a fixed pool of compute
//!   threads inside one process;
//! - [`net`]: the network transport between nodes (QUIC, mutual TLS with a cluster CA,
//!   framing, handshake), on which distributed executors are built;
//! - [`dist`]: the distributed executor: a coordinator and workers that run actors across
//!   processes, bit for bit like [`exec::LocalExecutor`];
//! - [`balance`]: load balancing by moving actors: load measurement and prediction,
//!   strategies, the load-balancing history and its offline replay.
#![warn(missing_docs, unreachable_pub)]

pub mod actor;
pub mod balance;
pub mod dist;
pub mod exec;
pub mod net;
pub mod snapshot;
mod thread_cpu;

pub use actor::{Actor, ActorId, Inbox, Outbox, StepOutput};
pub use snapshot::{pack, unpack, SnapshotError};

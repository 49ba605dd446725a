//! The distributed executor: actors placed on worker processes that talk QUIC.
//!
//! A run has one coordinator and `N` workers. The coordinator ([`run_coordinator`]) admits
//! workers, sends each its share of the actors and a location table, reduces steps as they
//! complete and gathers the final states; it handles membership and failure, never halo
//! traffic. Workers ([`connect_worker`], then [`Worker::run`]) run their actors with the
//! same dataflow scheduler as [`crate::exec::LocalExecutor`] on a fixed pool of compute
//! threads, and exchange halos directly with each other: one QUIC connection per worker
//! pair (the lower id dials the higher), all of a step's messages for one peer in one halo
//! frame. Results are bit for bit those of a local run, whatever the placement: each step is
//! a pure function of the actor's state and its id-sorted inbox, messages cross the network
//! through [`WireMessage`] without loss, and reports are reduced in id order.
//!
//! Migration: a run may be cut into segments (`CoordinatorConfig::segment`). At each
//! boundary every actor is frozen with its complete inbox for the next step, the
//! coordinator picks the next placement through a pluggable callback ([`Rebalance`], given
//! the segment's [`SegmentLoads`]), moves the location table to a new epoch, and relays the
//! actors that change workers; the next segment starts once every worker installed it. Since
//! a frozen actor carries its inbox and resumes exactly where it stopped, the results stay
//! bit for bit those of a local run (see [`protocol`] for the flow).
//!
//! Why two phases on the worker: the job (for grainflow, the scene) decides the concrete
//! actor type (the contact law is a type parameter of the block), so [`connect_worker`]
//! returns the job and the caller then picks `run::<A>()`.
//!
//! A tour:
//! - [`wire`]: [`WireMessage`] and the halo frame layout (sans-IO, bounds-checked);
//! - [`protocol`]: the coordinator–worker messages and how they become frames;
//! - `progress`: sans-IO step bookkeeping shared by both ends;
//! - `coordinator`, `coord_shell`: the coordinator's driver and network shell;
//! - `worker`, `worker_shell`, `worker_peers`, `halo`, `segment`: the worker's driver,
//!   network shell, peer links, halo batching/delivery, and segments with their boundaries
//!   (freezing, migrants);
//! - `shell`: what both shells share (runtime, heartbeats, closing);
//! - `error`, `stats`: [`DistError`], [`DistOutcome`] and [`DistStats`].
//!
//! Threads: compute runs only on the compute pool (spawned by [`crate::exec`]); each node's
//! networking runs on its own single-threaded tokio runtime (`grainflow-net`), and only
//! [`crate::net`] touches quinn.
//!
//! Failures are detected three ways: a closed or failed connection; silence beyond
//! `failure_timeout` on a control stream (both ends send heartbeats every quarter of it); and
//! explicit reports (an actor's error, a malformed frame). Each ends the run within about
//! `failure_timeout` + [`FAILURE_GRACE`], with every worker told to stop.

mod coord_shell;
mod coordinator;
mod epochs;
mod error;
mod halo;
mod progress;
pub mod protocol;
mod segment;
mod shell;
mod stats;
pub mod wire;
mod worker;
mod worker_peers;
mod worker_shell;
mod worker_totals;

pub use coordinator::{
    run_coordinator, Coordinator, CoordinatorConfig, OnCheckpoint, Start, FAILURE_GRACE,
};
pub use epochs::{ActorLoad, CoordFault, Rebalance, SegmentLoads};
pub use error::{DistError, Refusals};
pub use segment::{next_checkpoint, Cuts};
pub use stats::{DistOutcome, DistStats, WorkerStats};
pub use wire::{WireError, WireMessage};
pub use worker::{connect_worker, Fault, Worker, WorkerConfig};

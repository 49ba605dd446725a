//! Executors: what runs actors' steps on threads.
//!
//! [`LocalExecutor`] runs every actor of a run inside one process on a fixed pool of compute
//! threads. It is a *dataflow* engine, not a barrier loop: an actor runs step `n` as soon as it
//! holds one step-`n` message from each neighbour, so a slow actor only holds back its
//! neighbours (and, transitively, theirs one step later), never the whole run.
//!
//! A tour:
//! - `local`: [`LocalExecutor`] and the calling thread's part of a run (reducing steps);
//! - `mailbox`: per-actor message buffers keyed by step (two steps live at most);
//! - `scheduler`: the shared state, readiness, priority and the compute threads' loop;
//! - `pool`: the scoped compute threads of a run, beside the calling thread that drives it;
//! - `topology`: up-front validation of ids and neighbour lists, and of each outbox;
//! - `stats`: [`ExecStats`], the wall, compute and idle times of a run;
//! - `error`: [`ExecError`], why a run stopped.
//!
//! Only this module spawns threads in `grainflow-runtime`.

mod error;
mod local;
mod mailbox;
mod pool;
mod scheduler;
mod stats;
mod topology;

pub use error::ExecError;
pub use local::{
    Frozen, LocalExecutor, RunOutcome, Segment, SegmentEnd, Start, DEFAULT_REDUCER_LAG,
};
pub use stats::ExecStats;

// The pieces a distributed worker reuses to run its share of the actors.
pub(crate) use pool::run_pool;
pub(crate) use scheduler::{Completion, Event, Outlet, Shared};
pub(crate) use stats::ThreadStats;
pub(crate) use topology::{Link, Topology};

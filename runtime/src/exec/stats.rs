//! Where the time of a run went: wall, compute and idle times, per thread and per actor.
//!
//! Compute and idle are summed over the compute threads, so with `t` threads
//! `compute + idle` is close to `t × wall`; the rest is scheduling overhead (locking,
//! delivering messages) and thread start-up.

use std::time::Duration;

use crate::actor::ActorId;

/// Timings of one executor run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExecStats {
    /// Wall-clock time of the whole run, from the call to its return.
    pub wall: Duration,
    /// Time spent inside actors' `start` and `step`, summed over compute threads.
    pub compute: Duration,
    /// Time compute threads spent waiting for an actor to become ready, summed over threads.
    pub idle: Duration,
    /// Number of compute threads used (the pool size, capped at the number of actors).
    pub threads: usize,
    /// Number of steps run (and reduced).
    pub steps: u64,
    /// Time spent inside each actor's `start` and `step`, by ascending actor id; the
    /// measured load that placement and balancing work from.
    pub actor_compute: Vec<(ActorId, Duration)>,
}

impl ExecStats {
    /// Fraction of the compute threads' accounted time spent computing, in `[0, 1]`
    /// (`compute / (compute + idle)`; 0 when nothing was accounted).
    pub fn busy_fraction(&self) -> f64 {
        let total = (self.compute + self.idle).as_secs_f64();
        if total > 0.0 {
            self.compute.as_secs_f64() / total
        } else {
            0.0
        }
    }
}

/// What one compute thread accounted.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ThreadStats {
    /// Time inside `start` and `step`.
    pub(crate) compute: Duration,
    /// Time waiting for work.
    pub(crate) idle: Duration,
}

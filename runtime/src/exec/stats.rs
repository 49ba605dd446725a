//! Where the time of a run went: wall, compute and idle times, per thread and per actor.
//!
//! Compute and idle are summed over the compute threads, so with `t` threads
//! `compute + idle` is close to `t × wall`; the rest is scheduling overhead (locking,
//! delivering messages) and thread start-up. The threads' CPU clocks, where the system tells
//! them, give the part of the time they did not wait that they spent off the CPU
//! (preempted, or the machine's core held by its host).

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
    /// Time the compute threads spent off the CPU while not waiting for work (running
    /// actors or scheduling them): preempted by other threads or processes, or the
    /// machine's core held by its host. Their wall time minus `idle` minus their CPU time
    /// as the system counts it, summed over threads; `None` where it does not tell.
    pub off_cpu: Option<Duration>,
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
#[derive(Debug, Clone, Copy)]
pub(crate) struct ThreadStats {
    /// Time inside `start` and `step`.
    pub(crate) compute: Duration,
    /// Time waiting for work.
    pub(crate) idle: Duration,
    /// Time off the CPU while not waiting (`None`: the system does not tell).
    pub(crate) off_cpu: Option<Duration>,
}

impl ThreadStats {
    /// Nothing accounted yet.
    pub(crate) fn new() -> Self {
        Self {
            compute: Duration::ZERO,
            idle: Duration::ZERO,
            off_cpu: Some(Duration::ZERO),
        }
    }

    /// Adds another thread's (or segment's) accounting; an unknown time off the CPU makes
    /// the sum's unknown.
    pub(crate) fn add(&mut self, other: &ThreadStats) {
        self.compute += other.compute;
        self.idle += other.idle;
        self.off_cpu = self.off_cpu.zip(other.off_cpu).map(|(a, b)| a + b);
    }
}

//! A worker's figures over its run (compute, waiting, batching, halo bytes per step, each
//! actor's compute), summed segment by segment for its final report.

use std::collections::BTreeMap;
use std::time::Duration;

use super::halo::Batcher;
use super::protocol::Assignment;
use crate::actor::ActorId;
use crate::exec::ThreadStats;

/// A worker's figures, summed over the segments of its run.
pub(crate) struct Totals {
    /// Compute, waiting and off-CPU time of the pool's threads.
    pub(crate) pool: ThreadStats,
    /// The most compute threads a segment used.
    pub(crate) threads: usize,
    /// Time spent encoding and batching halos.
    pub(crate) batching: Duration,
    /// CPU time of the network thread during the segments' stepping (`None`: unknown).
    pub(crate) network_thread: Option<Duration>,
    /// Halo bytes per step of the run.
    pub(crate) halo_bytes: Vec<u64>,
    /// Compute time of every actor it ran, over the segments it ran it.
    pub(crate) actor_compute: BTreeMap<ActorId, Duration>,
    /// The run's first step.
    pub(crate) first: u64,
}

impl Totals {
    pub(crate) fn new(a: &Assignment) -> Self {
        Self {
            pool: ThreadStats::new(),
            threads: 0,
            batching: Duration::ZERO,
            network_thread: None,
            // Grown as segments end (the actors may end the run early).
            halo_bytes: Vec::new(),
            actor_compute: BTreeMap::new(),
            first: a.steps.start,
        }
    }

    /// Adds the halo bytes and batching time of a segment starting at `first`.
    pub(crate) fn add_halo_bytes<M>(&mut self, first: u64, batcher: &Batcher<M>) {
        let (bytes, batching) = batcher.totals();
        self.batching += batching;
        let Ok(offset) = usize::try_from(first - self.first) else {
            return;
        };
        if self.halo_bytes.len() < offset + bytes.len() {
            self.halo_bytes.resize(offset + bytes.len(), 0);
        }
        for (k, b) in bytes.into_iter().enumerate() {
            self.halo_bytes[offset + k] += b;
        }
    }

    /// Adds the network thread's CPU time over a segment's stepping, from its readings
    /// before and after (either unknown: the total stays unknown).
    pub(crate) fn add_network_thread(&mut self, before: Option<Duration>, after: Option<Duration>) {
        if let (Some(b), Some(a)) = (before, after) {
            *self.network_thread.get_or_insert(Duration::ZERO) += a.saturating_sub(b);
        }
    }

    pub(crate) fn add_compute(&mut self, times: Vec<(ActorId, Duration)>) {
        for (id, t) in times {
            *self.actor_compute.entry(id).or_default() += t;
        }
    }
}

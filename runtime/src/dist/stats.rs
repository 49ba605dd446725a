//! What a distributed run returns: the final actors and where the time went.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::actor::ActorId;

/// Timings and traffic of one worker over a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorkerStats {
    /// The worker's id.
    pub worker: u32,
    /// Actors it ran.
    pub actors: usize,
    /// Compute threads it ran them on.
    pub threads: usize,
    /// Time inside its actors' `start` and `step`, summed over its compute threads.
    pub compute: Duration,
    /// Time its compute threads waited for work (a ready actor), summed over threads.
    pub idle: Duration,
    /// Time its compute threads spent off the CPU while not waiting for work, summed over
    /// threads (`None` where the system does not tell; see [`crate::exec::ExecStats`]).
    pub off_cpu: Option<Duration>,
    /// Time spent on halo traffic: encoding and batching on compute threads, plus the
    /// network thread's writing (including waiting for flow-control credit) and decoding.
    pub network: Duration,
    /// CPU time of its network thread over the stepping, as the system counts it: all of the
    /// thread's work (grainflow's, quinn's, TLS, system calls, wake-ups), where `network`
    /// counts grainflow's alone. `None` where the system does not tell.
    pub network_thread: Option<Duration>,
    /// Halo payload bytes it sent, per step of the run (index 0: the run's first step),
    /// counting the messages that step consumes.
    pub halo_bytes: Vec<u64>,
    /// Compute time of each actor it ran, by ascending id, summed over the segments it ran
    /// it in.
    pub actor_compute: Vec<(ActorId, Duration)>,
}

/// Timings and traffic of a whole distributed run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DistStats {
    /// Wall-clock time of the coordinator's call, joining included.
    pub wall: Duration,
    /// Wall-clock time of the stepping alone: from the start signal to the last step's
    /// reduction (what a rate of particle-steps per second should divide by).
    pub stepping: Duration,
    /// Number of steps run (and reduced).
    pub steps: u64,
    /// Each worker's figures, by worker id.
    pub workers: Vec<WorkerStats>,
    /// Halo payload bytes sent between workers per step (index 0: the run's first step),
    /// summed over workers.
    pub halo_bytes: Vec<u64>,
    /// Epoch changes (segment boundaries) of the run.
    pub epochs: u64,
    /// Actor migrations (an actor moving to another worker at an epoch change).
    pub migrations: u64,
}

/// The result of a complete distributed run.
#[derive(Debug)]
pub struct DistOutcome<A> {
    /// The actors after the last step, by ascending id.
    pub actors: Vec<A>,
    /// Where the time went.
    pub stats: DistStats,
}

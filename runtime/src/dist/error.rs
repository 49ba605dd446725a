//! Why a distributed run (or one node's part of it) stopped.

use std::time::Duration;

use crate::actor::ActorId;
use crate::net::{HandshakeError, NetError};
use crate::snapshot::SnapshotError;

/// Why a distributed run, or one node's part in it, failed.
///
/// Errors that cross the network (an actor's, a peer's complaint) arrive as text: the
/// coordinator does not know a worker's error types, and a worker cannot trust a peer's.
#[derive(Debug, thiserror::Error)]
pub enum DistError {
    /// The configuration is unusable (placement length, worker index, zero workers…).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// The actors' ids or neighbour lists are inconsistent; nothing was run.
    #[error("invalid actor topology: {0}")]
    Topology(String),
    /// A transport operation of this node failed (bind, connect, TLS).
    #[error(transparent)]
    Net(#[from] NetError),
    /// The handshake with the coordinator failed or was refused (scene, version, TLS).
    #[error("handshake failed: {0}")]
    Handshake(#[from] HandshakeError),
    /// Fewer workers than configured joined within the join timeout.
    #[error("only {joined} of {expected} workers joined within {} s{refused}", waited.as_secs_f64())]
    JoinTimeout {
        /// Workers that joined.
        joined: usize,
        /// Workers the run needs.
        expected: usize,
        /// How long the coordinator waited.
        waited: Duration,
        /// The connections refused meanwhile: a wrong credential or scene shows here.
        refused: Refusals,
    },
    /// A worker disconnected, went silent or lost its links; the run was stopped.
    #[error("worker {worker} lost at step {step}: {reason}")]
    WorkerLost {
        /// The lost worker.
        worker: u32,
        /// The first step not yet completed by every actor when it was lost.
        step: u64,
        /// How the loss showed (closed connection, silence, a peer's report).
        reason: String,
    },
    /// An actor returned an error, panicked or broke the step contract.
    #[error("actor {actor} failed at step {step}: {message}")]
    Actor {
        /// The failing actor.
        actor: ActorId,
        /// The step it was running (for `start`, the run's first step).
        step: u64,
        /// The actor's error, as text.
        message: String,
    },
    /// The reducer returned an error for a step.
    #[error("reducer failed at step {step}: {source}")]
    Reducer {
        /// The step being reduced.
        step: u64,
        /// The reducer's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A peer sent a malformed frame or a message that breaks the protocol; its connection
    /// was closed.
    #[error("protocol violation by {peer}: {detail}")]
    Protocol {
        /// The offending node ("worker 3", "the coordinator").
        peer: String,
        /// What was wrong, and who noticed.
        detail: String,
    },
    /// A worker could not set up or run its share for a reason of its own.
    #[error("worker {worker} failed: {detail}")]
    Worker {
        /// The failing worker.
        worker: u32,
        /// What went wrong.
        detail: String,
    },
    /// (Worker side.) The coordinator disconnected or went silent.
    #[error("lost the coordinator: {reason}")]
    CoordinatorLost {
        /// How the loss showed.
        reason: String,
    },
    /// (Worker side.) The coordinator stopped the run because it failed elsewhere.
    #[error("stopped by the coordinator: {reason}")]
    Stopped {
        /// The coordinator's reason.
        reason: String,
    },
    /// A local snapshot or report could not be packed or unpacked.
    #[error(transparent)]
    Snapshot(#[from] SnapshotError),
    /// This node's network thread stopped unexpectedly.
    #[error("network thread failed: {0}")]
    Shell(String),
}

/// Connection attempts a coordinator refused while it waited for its workers, for the
/// join-timeout error: a worker with the wrong credential or scene fails at once with the
/// reason, but the coordinator's operator should not have to find it in the log.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Refusals {
    /// How many were refused.
    pub count: usize,
    /// Why the last one was.
    pub last: Option<String>,
}

impl Refusals {
    /// Counts one refusal and keeps its reason.
    pub(crate) fn record(&mut self, reason: String) {
        self.count += 1;
        self.last = Some(reason);
    }
}

impl std::fmt::Display for Refusals {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.count, &self.last) {
            (0, _) | (_, None) => write!(f, "; no other connection attempt was refused"),
            (1, Some(why)) => write!(f, "; 1 connection attempt was refused: {why}"),
            (n, Some(why)) => write!(f, "; {n} connection attempts were refused, the last: {why}"),
        }
    }
}

//! Why a run stopped: the error type shared by executors.

use crate::actor::ActorId;

/// Why a run stopped before completing its steps.
///
/// `E` is the actor's [`crate::Actor::Error`]. When several failures happen during one run
/// (threads keep going until they notice the stop), the executor returns the one with the
/// lowest `(step, actor id)` it saw; a reducer failure at step `n` ranks after every actor
/// failure at step `n`.
#[derive(Debug, thiserror::Error)]
pub enum ExecError<E> {
    /// An actor's `start` or `step` returned an error (`step` is the step it was running;
    /// for `start`, the first step of the run, whose messages `start` produces).
    #[error("actor {actor} failed at step {step}")]
    Actor {
        /// The failing actor.
        actor: ActorId,
        /// The step it was running.
        step: u64,
        /// The actor's error.
        #[source]
        source: E,
    },
    /// The reducer returned an error for a step.
    #[error("reducer failed at step {step}")]
    Reducer {
        /// The step being reduced.
        step: u64,
        /// The reducer's error.
        #[source]
        source: E,
    },
    /// An actor's `start` or `step` panicked; the panic was caught and the run stopped.
    #[error("actor {actor} panicked at step {step}: {message}")]
    Panic {
        /// The panicking actor.
        actor: ActorId,
        /// The step it was running (for `start`, the first step of the run).
        step: u64,
        /// The panic message, or a placeholder if the payload was not a string.
        message: String,
    },
    /// The actors' ids or neighbour lists are inconsistent; nothing was run.
    #[error("invalid actor topology: {0}")]
    Topology(String),
    /// An actor broke the step contract (its outbox does not hold exactly one message for
    /// each neighbour).
    #[error("actor {actor} broke the message protocol at step {step}: {detail}")]
    Protocol {
        /// The offending actor.
        actor: ActorId,
        /// The step whose outbox was wrong (for `start`, the first step of the run).
        step: u64,
        /// What was wrong.
        detail: String,
    },
}

//! Errors that stop a run from inside a block.

/// A failure detected by a block during a step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BlockError {
    /// The simulation diverged: the state is no longer physical.
    #[error("diverged at step {step}: particle {particle}: {detail}; likely cause: {cause}")]
    Diverged {
        /// Step at which it was detected.
        step: u64,
        /// Global id of the offending particle.
        particle: u64,
        /// What was observed.
        detail: String,
        /// The most likely cause and what to change.
        cause: String,
    },
    /// A particle moved further than one block between two exchanges.
    #[error("step {step}: particle {particle} moved from block {from} to block {to}, which is not a neighbour; it moves faster than the halo allows (likely divergence or a time step far too large)")]
    TooFast {
        /// Step.
        step: u64,
        /// Global id.
        particle: u64,
        /// Block it left.
        from: u32,
        /// Block it reached.
        to: u32,
    },
    /// A neighbour's message does not fit this block's state (a bug or a corrupt message).
    #[error("block {block}, step {step}: bad message from block {from}: {detail}")]
    BadMessage {
        /// Receiving block.
        block: u32,
        /// Step.
        step: u64,
        /// Sending block.
        from: u32,
        /// What was wrong.
        detail: String,
    },
    /// The block could not write its output piece.
    #[error("block {block}, step {step}: cannot write {path}: {message}")]
    Output {
        /// Block.
        block: u32,
        /// Step.
        step: u64,
        /// File.
        path: String,
        /// The I/O error.
        message: String,
    },
    /// The debug neighbour check found a contact missing from the Verlet list (a bug).
    #[error("step {step}: neighbour list of block {block} misses the contact between particles {a} and {b}")]
    MissedContact {
        /// Step.
        step: u64,
        /// Block.
        block: u32,
        /// Lower id.
        a: u64,
        /// Higher id.
        b: u64,
    },
}

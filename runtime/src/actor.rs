//! The actor model: what a unit of over-decomposed work looks like to the runtime.
//!
//! An [`Actor`] owns a piece of a simulation (for grainflow, one block of the domain) and
//! talks only to a fixed set of neighbours. Time advances in numbered steps. Step `n` of an
//! actor consumes exactly one message from every neighbour, tagged with step `n`, and produces
//! exactly one message for every neighbour, tagged with step `n + 1`. Before step 0,
//! [`Actor::start`] produces the messages for step 0.
//!
//! That contract is what makes the runtime a *dataflow* engine: an actor may run step `n` as
//! soon as its inbox for `n` is complete, without any global barrier, and it can never be more
//! than one step ahead of a neighbour, which bounds buffering.
//!
//! The step is sans-IO: a pure function of the actor's state and its inbox (no clock, thread or
//! socket), so a run is reproducible whatever thread or process executes each step.

use serde::{de::DeserializeOwned, Serialize};

/// Identifier of an actor, unique within a run. Actors are also ordered by it: inboxes are
/// delivered sorted by sender id and reductions combine reports in ascending id order.
pub type ActorId = u32;

/// One step's worth of messages received by an actor, sorted by ascending sender id, one per
/// neighbour.
pub type Inbox<M> = Vec<(ActorId, M)>;

/// Messages produced by a step, one per neighbour, in any order.
pub type Outbox<M> = Vec<(ActorId, M)>;

/// What a step returns to the runtime besides its outgoing messages.
#[derive(Debug)]
pub struct StepOutput<M, R> {
    /// One message for every neighbour, for the next step.
    pub outbox: Outbox<M>,
    /// An optional report for the step that was just completed (statistics, output frames).
    /// The executor hands all actors' reports for one step to the reducer in actor-id order.
    pub report: Option<R>,
    /// This step ends the run before the executor's last step: the actor runs no further
    /// step and its outbox is dropped. Every actor must end at the same step (a decision
    /// all of them reach from the same data, such as an adaptive time step reaching the
    /// end time); the executor reports any disagreement as a protocol error. Supported by
    /// [`crate::exec::LocalExecutor::run`] and [`crate::exec::LocalExecutor::run_segment`]
    /// and by distributed runs; the strict segments of [`crate::exec::LocalExecutor::run_frozen`]
    /// and [`crate::exec::LocalExecutor::resume`] treat it as an error.
    pub finished: bool,
}

impl<M, R> StepOutput<M, R> {
    /// The output of a step that does not end the run.
    pub fn new(outbox: Outbox<M>, report: Option<R>) -> Self {
        StepOutput {
            outbox,
            report,
            finished: false,
        }
    }
}

/// A unit of over-decomposed work: a block of a simulation, placed, run and migrated by the
/// runtime.
///
/// Implementors must be [`Serialize`] and [`DeserializeOwned`]: the whole state is packed with
/// [`crate::pack`] for migration between workers and for checkpoints, and restored with
/// [`crate::unpack`].
pub trait Actor: Send + Serialize + DeserializeOwned + 'static {
    /// Message exchanged with neighbours every step (for grainflow, ghost particles and
    /// hand-offs).
    type Message: Send + 'static;
    /// Per-step report handed to the reducer (statistics, output pieces).
    type Report: Send + 'static;
    /// Error that stops the run (for grainflow, a detected divergence).
    type Error: std::error::Error + Send + Sync + 'static;

    /// This actor's id.
    fn id(&self) -> ActorId;

    /// The ids of the actors this one exchanges messages with, ascending. Fixed for the run.
    fn neighbours(&self) -> &[ActorId];

    /// Produces the messages every neighbour needs for step 0.
    fn start(&mut self) -> Result<Outbox<Self::Message>, Self::Error>;

    /// Runs step `step`, consuming one message from each neighbour (sorted by sender id) and
    /// producing one message for each neighbour for step `step + 1`.
    fn step(
        &mut self,
        step: u64,
        inbox: Inbox<Self::Message>,
    ) -> Result<StepOutput<Self::Message, Self::Report>, Self::Error>;

    /// A figure of the work this actor does per step (for grainflow, the measured compute
    /// time of the last steps, in seconds); used by placement and load balancing.
    fn load(&self) -> f64;
}

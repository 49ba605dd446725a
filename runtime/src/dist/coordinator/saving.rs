//! Checkpoints on the coordinator: the actors a run starts from (fresh, or frozen by a
//! checkpoint), and the copies of every frozen actor gathered at a checkpoint boundary.
//!
//! At a checkpoint boundary each worker sends a copy of every actor it froze there
//! (`ToCoordinator::Saved`, laid out as a migrant); [`Saving`] decodes and checks each one
//! as it comes, so that once every worker installed the next segment the coordinator holds
//! the whole run frozen at the boundary, exactly as [`crate::exec::LocalExecutor::run_frozen`]
//! would have left it, and hands it to the run's [`OnCheckpoint`] callback. A run resumed
//! from those actors ([`Start::Resume`]) hands them out as migrants of epoch 0.

use std::collections::BTreeMap;

use crate::actor::{Actor, ActorId};
use crate::dist::error::DistError;
use crate::dist::protocol::{Migrant, ToWorker};
use crate::dist::segment::{thaw, to_migrant};
use crate::dist::wire::WireMessage;
use crate::exec::Frozen;

/// Where a coordinated run's actors start.
pub enum Start<A: Actor> {
    /// Actors not stepped yet, starting at the run's first step.
    Fresh(Vec<A>),
    /// Actors frozen at the run's first step with their inboxes for it (from a checkpoint).
    Resume(Vec<Frozen<A>>),
}

/// Called at every checkpoint boundary with the step and every actor frozen there, by
/// ascending id. The reducer has reduced every step before it; the next segment starts
/// once the callback returns.
pub type OnCheckpoint<'a, A> = &'a mut dyn FnMut(u64, Vec<Frozen<A>>);

/// The actors of `start`, sorted by id, and the message that hands each to its worker.
pub(super) fn hand_out<A>(start: Start<A>, at: u64) -> Result<(Vec<A>, Vec<ToWorker>), DistError>
where
    A: Actor,
    A::Message: WireMessage,
{
    match start {
        Start::Fresh(mut actors) => {
            actors.sort_by_key(Actor::id);
            let messages = actors
                .iter()
                .map(|a| Ok(ToWorker::Actor(crate::pack(a)?)))
                .collect::<Result<Vec<_>, DistError>>()?;
            Ok((actors, messages))
        }
        Start::Resume(mut frozen) => {
            frozen.sort_by_key(|f| f.actor.id());
            if let Some(f) = frozen.iter().find(|f| f.step != at) {
                return Err(DistError::Config(format!(
                    "actor {} is frozen at step {}, but the run resumes at {at}",
                    f.actor.id(),
                    f.step
                )));
            }
            let messages = frozen
                .iter()
                .map(|f| Ok(ToWorker::Migrant(to_migrant(0, at, &f.actor, &f.inbox)?)))
                .collect::<Result<Vec<_>, DistError>>()?;
            Ok((frozen.into_iter().map(|f| f.actor).collect(), messages))
        }
    }
}

/// The frozen actors of a checkpoint boundary, gathered as their copies come in.
pub(super) struct Saving<A: Actor> {
    copies: BTreeMap<ActorId, Frozen<A>>,
}

impl<A> Saving<A>
where
    A: Actor,
    A::Message: WireMessage,
{
    /// Nothing gathered.
    pub(super) fn new() -> Self {
        Self {
            copies: BTreeMap::new(),
        }
    }

    /// Decodes the copy of an actor frozen at `at` (its claims were checked by `Epochs`).
    pub(super) fn add(&mut self, copy: &Migrant, at: u64) -> Result<(), String> {
        let (actor, inbox) =
            thaw::<A>(copy, at).map_err(|e| format!("copy of actor {}: {e}", copy.actor))?;
        let frozen = Frozen {
            actor,
            step: at,
            inbox,
        };
        self.copies.insert(copy.actor, frozen);
        Ok(())
    }

    /// Every copy gathered, by ascending id; nothing is left.
    pub(super) fn take(&mut self) -> Vec<Frozen<A>> {
        std::mem::take(&mut self.copies).into_values().collect()
    }
}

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

pub use crate::exec::Start;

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

    /// Decodes the copy of an actor frozen at `at` (its claims were checked by `Epochs`)
    /// and checks its inbox: one message from each neighbour, by ascending sender, as a
    /// frozen actor holds it. No scheduler sees a copy before it is written, so this is
    /// where a malformed one must be caught, not at a resume long after.
    pub(super) fn add(&mut self, copy: &Migrant, at: u64) -> Result<(), String> {
        let (actor, inbox) =
            thaw::<A>(copy, at).map_err(|e| format!("copy of actor {}: {e}", copy.actor))?;
        let mut neighbours = actor.neighbours().to_vec();
        neighbours.sort_unstable();
        let senders: Vec<ActorId> = inbox.iter().map(|(from, _)| *from).collect();
        if senders != neighbours {
            return Err(format!(
                "copy of actor {}: its inbox for step {at} holds messages from {senders:?}, \
                 not one from each of its neighbours {neighbours:?}",
                copy.actor
            ));
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::{Inbox, Outbox, StepOutput};
    use crate::dist::wire::WireError;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct Node(ActorId, Vec<ActorId>);

    #[derive(Debug, Clone, PartialEq)]
    struct Byte(u8);

    impl WireMessage for Byte {
        fn encode(&self, out: &mut Vec<u8>) {
            out.push(self.0);
        }
        fn decode(bytes: &[u8]) -> Result<Self, WireError> {
            match bytes {
                [b] => Ok(Byte(*b)),
                _ => Err(WireError::Invalid(format!("{} bytes, not 1", bytes.len()))),
            }
        }
    }

    #[derive(Debug, thiserror::Error)]
    #[error("never")]
    struct Never;

    impl Actor for Node {
        type Message = Byte;
        type Report = ();
        type Error = Never;
        fn id(&self) -> ActorId {
            self.0
        }
        fn neighbours(&self) -> &[ActorId] {
            &self.1
        }
        fn start(&mut self) -> Result<Outbox<Byte>, Never> {
            Ok(Vec::new())
        }
        fn step(&mut self, _: u64, _: Inbox<Byte>) -> Result<StepOutput<Byte, ()>, Never> {
            Ok(StepOutput::new(Vec::new(), None))
        }
        fn load(&self) -> f64 {
            0.0
        }
    }

    fn copy(inbox: &[(ActorId, u8)], at: u64) -> Migrant {
        let inbox: Inbox<Byte> = inbox.iter().map(|&(f, b)| (f, Byte(b))).collect();
        to_migrant(1, at, &Node(3, vec![7, 4]), &inbox).expect("encodes")
    }

    #[test]
    fn a_copy_needs_one_message_from_each_neighbour() {
        let mut saving = Saving::<Node>::new();
        assert!(saving.add(&copy(&[(4, 1), (7, 2)], 9), 9).is_ok());
        let frozen = saving.take();
        assert_eq!(frozen.len(), 1);
        assert_eq!(frozen[0].step, 9);
        assert_eq!(frozen[0].inbox, vec![(4, Byte(1)), (7, Byte(2))]);
        for (inbox, why) in [
            (&[(4, 1)][..], "a neighbour's message missing"),
            (&[(4, 1), (4, 2)][..], "a neighbour's message twice"),
            (&[(4, 1), (5, 2)][..], "a message from a stranger"),
            (&[(7, 2), (4, 1)][..], "senders out of order"),
            (&[(4, 1), (7, 2), (9, 3)][..], "one message too many"),
        ] {
            let err = saving.add(&copy(inbox, 9), 9).expect_err(why);
            assert!(
                err.contains("not one from each of its neighbours [4, 7]"),
                "{why}: {err}"
            );
        }
        let err = saving
            .add(&copy(&[(4, 1), (7, 2)], 8), 9)
            .expect_err("another step");
        assert!(err.contains("inbox for step 8"), "{err}");
        let mut wrong = copy(&[(4, 1), (7, 2)], 9);
        wrong.actor = 5;
        assert!(saving.add(&wrong, 9).is_err(), "the state of another actor");
        assert!(saving.take().is_empty(), "nothing refused is kept");
    }
}

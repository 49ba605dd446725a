//! The end of a run: the actors, their compute times and (for a segment) their inboxes for
//! the step after it, once the remote ones have all come in.

use std::time::{Duration, Instant};

use super::{ActorTimes, ExecError, FrozenActors, PoisonError, Shared};
use crate::actor::Actor;

impl<A: Actor> Shared<A> {
    /// Waits at most `max` until every actor holds its complete inbox for the step after
    /// the run (in a segment, the messages of remote neighbours for it come after the
    /// compute pool ended). Returns whether they all do; false at once if the run was
    /// halted or failed.
    pub(crate) fn wait_next_inboxes(&self, max: Duration) -> bool {
        let end = self.steps.end;
        let deadline = Instant::now() + max;
        let mut state = self.lock();
        loop {
            if state.closed {
                return false;
            }
            if state.slots.iter().all(|s| s.mailbox.is_complete(end)) {
                return true;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return false;
            }
            state = self
                .work
                .wait_timeout(state, left)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// Whether the run was halted or failed.
    pub(crate) fn is_closed(&self) -> bool {
        self.lock().closed
    }

    /// Takes the lowest-ranked failure recorded, if any (a halted run may have none).
    pub(crate) fn take_failure(&self) -> Option<ExecError<A::Error>> {
        self.lock().failure.take().map(|f| f.error)
    }

    /// After the threads are gone: the actors (by ascending id) and their compute times, or
    /// the lowest-ranked failure. Takes them out: a second call finds no actors.
    pub(crate) fn finish(&self) -> Result<(Vec<A>, ActorTimes), ExecError<A::Error>> {
        let (frozen, times) = self.finish_frozen()?;
        Ok((frozen.into_iter().map(|(a, _)| a).collect(), times))
    }

    /// [`Shared::finish`], with each actor's inbox for the step after the run (complete
    /// when every neighbour is local; `None` otherwise).
    pub(crate) fn finish_frozen(
        &self,
    ) -> Result<(FrozenActors<A>, ActorTimes), ExecError<A::Error>> {
        let mut state = self.lock();
        if let Some(failure) = state.failure.take() {
            return Err(failure.error);
        }
        // Nothing runs or arrives any more (remote deliveries and horizons are ignored).
        state.stop = true;
        state.closed = true;
        state.parked.clear();
        state.ready.clear();
        let slots = std::mem::take(&mut state.slots);
        drop(state);
        let mut actors = Vec::with_capacity(slots.len());
        let mut times = Vec::with_capacity(slots.len());
        for (i, mut slot) in slots.into_iter().enumerate() {
            let id = self.topo.id(i);
            let Some(actor) = slot.actor else {
                unreachable!("grainflow-runtime bug: actor {id} lost after a complete run")
            };
            let inbox = slot.mailbox.take(self.steps.end, self.topo.neighbours(i));
            actors.push((actor, inbox));
            times.push((id, slot.compute));
        }
        Ok((actors, times))
    }
}

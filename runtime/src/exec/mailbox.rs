//! Per-actor message buffers keyed by step.
//!
//! An actor about to run step `n` can only receive messages for steps `n` and `n + 1`: a
//! neighbour cannot finish step `n + 1` (and send for `n + 2`) before it has this actor's
//! step-`n` output. So a mailbox holds two slots, one per step parity, each with one place per
//! neighbour (in ascending neighbour order, so a full slot *is* the sorted inbox).

use crate::actor::{ActorId, Inbox};

/// The messages received by one actor for the (at most two) steps that are live.
#[derive(Debug)]
pub(crate) struct Mailbox<M> {
    slots: [Slot<M>; 2],
}

/// The messages received for one step, by neighbour position.
#[derive(Debug)]
struct Slot<M> {
    step: u64,
    count: usize,
    messages: Vec<Option<M>>,
}

impl<M> Slot<M> {
    fn new(degree: usize) -> Self {
        Self {
            step: 0,
            count: 0,
            messages: std::iter::repeat_with(|| None).take(degree).collect(),
        }
    }
}

impl<M> Mailbox<M> {
    /// An empty mailbox for an actor with `degree` neighbours.
    pub(crate) fn new(degree: usize) -> Self {
        Self {
            slots: [Slot::new(degree), Slot::new(degree)],
        }
    }

    fn slot(&self, step: u64) -> &Slot<M> {
        &self.slots[(step % 2) as usize]
    }

    /// Stores the message for `step` from the neighbour at position `from` (in the receiver's
    /// ascending neighbour list). Fails if that neighbour already sent for this step or if a
    /// third step would become live.
    pub(crate) fn deliver(&mut self, step: u64, from: usize, message: M) -> Result<(), String> {
        let slot = &mut self.slots[(step % 2) as usize];
        if slot.count == 0 {
            slot.step = step;
        } else if slot.step != step {
            return Err(format!(
                "message for step {step} while step {} is still pending",
                slot.step
            ));
        }
        let Some(place) = slot.messages.get_mut(from) else {
            return Err(format!("no neighbour at position {from}"));
        };
        if place.replace(message).is_some() {
            return Err(format!("second message for step {step}"));
        }
        slot.count += 1;
        Ok(())
    }

    /// Whether every neighbour's message for `step` has arrived (always, with no neighbours).
    pub(crate) fn is_complete(&self, step: u64) -> bool {
        let slot = self.slot(step);
        slot.count == slot.messages.len() && (slot.count == 0 || slot.step == step)
    }

    /// Takes the complete inbox for `step`, sorted by sender id (`senders` is the receiver's
    /// ascending neighbour list), or `None` if it is not complete.
    pub(crate) fn take(&mut self, step: u64, senders: &[ActorId]) -> Option<Inbox<M>> {
        if !self.is_complete(step) {
            return None;
        }
        let slot = &mut self.slots[(step % 2) as usize];
        slot.count = 0;
        let mut inbox = Vec::with_capacity(slot.messages.len());
        inbox.extend(
            senders
                .iter()
                .zip(slot.messages.iter_mut())
                .filter_map(|(&id, m)| m.take().map(|m| (id, m))),
        );
        Some(inbox)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_steps_interleave() {
        let senders = [3, 8];
        let mut mb = Mailbox::new(2);
        assert!(!mb.is_complete(5));
        mb.deliver(5, 1, "5 from 8").expect("first");
        mb.deliver(6, 1, "6 from 8").expect("next step");
        assert!(!mb.is_complete(5));
        assert_eq!(mb.take(5, &senders), None);
        mb.deliver(5, 0, "5 from 3").expect("second");
        assert!(mb.is_complete(5));
        assert_eq!(
            mb.take(5, &senders),
            Some(vec![(3, "5 from 3"), (8, "5 from 8")])
        );
        mb.deliver(6, 0, "6 from 3").expect("complete 6");
        assert_eq!(
            mb.take(6, &senders),
            Some(vec![(3, "6 from 3"), (8, "6 from 8")])
        );
        assert!(!mb.is_complete(7));
    }

    #[test]
    fn rejects_third_step_and_duplicates() {
        let mut mb = Mailbox::new(2);
        mb.deliver(5, 0, ()).expect("first");
        assert!(mb.deliver(7, 1, ()).is_err(), "step 7 while 5 is pending");
        assert!(mb.deliver(5, 0, ()).is_err(), "duplicate");
        assert!(mb.deliver(5, 2, ()).is_err(), "no such neighbour");
    }

    #[test]
    fn no_neighbours_is_always_complete() {
        let mut mb: Mailbox<()> = Mailbox::new(0);
        assert!(mb.is_complete(0));
        assert_eq!(mb.take(9, &[]), Some(Vec::new()));
    }
}

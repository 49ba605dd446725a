//! Runs the actors end early: every actor ends with the same step
//! ([`crate::StepOutput::finished`]), which the scheduler checks as completions come in, so
//! that a disagreement is an error rather than a neighbour waiting forever.

use super::{ExecError, Shared, State};
use crate::actor::{Actor, ActorId};

impl<A: Actor> Shared<A> {
    /// Lets actors end the run before `steps.end` ([`crate::StepOutput::finished`]); without
    /// it, an early end is a protocol error (a segment that ends frozen needs every step).
    pub(crate) fn allowing_early_end(mut self) -> Self {
        self.may_end_early = true;
        self
    }

    /// The step at which the actors ended the run early, if they did.
    pub(crate) fn ended(&self) -> Option<u64> {
        self.lock().ended
    }

    /// Checks that actor `actor` (ranked `rank`) completing `step`, ending the run with it
    /// if `last`, agrees with the others: all end at the same step, and none runs past it.
    /// A disagreement is recorded as a protocol error, which stops the run.
    pub(super) fn check_end(
        &self,
        state: &mut State<A>,
        (rank, actor): ((u64, u64), ActorId),
        step: u64,
        last: bool,
    ) {
        if let Err(detail) = self.agrees_on_end(state, step, last) {
            let error = ExecError::Protocol {
                actor,
                step,
                detail,
            };
            state.record(rank, error);
        }
    }

    fn agrees_on_end(&self, state: &mut State<A>, step: u64, last: bool) -> Result<(), String> {
        if !last {
            if let Some(e) = state.ended.filter(|&e| step >= e) {
                return Err(format!(
                    "the actor ran step {step}, but others ended the run at step {e}"
                ));
            }
            state.ran_on = Some(state.ran_on.map_or(step, |r| r.max(step)));
            return Ok(());
        }
        if !self.may_end_early {
            return Err(format!(
                "the actor ended the run at step {step}, before its end ({}): a run that \
                 ends frozen (a segment) cannot end early",
                self.steps.end
            ));
        }
        if let Some(e) = state.ended.filter(|&e| e != step) {
            return Err(format!(
                "the actor ended the run at step {step}, others at step {e}"
            ));
        }
        if let Some(r) = state.ran_on.filter(|&r| r >= step) {
            return Err(format!(
                "the actor ended the run at step {step}, but another ran step {r}"
            ));
        }
        state.ended = Some(step);
        Ok(())
    }
}

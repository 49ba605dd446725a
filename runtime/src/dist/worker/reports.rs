//! The driver's part of a worker's compute phase: step completions become one report per
//! step, sent to the coordinator in batches, and armed faults fire.

use std::sync::mpsc::{Receiver, RecvError, RecvTimeoutError};
use std::time::Duration;

use serde::Serialize;

use super::{Fault, Worker};
use crate::actor::Actor;
use crate::dist::error::DistError;
use crate::dist::halo::Batcher;
use crate::dist::progress::Progress;
use crate::dist::protocol::{StepReport, ToCoordinator, STEPS_PER_MESSAGE};
use crate::exec::{Completion, Event};

/// Longest a worker holds step reports back while its compute threads report nothing more:
/// short against the reducer's lag (so compute never parks for long on a report still
/// here), long against a step, so reports go out in batches of `STEPS_PER_MESSAGE` rather
/// than one message (and one wake-up of every thread on the way) per step or two.
const REPORT_DELAY: Duration = Duration::from_millis(20);

impl Worker {
    /// The driver's part of the compute phase: turns completions into one report per step
    /// and triggers armed faults. Returns when every step is done or compute stopped.
    pub(super) fn drive_steps<A>(
        &self,
        events: &Receiver<Event<A::Report>>,
        progress: &mut Progress<Vec<u8>>,
        batcher: &Batcher<A::Message>,
    ) -> Result<(), DistError>
    where
        A: Actor,
        A::Report: Serialize,
    {
        // Steps done but not yet reported: sent together (see `STEPS_PER_MESSAGE`), and
        // at the latest `REPORT_DELAY` after the compute threads last reported, so the
        // coordinator never waits long on a buffered step (compute parked at the reducer
        // horizon resumes once it has them).
        let mut pending: Vec<StepReport> = Vec::new();
        // The actors ended the run (possibly with the segment's last step).
        let mut ended = false;
        while !progress.is_done() {
            let received = match events.try_recv() {
                Ok(event) => Ok(event),
                Err(_) if pending.is_empty() => events.recv(),
                Err(_) => match events.recv_timeout(REPORT_DELAY) {
                    Ok(event) => Ok(event),
                    Err(quiet) => {
                        self.send(ToCoordinator::Steps(std::mem::take(&mut pending)))?;
                        match quiet {
                            RecvTimeoutError::Timeout => events.recv(),
                            RecvTimeoutError::Disconnected => Err(RecvError),
                        }
                    }
                },
            };
            let Ok(Event::Completed(batch)) = received else {
                // A failure was recorded, or every compute thread is gone.
                return Ok(());
            };
            for Completion {
                step,
                actor,
                report,
                last,
            } in batch
            {
                if last {
                    // Every actor ends with the same step (the scheduler checks it).
                    progress.end_at(step + 1);
                    ended = true;
                }
                let report = match report {
                    Some(r) => vec![(actor, crate::pack(&r)?)],
                    None => Vec::new(),
                };
                progress
                    .handle_completed(step, 1, report)
                    .map_err(|detail| DistError::Shell(format!("bookkeeping: {detail}")))?;
            }
            while let Some((step, reports)) = progress.poll_complete() {
                let due = !reports.is_empty()
                    || progress.is_done()
                    || self.faults.iter().any(|f| f.after() == Some(step));
                let ends_run = progress.is_done() && ended;
                pending.push(StepReport {
                    step,
                    reports,
                    ends_run,
                });
                if due || pending.len() >= STEPS_PER_MESSAGE {
                    self.send(ToCoordinator::Steps(std::mem::take(&mut pending)))?;
                }
                for fault in self.faults.iter().filter(|f| f.after() == Some(step)) {
                    self.inject(fault, batcher);
                    if matches!(fault, Fault::Crash { .. }) {
                        // A dead process reports nothing more (the shell closes the
                        // endpoint asynchronously: do not race it with more steps).
                        return Err(DistError::Shell("crashed by fault injection".into()));
                    }
                }
            }
        }
        Ok(())
    }
}

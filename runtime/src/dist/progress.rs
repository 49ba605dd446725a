//! Sans-IO bookkeeping of step completions: which steps every actor completed, in order.
//!
//! Both ends use it: a worker counts its own actors' completions (one at a time) to report
//! each step once all of them did it; the coordinator counts workers' step reports (each
//! worth that worker's actors) to reduce each step once all actors did it. Completions are
//! fed with [`Progress::handle_completed`]; complete steps come out, in order, from
//! [`Progress::poll_complete`]. It checks what peers claim (no step twice, none out of
//! range, no more completions than actors), so a confused or hostile worker is an error.

use std::collections::VecDeque;
use std::ops::Range;

use crate::actor::ActorId;

/// Completions and reports of the steps not yet complete.
#[derive(Debug)]
pub(crate) struct Progress<R> {
    end: u64,
    total: usize,
    /// Completions may only come for steps below `base + window`.
    window: u64,
    /// The first step not yet polled as complete.
    base: u64,
    /// `pending[k]`: completions still missing for step `base + k`, and its reports so far.
    pending: VecDeque<(usize, Vec<(ActorId, R)>)>,
}

impl<R> Progress<R> {
    /// Bookkeeping for `total` actors over `steps`, where no completion can come for a step
    /// `window` or more past the first incomplete one (the horizon's lag: this bounds
    /// memory whatever a peer claims).
    pub(crate) fn new(steps: Range<u64>, total: usize, window: u64) -> Self {
        Self {
            end: steps.end.max(steps.start),
            total,
            window: window.max(1),
            base: steps.start,
            pending: VecDeque::new(),
        }
    }

    /// The first step not yet complete (or the end of the run).
    pub(crate) fn base(&self) -> u64 {
        self.base
    }

    /// Whether every step is complete and polled.
    pub(crate) fn is_done(&self) -> bool {
        self.base >= self.end
    }

    /// The end of the steps tracked.
    pub(crate) fn end(&self) -> u64 {
        self.end
    }

    /// The actors ended the run early: no step at or past `end` will complete.
    pub(crate) fn end_at(&mut self, end: u64) {
        self.end = self.end.min(end.max(self.base));
    }

    /// Records that `count` actors completed `step`, with their reports.
    pub(crate) fn handle_completed(
        &mut self,
        step: u64,
        count: usize,
        reports: Vec<(ActorId, R)>,
    ) -> Result<(), String> {
        if step >= self.end {
            return Err(format!(
                "completion of step {step}, past the run's end {}",
                self.end
            ));
        }
        let Some(offset) = step
            .checked_sub(self.base)
            .and_then(|k| usize::try_from(k).ok())
        else {
            return Err(format!("completion of step {step}, already complete"));
        };
        if offset as u64 >= self.window {
            return Err(format!(
                "completion of step {step}, beyond the horizon {}",
                self.base.saturating_add(self.window)
            ));
        }
        while self.pending.len() <= offset {
            self.pending.push_back((self.total, Vec::new()));
        }
        let entry = &mut self.pending[offset];
        if count > entry.0 || reports.len() > count {
            return Err(format!(
                "{count} completions with {} reports for step {step}, only {} outstanding",
                reports.len(),
                entry.0
            ));
        }
        entry.0 -= count;
        entry.1.extend(reports);
        Ok(())
    }

    /// The next complete step, in order, with its reports sorted by actor id.
    pub(crate) fn poll_complete(&mut self) -> Option<(u64, Vec<(ActorId, R)>)> {
        if self.is_done() {
            return None;
        }
        if self.total > 0 && self.pending.front().is_none_or(|(left, _)| *left != 0) {
            return None;
        }
        let (_, mut reports) = self.pending.pop_front().unwrap_or((0, Vec::new()));
        reports.sort_by_key(|(id, _)| *id);
        let step = self.base;
        self.base += 1;
        Some((step, reports))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_complete_in_order() {
        let mut p = Progress::new(4..7, 3, 8);
        p.handle_completed(5, 3, vec![(9, 'c'), (2, 'a')]).unwrap();
        assert_eq!(p.poll_complete(), None);
        p.handle_completed(4, 2, vec![(7, 'x')]).unwrap();
        assert_eq!(p.poll_complete(), None);
        p.handle_completed(4, 1, Vec::new()).unwrap();
        assert_eq!(p.poll_complete(), Some((4, vec![(7, 'x')])));
        assert_eq!(p.poll_complete(), Some((5, vec![(2, 'a'), (9, 'c')])));
        assert_eq!(p.base(), 6);
        assert!(!p.is_done());
        p.handle_completed(6, 3, Vec::new()).unwrap();
        assert_eq!(p.poll_complete(), Some((6, Vec::new())));
        assert!(p.is_done());
        assert_eq!(p.poll_complete(), None);
    }

    #[test]
    fn bad_claims_are_errors() {
        let mut p: Progress<()> = Progress::new(0..3, 2, 8);
        assert!(Progress::<()>::new(0..99, 1, 8)
            .handle_completed(8, 1, Vec::new())
            .is_err());
        assert!(
            p.handle_completed(3, 1, Vec::new()).is_err(),
            "past the end"
        );
        assert!(p.handle_completed(0, 3, Vec::new()).is_err(), "too many");
        p.handle_completed(0, 2, Vec::new()).unwrap();
        assert!(p.handle_completed(0, 1, Vec::new()).is_err(), "twice");
        assert!(p.poll_complete().is_some());
        assert!(
            p.handle_completed(0, 1, Vec::new()).is_err(),
            "already reduced"
        );
        assert!(p.handle_completed(1, 1, vec![(1, ()), (2, ())]).is_err());
    }

    #[test]
    fn no_actors_means_every_step_is_complete() {
        let mut p: Progress<()> = Progress::new(0..2, 0, 8);
        assert_eq!(p.poll_complete(), Some((0, Vec::new())));
        assert_eq!(p.poll_complete(), Some((1, Vec::new())));
        assert_eq!(p.poll_complete(), None);
    }
}

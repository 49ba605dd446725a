//! How the coordinator picks the error a failed run returns: every failure event becomes a
//! ranked [`Candidate`], and after the first one the coordinator gathers the others of the
//! same incident for [`FAILURE_GRACE`] and keeps the best-ranked — an actor's error (lowest
//! `(step, id)` first), then a protocol violation, then a loss it saw itself, then a loss a
//! peer reported — before telling every worker to stop.

use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Instant;

use super::{Coordinator, FAILURE_GRACE};
use crate::dist::coord_shell::{CoordCmd, CoordEvent};
use crate::dist::error::DistError;
use crate::dist::protocol::{Failure, UNASSIGNED_NODE};
use crate::dist::shell::LINGER;

/// A failure candidate and its rank (lower wins).
pub(super) struct Candidate {
    pub(super) rank: (u8, u64, u64, usize),
    pub(super) error: DistError,
}

impl Coordinator {
    /// `error` as a candidate, ranked by its kind: an actor's error first, then protocol
    /// violations and a worker's or the shell's own failures, then anything else.
    pub(super) fn candidate(&self, error: DistError, order: usize) -> Candidate {
        let class = match &error {
            DistError::Actor { .. } => 0,
            DistError::Protocol { .. } | DistError::Worker { .. } | DistError::Shell(_) => 1,
            _ => 2,
        };
        Candidate {
            rank: (class, 0, 0, order),
            error,
        }
    }

    /// The failure an event stands for, if it is one (`step`: the first incomplete step).
    pub(super) fn classify(&self, event: CoordEvent, step: u64, order: usize) -> Option<Candidate> {
        let candidate = match event {
            CoordEvent::JoinTimeout { joined, refused } => Candidate {
                rank: (0, 0, 0, order),
                error: DistError::JoinTimeout {
                    joined,
                    expected: self.cfg.workers,
                    waited: self.cfg.join_timeout,
                    refused,
                },
            },
            CoordEvent::Lost(worker, reason) => Candidate {
                rank: (2, 0, 0, order),
                error: DistError::WorkerLost {
                    worker,
                    step,
                    reason,
                },
            },
            CoordEvent::Malformed(w, detail) => self.candidate(
                DistError::Protocol {
                    peer: format!("worker {w}"),
                    detail,
                },
                order,
            ),
            CoordEvent::Failed(w, failure) => match failure {
                Failure::Actor {
                    actor,
                    step,
                    message,
                } => Candidate {
                    rank: (0, step, u64::from(actor), order),
                    error: DistError::Actor {
                        actor,
                        step,
                        message,
                    },
                },
                Failure::Protocol { peer, detail } => {
                    let peer = if peer == UNASSIGNED_NODE {
                        "the coordinator".to_string()
                    } else {
                        format!("worker {peer}")
                    };
                    self.candidate(DistError::Protocol { peer, detail }, order)
                }
                Failure::Internal { detail } => {
                    self.candidate(DistError::Worker { worker: w, detail }, order)
                }
                Failure::PeerLost { peer, reason } => Candidate {
                    rank: (3, 0, 0, order),
                    error: DistError::WorkerLost {
                        worker: peer,
                        step,
                        reason: format!("worker {w} lost its link to it: {reason}"),
                    },
                },
            },
            _ => return None,
        };
        Some(candidate)
    }

    /// [`Coordinator::fail_at`] before any step completed.
    pub(super) fn fail(&mut self, first: Candidate) -> DistError {
        self.fail_at(first, 0)
    }

    /// Gathers other reports for [`FAILURE_GRACE`], keeps the best-ranked, stops every
    /// worker and returns it.
    pub(super) fn fail_at(&mut self, first: Candidate, step: u64) -> DistError {
        let mut best = first;
        let deadline = Instant::now() + FAILURE_GRACE;
        let mut order = 1;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let event = match self.events.recv_timeout(left) {
                Ok(event) => event,
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => break,
            };
            if let Some(c) = self.classify(event, step, order) {
                order += 1;
                if c.rank < best.rank {
                    best = c;
                }
            }
        }
        match &best.error {
            // Not a failure of the run (none started), and a recovery may go on with the
            // workers that did join: the caller decides whether it is fatal.
            DistError::JoinTimeout { .. } => {
                tracing::warn!("stopping the workers that joined: {}", best.error)
            }
            err => tracing::error!("distributed run failed: {err}"),
        }
        let (done, stopped) = mpsc::channel();
        let reason = best.error.to_string();
        if self.command(CoordCmd::Stop { reason, done }).is_ok() {
            let _ = stopped.recv_timeout(3 * LINGER);
        }
        self.shutdown();
        best.error
    }
}

//! Segments and epochs on the coordinator: what the rebalance callback sees
//! ([`SegmentLoads`]), and the sans-IO bookkeeping of the segment boundary barrier.
//!
//! A run with [`super::CoordinatorConfig::segment`] `> 0` is cut into segments of that many
//! steps. At each boundary but the last, once every worker reported its actors frozen
//! (`SegmentDone`, with their measured compute times), the coordinator asks the
//! [`Rebalance`] callback for the next placement, moves the location table to the next
//! epoch and sends it to every worker; it then relays each migrant from its old worker to
//! its new one, and starts the next segment once every worker installed it. [`Epochs`]
//! checks every claim a worker makes on the way (see [`super::protocol`] for the flow).

use std::collections::BTreeSet;
use std::ops::Range;
use std::time::Duration;

use crate::actor::ActorId;

use super::protocol::{EpochTable, Migrant, SegmentDone};
use super::segment::Cuts;

/// One actor's figures over a segment, as the rebalance callback sees them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActorLoad {
    /// The actor.
    pub id: ActorId,
    /// The worker that ran it during the segment.
    pub worker: u32,
    /// Its measured compute time (`step` calls) during the segment.
    pub compute: Duration,
}

/// What the rebalance callback is told at a segment boundary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentLoads {
    /// The steps of the segment that just ended (its actors are frozen at `steps.end`).
    pub steps: Range<u64>,
    /// The epoch of the current location table (0: the initial placement).
    pub epoch: u64,
    /// The number of workers of the run.
    pub workers: usize,
    /// The current placement: the worker of each actor, by ascending actor id.
    pub placement: Vec<u32>,
    /// Every actor's figures over the segment, by ascending id.
    pub actors: Vec<ActorLoad>,
}

impl SegmentLoads {
    /// Adds the loads of the segment that followed this one with the same placement (cut
    /// by a checkpoint, not a window boundary): one window's figures, over both.
    pub(crate) fn absorb(&mut self, later: SegmentLoads) {
        self.steps = self.steps.start..later.steps.end;
        self.epoch = later.epoch;
        for (mine, theirs) in self.actors.iter_mut().zip(later.actors) {
            if mine.id == theirs.id {
                mine.compute += theirs.compute;
                mine.worker = theirs.worker;
            }
        }
    }
}

/// Picks the placement of the next segment at a boundary: the worker of each actor, by
/// ascending actor id (as [`super::CoordinatorConfig::placement`]), or `None` to keep the
/// current one. A placement of the wrong length or naming a worker beyond the run's fails
/// the run with [`super::DistError::Config`].
pub type Rebalance = Box<dyn FnMut(&SegmentLoads) -> Option<Vec<u32>> + Send>;

/// A misbehaviour to inject into the coordinator, for tests of the workers' checks. Each
/// applies at the boundary at step `at`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CoordFault {
    /// Send the new table with the current epoch number instead of the next.
    StaleEpoch {
        /// The boundary.
        at: u64,
    },
    /// Send the new table with an epoch number one past the next.
    FutureEpoch {
        /// The boundary.
        at: u64,
    },
    /// Relay the first migrant of the boundary to its old worker too, which does not
    /// expect it.
    MisrouteMigrant {
        /// The boundary.
        at: u64,
    },
}

impl CoordFault {
    /// The boundary it applies at.
    pub(crate) fn at(&self) -> u64 {
        match self {
            Self::StaleEpoch { at } | Self::FutureEpoch { at } | Self::MisrouteMigrant { at } => {
                *at
            }
        }
    }
}

/// Where the run is with respect to its segments.
#[derive(Debug)]
enum Phase {
    /// Workers run the current segment; `done[w]`: worker `w` froze at its end, with
    /// these compute times.
    Running {
        done: Vec<Option<Vec<(ActorId, Duration)>>>,
    },
    /// The epoch changed at the end of the current segment: migrants are relayed.
    Migrating {
        /// The previous table.
        old: Vec<(ActorId, u32)>,
        /// Actors that change workers.
        moving: usize,
        /// Actors whose migrant was relayed.
        relayed: BTreeSet<ActorId>,
        /// Workers that installed the next segment.
        installed: Vec<bool>,
        /// At a checkpoint: the actors whose frozen copy came in so far.
        saved: Option<BTreeSet<ActorId>>,
    },
}

/// The coordinator's bookkeeping of segments, epochs and the location table.
#[derive(Debug)]
pub(crate) struct Epochs {
    epoch: u64,
    table: Vec<(ActorId, u32)>,
    counts: Vec<usize>,
    cuts: Cuts,
    run_end: u64,
    current: Range<u64>,
    phase: Phase,
    migrations: u64,
    /// The last checkpoint boundary, once every copy came in, until taken.
    checkpoint: Option<u64>,
}

/// Actors per worker in `table`.
fn counts(table: &[(ActorId, u32)], workers: usize) -> Vec<usize> {
    let mut counts = vec![0; workers];
    for &(_, w) in table {
        if let Some(c) = counts.get_mut(w as usize) {
            *c += 1;
        }
    }
    counts
}

impl Epochs {
    /// The bookkeeping of a run over `steps` of `workers` workers, with the initial
    /// `table` (checked by the caller), cut into segments at `cuts`.
    pub(crate) fn new(
        table: Vec<(ActorId, u32)>,
        workers: usize,
        steps: Range<u64>,
        cuts: Cuts,
    ) -> Self {
        let end = cuts.next(steps.start, steps.end);
        Self {
            epoch: 0,
            counts: counts(&table, workers),
            table,
            cuts,
            run_end: steps.end,
            current: steps.start..end,
            phase: Phase::Running {
                done: vec![None; workers],
            },
            migrations: 0,
            checkpoint: None,
        }
    }

    /// Whether the current segment's end closes a load-balancing window (where the
    /// rebalance callback is asked for the next placement).
    pub(crate) fn ends_window(&self) -> bool {
        self.cuts.is_window(self.current.end)
    }

    /// Whether the current segment's end is a checkpoint.
    pub(crate) fn ends_at_checkpoint(&self) -> bool {
        self.cuts.is_checkpoint(self.current.end, self.run_end)
    }

    /// The checkpoint boundary every worker installed last, with a copy of every actor
    /// frozen there received, once.
    pub(crate) fn take_checkpoint(&mut self) -> Option<u64> {
        self.checkpoint.take()
    }

    /// The worker of actor `id` in the current table.
    pub(crate) fn owner(&self, id: ActorId) -> Option<u32> {
        let k = self.table.binary_search_by_key(&id, |(a, _)| *a).ok()?;
        Some(self.table[k].1)
    }

    /// Actors on worker `w` in the current table.
    pub(crate) fn count(&self, w: u32) -> usize {
        self.counts.get(w as usize).copied().unwrap_or(0)
    }

    /// The current segment's steps.
    pub(crate) fn current(&self) -> Range<u64> {
        self.current.clone()
    }

    /// Whether workers are running a segment (not between two).
    pub(crate) fn is_running(&self) -> bool {
        matches!(self.phase, Phase::Running { .. })
    }

    /// The current epoch.
    pub(crate) fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Actors moved so far.
    pub(crate) fn migrations(&self) -> u64 {
        self.migrations
    }

    /// Worker `w` froze its actors at `done.end`. Returns the loads once every worker did.
    pub(crate) fn segment_done(
        &mut self,
        w: u32,
        done: SegmentDone,
    ) -> Result<Option<SegmentLoads>, String> {
        let (end, count) = (self.current.end, self.count(w));
        let Phase::Running { done: all } = &mut self.phase else {
            return Err("reported a segment done between two segments".into());
        };
        if done.end != end || end >= self.run_end {
            return Err(format!(
                "reported the segment ending at {} done, in the segment ending at {end}",
                done.end
            ));
        }
        let Some(slot) = all.get_mut(w as usize) else {
            return Err(format!("worker {w} is not part of the run"));
        };
        if slot.is_some() {
            return Err(format!("reported the segment ending at {end} done twice"));
        }
        let table = &self.table;
        let mine = |id: ActorId| {
            let k = table.binary_search_by_key(&id, |(a, _)| *a).ok();
            k.map(|k| table[k].1) == Some(w)
        };
        let ascending = done.actor_compute.windows(2).all(|p| p[0].0 < p[1].0);
        if done.actor_compute.len() != count
            || !ascending
            || !done.actor_compute.iter().all(|(id, _)| mine(*id))
        {
            return Err(format!(
                "segment loads of {} actors, not of its {count}",
                done.actor_compute.len()
            ));
        }
        *slot = Some(done.actor_compute);
        if all.iter().any(Option::is_none) {
            return Ok(None);
        }
        let mut actors: Vec<ActorLoad> = Vec::with_capacity(self.table.len());
        for (k, times) in all.iter().enumerate() {
            for &(id, compute) in times.iter().flatten() {
                let worker = k as u32;
                actors.push(ActorLoad {
                    id,
                    worker,
                    compute,
                });
            }
        }
        actors.sort_by_key(|a| a.id);
        Ok(Some(SegmentLoads {
            steps: self.current.clone(),
            epoch: self.epoch,
            workers: self.counts.len(),
            placement: self.table.iter().map(|&(_, w)| w).collect(),
            actors,
        }))
    }

    /// Moves to the next epoch with `placement` (or the current one) once every worker
    /// froze; returns the table to send.
    pub(crate) fn next_epoch(&mut self, placement: Option<Vec<u32>>) -> Result<EpochTable, String> {
        let workers = self.counts.len();
        let placement =
            placement.unwrap_or_else(|| self.table.iter().map(|&(_, w)| w).collect::<Vec<_>>());
        if placement.len() != self.table.len() {
            return Err(format!(
                "the rebalance callback placed {} actors, the run has {}",
                placement.len(),
                self.table.len()
            ));
        }
        if let Some(bad) = placement.iter().find(|&&w| w as usize >= workers) {
            return Err(format!(
                "the rebalance callback named worker {bad}, but the run has {workers} workers"
            ));
        }
        let table: Vec<(ActorId, u32)> = self
            .table
            .iter()
            .zip(&placement)
            .map(|(&(id, _), &w)| (id, w))
            .collect();
        let moving = table
            .iter()
            .zip(&self.table)
            .filter(|(n, o)| n.1 != o.1)
            .count();
        let old = std::mem::replace(&mut self.table, table);
        self.counts = counts(&self.table, workers);
        self.epoch += 1;
        self.migrations += moving as u64;
        let save = self.ends_at_checkpoint();
        self.phase = Phase::Migrating {
            old,
            moving,
            relayed: BTreeSet::new(),
            installed: vec![false; workers],
            saved: save.then(BTreeSet::new),
        };
        Ok(EpochTable {
            epoch: self.epoch,
            at: self.current.end,
            table: self.table.clone(),
            save,
        })
    }

    /// Worker `w` sent a migrant: returns the worker to relay it to.
    pub(crate) fn migrant(&mut self, w: u32, migrant: &Migrant) -> Result<u32, String> {
        let (epoch, id) = (self.epoch, migrant.actor);
        let to = self.owner(id);
        let Phase::Migrating { old, relayed, .. } = &mut self.phase else {
            return Err(format!(
                "sent a migrant (actor {id}) outside an epoch change"
            ));
        };
        if migrant.epoch != epoch {
            return Err(format!(
                "sent a migrant (actor {id}) for epoch {}, during epoch {epoch}",
                migrant.epoch
            ));
        }
        let from = old
            .binary_search_by_key(&id, |(a, _)| *a)
            .ok()
            .map(|k| old[k].1);
        match (from, to) {
            (Some(from), Some(to)) if from == w && to != w => {
                if !relayed.insert(id) {
                    return Err(format!("sent actor {id} twice in epoch {epoch}"));
                }
                Ok(to)
            }
            _ => Err(format!(
                "sent a migrant for actor {id}, which does not leave it in epoch {epoch}"
            )),
        }
    }

    /// Worker `w` sent a copy of an actor it froze at a checkpoint boundary.
    pub(crate) fn saved(&mut self, w: u32, copy: &Migrant) -> Result<(), String> {
        let (epoch, id) = (self.epoch, copy.actor);
        let Phase::Migrating {
            old,
            saved: Some(saved),
            installed,
            ..
        } = &mut self.phase
        else {
            return Err(format!(
                "sent a copy of actor {id} outside a checkpoint boundary"
            ));
        };
        if copy.epoch != epoch {
            return Err(format!(
                "sent a copy of actor {id} for epoch {}, during epoch {epoch}",
                copy.epoch
            ));
        }
        if installed.get(w as usize) != Some(&false) {
            return Err(format!(
                "sent a copy of actor {id} after installing epoch {epoch}"
            ));
        }
        let froze_here = old
            .binary_search_by_key(&id, |(a, _)| *a)
            .is_ok_and(|k| old[k].1 == w);
        if !froze_here {
            return Err(format!(
                "sent a copy of actor {id}, which it did not freeze at this checkpoint"
            ));
        }
        if !saved.insert(id) {
            return Err(format!("sent a copy of actor {id} twice in epoch {epoch}"));
        }
        Ok(())
    }

    /// Worker `w` installed the next segment of `epoch`. Returns whether every worker
    /// did, and then starts the next segment.
    pub(crate) fn installed(&mut self, w: u32, epoch: u64) -> Result<bool, String> {
        let at = self.current.end;
        let Phase::Migrating {
            old,
            installed,
            relayed,
            moving,
            saved,
        } = &mut self.phase
        else {
            return Err(format!("installed epoch {epoch} outside an epoch change"));
        };
        if epoch != self.epoch {
            return Err(format!(
                "installed epoch {epoch}, during epoch {}",
                self.epoch
            ));
        }
        let Some(done) = installed.get_mut(w as usize) else {
            return Err(format!("worker {w} is not part of the run"));
        };
        if std::mem::replace(done, true) {
            return Err(format!("installed epoch {epoch} twice"));
        }
        if let Some(saved) = saved.as_ref() {
            // Its copies all came before (one stream, in order): check them now, so that
            // a missing one is blamed on the worker that froze the actor.
            if let Some(&(id, _)) = old.iter().find(|&&(id, o)| o == w && !saved.contains(&id)) {
                return Err(format!(
                    "installed epoch {epoch} without sending the copy of actor {id} for the checkpoint at step {at}"
                ));
            }
        }
        if installed.iter().any(|&i| !i) {
            return Ok(false);
        }
        if relayed.len() != *moving {
            return Err(format!(
                "every worker installed epoch {epoch} with {} of {moving} migrants relayed",
                relayed.len()
            ));
        }
        if saved.take().is_some() {
            // Every worker sent the copy of every actor it froze (checked as each installed).
            self.checkpoint = Some(at);
        }
        let start = self.current.end;
        self.current = start..self.cuts.next(start, self.run_end);
        self.phase = Phase::Running {
            done: vec![None; self.counts.len()],
        };
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn migrant(epoch: u64, actor: ActorId) -> Migrant {
        Migrant {
            epoch,
            actor,
            state: Vec::new(),
            inbox: Vec::new(),
        }
    }

    #[test]
    fn a_boundary_checks_every_claim() {
        let cuts = Cuts {
            origin: 0,
            segment: 7,
            checkpoint: 0,
        };
        let mut e = Epochs::new(vec![(1, 0), (4, 0), (7, 1)], 2, 0..20, cuts);
        assert_eq!(e.current(), 0..7);
        let done = |end, ids: &[ActorId]| SegmentDone {
            end,
            actor_compute: ids.iter().map(|&id| (id, Duration::ZERO)).collect(),
        };
        assert!(e.segment_done(0, done(6, &[1, 4])).is_err(), "wrong end");
        assert!(e.segment_done(0, done(7, &[1])).is_err(), "missing actor");
        assert!(
            e.segment_done(0, done(7, &[1, 7])).is_err(),
            "foreign actor"
        );
        assert_eq!(e.segment_done(0, done(7, &[1, 4])), Ok(None));
        assert!(e.segment_done(0, done(7, &[1, 4])).is_err(), "twice");
        let loads = e.segment_done(1, done(7, &[7])).unwrap().expect("all done");
        assert_eq!(loads.placement, vec![0, 0, 1]);
        assert!(e.next_epoch(Some(vec![0, 5, 0])).is_err());
        let t = e.next_epoch(Some(vec![1, 0, 0])).unwrap();
        assert_eq!((t.epoch, t.at), (1, 7));
        assert!(
            e.migrant(1, &migrant(1, 1)).is_err(),
            "actor 1 left worker 0"
        );
        assert!(e.migrant(0, &migrant(0, 1)).is_err(), "stale epoch");
        assert!(e.migrant(0, &migrant(1, 4)).is_err(), "actor 4 stays");
        assert_eq!(e.migrant(0, &migrant(1, 1)), Ok(1));
        assert!(e.migrant(0, &migrant(1, 1)).is_err(), "twice");
        assert!(e.installed(0, 2).is_err(), "future epoch");
        assert_eq!(e.installed(0, 1), Ok(false));
        assert!(e.installed(1, 1).is_err(), "actor 7's migrant is missing");
    }

    #[test]
    fn a_checkpoint_boundary_gathers_every_actor_once() {
        let cuts = Cuts {
            origin: 0,
            segment: 0,
            checkpoint: 5,
        };
        let mut e = Epochs::new(vec![(1, 0), (4, 0), (7, 1)], 2, 0..12, cuts);
        assert_eq!(e.current(), 0..5);
        assert!(e.ends_at_checkpoint() && !e.ends_window());
        assert!(e.saved(0, &migrant(0, 1)).is_err(), "before the boundary");
        let done = |ids: &[ActorId]| SegmentDone {
            end: 5,
            actor_compute: ids.iter().map(|&id| (id, Duration::ZERO)).collect(),
        };
        assert_eq!(e.segment_done(0, done(&[1, 4])), Ok(None));
        assert!(e.segment_done(1, done(&[7])).unwrap().is_some());
        let t = e.next_epoch(None).unwrap();
        assert!(t.save);
        assert!(
            e.saved(1, &migrant(1, 1)).is_err(),
            "actor 1 froze on worker 0"
        );
        assert!(e.saved(0, &migrant(0, 1)).is_err(), "stale epoch");
        assert_eq!(e.saved(0, &migrant(1, 4)), Ok(()));
        assert!(e.saved(0, &migrant(1, 4)).is_err(), "twice");
        assert_eq!(e.saved(0, &migrant(1, 1)), Ok(()));
        assert_eq!(e.installed(0, 1), Ok(false));
        assert!(e.saved(0, &migrant(1, 1)).is_err(), "after installing");
        assert!(e.take_checkpoint().is_none());
        assert!(e.installed(1, 1).is_err(), "actor 7's copy is missing");

        let mut e = Epochs::new(vec![(1, 0), (7, 1)], 2, 0..12, cuts);
        e.segment_done(0, done(&[1])).unwrap();
        e.segment_done(1, done(&[7])).unwrap();
        e.next_epoch(None).unwrap();
        e.saved(1, &migrant(1, 7)).unwrap();
        e.saved(0, &migrant(1, 1)).unwrap();
        e.installed(0, 1).unwrap();
        assert_eq!(e.installed(1, 1), Ok(true));
        assert_eq!(e.take_checkpoint(), Some(5));
        assert_eq!(e.take_checkpoint(), None, "once");
        // 10 is a checkpoint; 11, the last step, is not.
        assert_eq!(e.current(), 5..10);
        assert!(e.ends_at_checkpoint());
    }
}

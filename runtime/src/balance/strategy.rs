//! Load-balancing strategies: given where blocks are and what they are predicted to cost,
//! which blocks to move.
//!
//! A [`Strategy`] sees a read-only [`BalanceView`] and returns [`Move`]s. The step time of a
//! dataflow run is set by its most loaded worker, so every strategy aims at lowering the
//! predicted **maximum worker time** (seconds per step, `Σ cost(b) × slowdown(w)` over the
//! blocks `b` of worker `w`), while moving few blocks and keeping neighbours together.
//!
//! Strategies plan moves one at a time and know the predicted maximum after each; the
//! planned sequence is then trimmed by [`best_prefix`] to the prefix with the largest net
//! gain `(max_before − max_after) × remaining_steps − Σ migration_cost`, and to nothing if no
//! prefix gains more than it costs. Migration costs are summed as if migrations were serial,
//! a conservative estimate. The cap on moves bounds the plan itself.
//!
//! The three strategies ([`strategy_by_name`]): `none` ([`NoBalancing`]), `runs`
//! ([`super::Runs`], the default) and `refine` ([`super::Refine`]).

use serde::{Deserialize, Serialize};

use crate::actor::ActorId;

use super::refine::Refine;
use super::runs::Runs;

/// One block to migrate from one worker to another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Move {
    /// The block's id.
    pub block: ActorId,
    /// The worker that holds it now.
    pub from: u32,
    /// The worker it goes to.
    pub to: u32,
}

/// What a strategy decides from; all slices are indexed by block id, except `order` (a
/// permutation of the block ids) and `slowdown` (by worker id).
#[derive(Debug, Clone, Copy)]
pub struct BalanceView<'a> {
    /// Number of workers (ids `0..workers`).
    pub workers: u32,
    /// The worker of each block now.
    pub placement: &'a [u32],
    /// Every block id once, in Hilbert-curve order (computed by the caller from the grid).
    pub order: &'a [ActorId],
    /// Predicted seconds per step of each block on a worker of slowdown 1
    /// ([`super::LoadModel::intrinsic_costs`]).
    pub cost: &'a [f64],
    /// Time multiplier of each worker, the fastest 1 ([`super::LoadModel::slowdowns`]).
    pub slowdown: &'a [f64],
    /// The neighbours of each block (those it exchanges halos with).
    pub neighbours: &'a [Vec<ActorId>],
    /// Steps left in the run after this rebalance: the horizon over which a gain counts.
    pub remaining_steps: u64,
    /// Measured or estimated seconds that migrating each block adds to the run.
    pub migration_cost: &'a [f64],
    /// At most this many moves per rebalance.
    pub max_moves: usize,
}

impl BalanceView<'_> {
    /// Checks that the slices fit together (one entry per block, per worker, `order` a
    /// permutation, workers and neighbours in range); the message names the first problem.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.placement.len();
        for (name, len) in [
            ("order", self.order.len()),
            ("cost", self.cost.len()),
            ("neighbours", self.neighbours.len()),
            ("migration_cost", self.migration_cost.len()),
        ] {
            if len != n {
                return Err(format!("{name} has {len} entries for {n} blocks"));
            }
        }
        if self.slowdown.len() != self.workers as usize {
            return Err(format!(
                "{} slowdowns for {} workers",
                self.slowdown.len(),
                self.workers
            ));
        }
        if let Some(b) = self.placement.iter().position(|&w| w >= self.workers) {
            return Err(format!(
                "block {b} is on worker {} of {}",
                self.placement[b], self.workers
            ));
        }
        let mut seen = vec![false; n];
        for &b in self.order {
            match seen.get_mut(b as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(format!("order is not a permutation of the blocks (at {b})")),
            }
        }
        if let Some(b) = self
            .neighbours
            .iter()
            .position(|v| v.iter().any(|&x| x as usize >= n))
        {
            return Err(format!("block {b} has a neighbour that is not a block"));
        }
        Ok(())
    }

    /// Predicted time per step of each worker under `placement`.
    pub fn worker_times(&self, placement: &[u32]) -> Vec<f64> {
        let mut t = vec![0.0; self.workers as usize];
        for (b, &w) in placement.iter().enumerate() {
            t[w as usize] += self.cost[b] * self.slowdown[w as usize];
        }
        t
    }

    /// Predicted seconds per step of block `block` on worker `worker`.
    pub fn cost_on(&self, block: ActorId, worker: u32) -> f64 {
        self.cost[block as usize] * self.slowdown[worker as usize]
    }
}

/// A load-balancing strategy. Object-safe: the coordinator holds a `Box<dyn Strategy>`.
pub trait Strategy: Send {
    /// The name it is selected by ([`strategy_by_name`]).
    fn name(&self) -> &'static str;

    /// The moves to make now, at most `view.max_moves`, each block at most once, every
    /// `from` the block's current worker; empty when nothing gains more than it costs.
    fn plan(&mut self, view: &BalanceView<'_>) -> Vec<Move>;
}

/// Static placement: never moves anything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoBalancing;

impl Strategy for NoBalancing {
    fn name(&self) -> &'static str {
        "none"
    }

    fn plan(&mut self, _view: &BalanceView<'_>) -> Vec<Move> {
        Vec::new()
    }
}

/// The names [`strategy_by_name`] accepts, the default first.
pub const STRATEGIES: &[&str] = &["runs", "refine", "none"];

/// The name of the default strategy.
pub const DEFAULT_STRATEGY: &str = "runs";

/// A strategy name that is not one of [`STRATEGIES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown load-balancing strategy `{0}`: expected one of {names}", names = STRATEGIES.join(", "))]
pub struct UnknownStrategy(pub String);

/// The strategy called `name` (one of [`STRATEGIES`]).
pub fn strategy_by_name(name: &str) -> Result<Box<dyn Strategy>, UnknownStrategy> {
    match name {
        "none" => Ok(Box::new(NoBalancing)),
        "runs" => Ok(Box::new(Runs)),
        "refine" => Ok(Box::new(Refine)),
        other => Err(UnknownStrategy(other.to_string())),
    }
}

/// How far strategies plan ahead of the cap, to judge whether a rebalance pays: a plan may be
/// [`PLAN_AHEAD`] × `max_moves` long, and only its first `max_moves` moves are made now.
pub const PLAN_AHEAD: usize = 8;

/// The moves to make now out of `planned` (moves in the order planned, each with the
/// predicted maximum worker time after it): the prefix with the largest net gain
/// `(max_before − max_after) × remaining_steps − Σ migration_cost`, empty if no prefix gains
/// more than its cost, then cut to its first `view.max_moves` moves.
///
/// The prefix is judged whole, beyond the cap: when many workers are equally overloaded, no
/// short prefix lowers the maximum (another worker still holds it), yet the whole plan does;
/// its first moves are made now and the rest is planned again at the next rebalance. Ties go
/// to the shorter prefix.
pub fn best_prefix(view: &BalanceView<'_>, max_before: f64, planned: &[(Move, f64)]) -> Vec<Move> {
    let horizon = view.remaining_steps as f64;
    let mut cost = 0.0;
    let (mut best, mut best_net) = (0, 0.0);
    for (k, (m, max_after)) in planned.iter().enumerate() {
        cost += view.migration_cost[m.block as usize];
        let net = (max_before - max_after) * horizon - cost;
        if net > best_net {
            (best, best_net) = (k + 1, net);
        }
    }
    planned[..best.min(view.max_moves)]
        .iter()
        .map(|(m, _)| *m)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balance_strategy_by_name_knows_three_and_lists_them() {
        for name in STRATEGIES {
            assert_eq!(strategy_by_name(name).map(|s| s.name()), Ok(*name));
        }
        let err = strategy_by_name("greedy").err().map(|e| e.to_string());
        assert_eq!(
            err.as_deref(),
            Some("unknown load-balancing strategy `greedy`: expected one of runs, refine, none")
        );
    }
}

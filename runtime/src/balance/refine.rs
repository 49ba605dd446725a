//! The `refine` strategy: move few blocks from the most loaded worker to the least loaded
//! one, preferring blocks whose neighbours are already there.
//!
//! Each planned move takes the currently most loaded worker `a` and least loaded worker `z`
//! (kept in heaps, so a move costs O(log W + blocks of `a` × neighbours), never a scan of all
//! workers) and picks one block of `a` whose move lowers `max(time(a), time(z))`. To move the
//! fewest blocks, only blocks achieving at least half the best possible reduction qualify;
//! among those, the one with the most neighbours on `z` minus neighbours left on `a` wins
//! (fewer halos across workers), then the larger reduction, then the lower id. Planning
//! stops when no block of the most loaded worker can improve on the pair, at the cap, and
//! [`super::best_prefix`] keeps what pays for its migrations.
//!
//! Unlike `runs`, it works on any placement, but it does not keep runs contiguous.

use crate::actor::ActorId;

use super::strategy::{best_prefix, BalanceView, Move, Strategy, PLAN_AHEAD};
use super::times::WorkerTimes;

/// The `refine` strategy (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct Refine;

/// The blocks of each worker, with O(1) removal.
struct Members {
    of: Vec<Vec<ActorId>>,
    at: Vec<usize>,
}

impl Members {
    fn new(placement: &[u32], workers: u32) -> Self {
        let mut of = vec![Vec::new(); workers as usize];
        let mut at = vec![0; placement.len()];
        for (b, &w) in placement.iter().enumerate() {
            at[b] = of[w as usize].len();
            of[w as usize].push(b as ActorId);
        }
        Members { of, at }
    }

    fn shift(&mut self, block: ActorId, from: u32, to: u32) {
        let i = self.at[block as usize];
        let list = &mut self.of[from as usize];
        list.swap_remove(i);
        if let Some(&moved) = list.get(i) {
            self.at[moved as usize] = i;
        }
        self.at[block as usize] = self.of[to as usize].len();
        self.of[to as usize].push(block);
    }
}

impl Strategy for Refine {
    fn name(&self) -> &'static str {
        "refine"
    }

    fn plan(&mut self, v: &BalanceView<'_>) -> Vec<Move> {
        if v.workers < 2 || v.max_moves == 0 || v.remaining_steps == 0 {
            return Vec::new();
        }
        let mut placement = v.placement.to_vec();
        let mut members = Members::new(&placement, v.workers);
        let mut times = WorkerTimes::new(v.worker_times(&placement));
        let max_before = times.max().map_or(0.0, |(_, t)| t);
        let mut planned = Vec::new();
        let limit = v
            .max_moves
            .saturating_mul(PLAN_AHEAD)
            .min(4 * placement.len());
        while planned.len() < limit {
            let (Some((a, ta)), Some((z, tz))) = (times.max(), times.min()) else {
                break;
            };
            if a == z {
                break;
            }
            let pair = |b: ActorId| (ta - v.cost_on(b, a)).max(tz + v.cost_on(b, z));
            let best_reduction = members.of[a as usize]
                .iter()
                .map(|&b| ta - pair(b))
                .fold(0.0, f64::max);
            if best_reduction <= ta * 1e-12 {
                break;
            }
            let affinity = |b: ActorId| {
                v.neighbours[b as usize].iter().fold(0i64, |acc, &x| {
                    let w = placement[x as usize];
                    acc + i64::from(w == z) - i64::from(w == a)
                })
            };
            let chosen = members.of[a as usize]
                .iter()
                .copied()
                .filter(|&b| ta - pair(b) >= 0.5 * best_reduction)
                .map(|b| (affinity(b), ta - pair(b), b))
                .max_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(y.2.cmp(&x.2)));
            let Some((_, _, block)) = chosen else { break };
            times.add(a, -v.cost_on(block, a));
            times.add(z, v.cost_on(block, z));
            members.shift(block, a, z);
            placement[block as usize] = z;
            let m = Move {
                block,
                from: a,
                to: z,
            };
            planned.push((m, times.max().map_or(0.0, |(_, t)| t)));
        }
        // A block may have moved twice (a → z, later z → y): keep its first origin and last
        // destination, and drop round trips.
        let mut out = best_prefix(v, max_before, &planned);
        merge_repeated(&mut out);
        out
    }
}

/// Merges moves of the same block into one (first `from`, last `to`) at its first position,
/// dropping those that end where they started.
fn merge_repeated(moves: &mut Vec<Move>) {
    let mut first: std::collections::HashMap<ActorId, usize> = Default::default();
    let mut merged: Vec<Move> = Vec::with_capacity(moves.len());
    for m in moves.drain(..) {
        match first.get(&m.block) {
            Some(&i) => merged[i].to = m.to,
            None => {
                first.insert(m.block, merged.len());
                merged.push(m);
            }
        }
    }
    merged.retain(|m| m.from != m.to);
    *moves = merged;
}

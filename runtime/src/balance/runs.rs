//! The `runs` strategy (the default): each worker keeps one contiguous run of the Hilbert
//! order, and balancing moves run boundaries by shedding end blocks to the adjacent run.
//!
//! Consecutive blocks of a Hilbert curve are (mostly) face neighbours, so a contiguous run is
//! a compact piece of the domain and few halos cross workers; moving only run boundaries keeps
//! it so, and a moved block always goes to the worker next to it along the curve.
//!
//! How: the order of workers along the curve stays; the smallest achievable maximum run time
//! `T*` (each run timed at its worker's slowdown) is found by bisection. For a few target
//! times `T` between `T*` and the current maximum, target cuts are chosen, run by run, as
//! close to the current cuts as `T` allows (a looser `T` moves fewer blocks: reaching `T*`
//! exactly may shift every cut of a long curve); the target whose gain over the remaining
//! steps minus its migration cost is largest wins. Moves are
//! planned one block at a time, always from the currently most loaded run towards its target,
//! so a cap on moves stops at a useful intermediate state; [`super::best_prefix`] then keeps
//! what pays for its migrations.
//!
//! Limits: a placement whose workers are not contiguous runs of the order (e.g. one from a
//! hand-written file) is left alone (use `refine`), runs never become empty, and workers that
//! hold no block stay empty.

use crate::actor::ActorId;

use super::strategy::{best_prefix, BalanceView, Move, Strategy};
use super::times::WorkerTimes;

/// Bisection rounds for the target maximum run time.
const BISECTION_ROUNDS: usize = 64;

/// The `runs` strategy (see the module documentation).
#[derive(Debug, Clone, Copy, Default)]
pub struct Runs;

/// Prefix sums of non-negative costs along an order, and cut arithmetic on them.
struct Prefix(Vec<f64>);

impl Prefix {
    fn new(along: impl Iterator<Item = f64>) -> Self {
        let mut p = vec![0.0];
        let mut s = 0.0;
        for c in along {
            s += if c.is_finite() { c.max(0.0) } else { 0.0 };
            p.push(s);
        }
        Prefix(p)
    }

    fn len(&self) -> usize {
        self.0.len() - 1
    }

    fn sum(&self, from: usize, to: usize) -> f64 {
        self.0[to] - self.0[from]
    }

    /// The largest `end` with `sum(from, end) ≤ limit` (at least `from`).
    fn reach(&self, from: usize, limit: f64) -> usize {
        let base = self.0[from];
        from + self.0[from..].partition_point(|&x| x - base <= limit) - 1
    }

    /// The smallest `start ≤ to` with `sum(start, to) ≤ limit`.
    fn back(&self, to: usize, limit: f64) -> usize {
        let top = self.0[to];
        self.0[..=to].partition_point(|&x| top - x > limit)
    }
}

/// Slack on a time limit, against rounding.
fn slack(limit: f64) -> f64 {
    limit * (1.0 + 1e-12) + 1e-300
}

/// Whether runs `0..k` (slowdowns `s`) can cover the order, each non-empty, each ≤ `t`.
fn feasible(p: &Prefix, s: &[f64], t: f64) -> bool {
    let (n, k) = (p.len(), s.len());
    let mut pos = 0;
    for (j, &sj) in s.iter().enumerate() {
        let (min_end, max_end) = (pos + 1, n - (k - 1 - j));
        if min_end > max_end || p.sum(pos, min_end) * sj > slack(t) {
            return false;
        }
        pos = p.reach(pos, slack(t) / sj).clamp(min_end, max_end);
    }
    pos == n
}

/// The smallest largest run time (within bisection precision) of contiguous non-empty runs
/// with slowdowns `s` along `p`. Needs `n ≥ k ≥ 1`.
fn min_max_time(p: &Prefix, s: &[f64]) -> f64 {
    let total = p.sum(0, p.len());
    let smax = s.iter().copied().fold(1.0, f64::max);
    let mut hi = total * smax + 1e-300;
    let mut lo = total / s.iter().map(|x| 1.0 / x).sum::<f64>();
    for _ in 0..BISECTION_ROUNDS {
        if hi - lo <= 1e-12 * hi {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if feasible(p, s, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Cuts (`k + 1` of them, from 0 to n) with every run time at most `t` (a feasible time),
/// each cut as close to `current[j]` as that allows, run by run. Needs `n ≥ k ≥ 1`.
fn cuts_within(p: &Prefix, s: &[f64], current: &[usize], t: f64) -> Vec<usize> {
    let (n, k) = (p.len(), s.len());
    // Earliest cut j such that runs j..k can still cover the rest.
    let mut earliest = vec![0; k + 1];
    earliest[k] = n;
    for j in (1..k).rev() {
        earliest[j] = p
            .back(earliest[j + 1], slack(t) / s[j])
            .max(j)
            .min(earliest[j + 1] - 1);
    }
    let mut cuts = vec![0; k + 1];
    cuts[k] = n;
    for j in 1..k {
        let lower = earliest[j].max(cuts[j - 1] + 1);
        let upper = p
            .reach(cuts[j - 1], slack(t) / s[j - 1])
            .min(n - (k - j))
            .max(lower);
        cuts[j] = current[j].clamp(lower, upper);
    }
    cuts
}

/// Where between the best time `T*` and the current maximum the target time is tried: a
/// looser target moves fewer blocks.
const TARGET_FRACTIONS: [f64; 8] = [0.0, 0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.7];

/// The target cuts worth the most: for target times between the best achievable and the
/// current maximum `max_now`, the cuts as close to `current` as each allows, scored by
/// `(max_now − target) × remaining_steps − migration cost of the blocks that change run`.
fn target_cuts(
    v: &BalanceView<'_>,
    p: &Prefix,
    s: &[f64],
    current: &[usize],
    max_now: f64,
) -> Vec<usize> {
    let best = min_max_time(p, s).min(max_now);
    let mut chosen = (f64::NEG_INFINITY, current.to_vec());
    for f in TARGET_FRACTIONS {
        let t = best + f * (max_now - best);
        let cuts = cuts_within(p, s, current, t);
        let cost: f64 = cuts
            .iter()
            .zip(current)
            .flat_map(|(&a, &b)| a.min(b)..a.max(b))
            .map(|i| v.migration_cost[v.order[i] as usize])
            .sum();
        let net = (max_now - t) * v.remaining_steps as f64 - cost;
        if net > chosen.0 {
            chosen = (net, cuts);
        }
    }
    chosen.1
}

/// The worker of each block when `order` is cut into `workers` contiguous runs (worker `j`
/// gets run `j`) whose largest time `Σ cost × slowdown[j]` is the smallest possible; every
/// worker gets a block when there are at least as many blocks as workers. A starting
/// placement for `runs`.
///
/// Panics if `workers` is 0, `slowdown` has not `workers` entries or `order` is not a
/// permutation of `0..cost.len()`.
pub fn contiguous_placement(
    order: &[ActorId],
    cost: &[f64],
    slowdown: &[f64],
    workers: u32,
) -> Vec<u32> {
    assert!(workers > 0, "placement on 0 workers");
    assert_eq!(slowdown.len(), workers as usize, "one slowdown per worker");
    assert_eq!(order.len(), cost.len(), "one cost per block");
    let n = order.len();
    let k = (workers as usize).min(n.max(1));
    let p = Prefix::new(order.iter().map(|&b| cost[b as usize]));
    let even: Vec<usize> = (0..=k).map(|j| j * n / k).collect();
    let cuts = if n == 0 {
        even
    } else {
        let s = &slowdown[..k];
        cuts_within(&p, s, &even, min_max_time(&p, s))
    };
    let mut placement = vec![0; n];
    for (j, run) in cuts.windows(2).enumerate() {
        for &b in &order[run[0]..run[1]] {
            placement[b as usize] = j as u32;
        }
    }
    placement
}

impl Strategy for Runs {
    fn name(&self) -> &'static str {
        "runs"
    }

    fn plan(&mut self, v: &BalanceView<'_>) -> Vec<Move> {
        let n = v.order.len();
        if n == 0 || v.max_moves == 0 || v.remaining_steps == 0 {
            return Vec::new();
        }
        // The runs along the order: cut positions and the worker of each run.
        let mut cur = vec![0];
        let mut worker = vec![v.placement[v.order[0] as usize]];
        let mut seen = vec![false; v.workers as usize];
        seen[worker[0] as usize] = true;
        for (i, &b) in v.order.iter().enumerate().skip(1) {
            let w = v.placement[b as usize];
            if w != worker[worker.len() - 1] {
                if std::mem::replace(&mut seen[w as usize], true) {
                    tracing::debug!(
                        worker = w,
                        "placement is not contiguous runs: runs leaves it"
                    );
                    return Vec::new();
                }
                cur.push(i);
                worker.push(w);
            }
        }
        cur.push(n);
        let k = worker.len();
        if k < 2 {
            return Vec::new();
        }
        let s: Vec<f64> = worker.iter().map(|&w| v.slowdown[w as usize]).collect();
        let p = Prefix::new(v.order.iter().map(|&b| v.cost[b as usize]));
        let mut times =
            WorkerTimes::new((0..k).map(|j| p.sum(cur[j], cur[j + 1]) * s[j]).collect());
        let max_before = times.max().map_or(0.0, |(_, t)| t);
        let target = target_cuts(v, &p, &s, &cur, max_before);
        let mut planned = Vec::new();
        // Cuts only move towards their targets, so a block moves at most once: the whole
        // plan (at most n moves, O(log W) each) is judged, however far beyond the cap.
        while planned.len() < n {
            let Some((j, tj)) = times.max() else { break };
            let j = j as usize;
            let mut best: Option<(f64, usize, usize)> = None; // (pair max, cut index, to run)
            if j > 0 && cur[j] < target[j] && cur[j] + 1 < cur[j + 1] {
                let c = v.cost[v.order[cur[j]] as usize];
                best = Some((
                    (tj - c * s[j]).max(times.get(j as u32 - 1) + c * s[j - 1]),
                    j,
                    j - 1,
                ));
            }
            if j + 1 < k && cur[j + 1] > target[j + 1] && cur[j + 1] - 1 > cur[j] {
                let c = v.cost[v.order[cur[j + 1] - 1] as usize];
                let pair = (tj - c * s[j]).max(times.get(j as u32 + 1) + c * s[j + 1]);
                if best.is_none_or(|(b, _, _)| pair < b) {
                    best = Some((pair, j + 1, j + 1));
                }
            }
            let Some((_, cut, to)) = best else { break };
            let pos = if to < j { cur[cut] } else { cur[cut] - 1 };
            let block = v.order[pos];
            if to < j {
                cur[cut] += 1;
            } else {
                cur[cut] -= 1;
            }
            let c = v.cost[block as usize];
            times.add(j as u32, -c * s[j]);
            times.add(to as u32, c * s[to]);
            let m = Move {
                block,
                from: worker[j],
                to: worker[to],
            };
            planned.push((m, times.max().map_or(0.0, |(_, t)| t)));
        }
        best_prefix(v, max_before, &planned)
    }
}

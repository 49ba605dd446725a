//! What load balancing measures, and how it predicts the next window from the last ones.
//!
//! The coordinator gathers one [`WindowLoad`] per window of K steps: each block's compute
//! seconds over the window (time inside its `step`, on whatever worker ran it), its particle
//! and contact counts at the end of the window, and each worker's total compute seconds.
//!
//! A block's measured time is modelled as `intrinsic(b) × slowdown(w)`: the block's own cost
//! per step times the time multiplier of the worker `w` that ran it (1 for the fastest
//! worker, 2 for a worker at half speed, whether slower hardware or a shared node).
//! [`LoadModel`] separates the two from what it observes:
//!
//! - **slowdowns**, per window: the intrinsic cost is fitted as `a + b·particles + c·contacts`
//!   by least squares on the measured times divided by the current slowdown estimates; each
//!   worker's slowdown is then its blocks' measured time over their fitted cost, normalised so
//!   that the fastest worker is 1; a few alternations make the fit and the slowdowns agree.
//!   The fit needs particles and contacts to vary within workers (they do in a granular flow:
//!   blocks differ in fill), otherwise a slow worker and costly blocks cannot be told apart.
//!   The estimate used is the median of the last N windows' estimates per worker.
//! - **intrinsic costs**, per block: the median over the last N windows of the measured
//!   seconds per step divided by the slowdown of the worker that ran the block then.
//!
//! The prediction of block `b` on worker `w` for the next window is then
//! [`LoadModel::predict`] = `intrinsic(b) × slowdown(w)`, in seconds per step.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// Default number of recent windows whose median predicts the next one.
pub const DEFAULT_HISTORY: usize = 5;

/// Alternations between the cost fit and the slowdown estimates per window.
const FIT_ROUNDS: usize = 8;

/// What is measured over one window of steps, by block id and by worker id.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowLoad {
    /// Number of steps in the window (K, or fewer for the last window).
    pub steps: u64,
    /// Compute seconds of each block over the window, by block id.
    pub block_seconds: Vec<f64>,
    /// Particles owned by each block at the end of the window, by block id.
    pub particles: Vec<u64>,
    /// Contacts computed by each block at the end of the window, by block id.
    pub contacts: Vec<u64>,
    /// Total compute seconds of each worker over the window, by worker id.
    pub worker_seconds: Vec<f64>,
}

impl WindowLoad {
    /// A window of `steps` steps with every figure zero.
    pub fn zeroed(steps: u64, blocks: usize, workers: usize) -> Self {
        WindowLoad {
            steps,
            block_seconds: vec![0.0; blocks],
            particles: vec![0; blocks],
            contacts: vec![0; blocks],
            worker_seconds: vec![0.0; workers],
        }
    }

    /// Checks the figures against a run of `blocks` blocks on `workers` workers: one entry per
    /// block and per worker, at least one step, times finite and non-negative. The message
    /// names the first problem.
    pub fn validate(&self, blocks: usize, workers: usize) -> Result<(), String> {
        if self.steps == 0 {
            return Err("a window has at least one step, got steps = 0".into());
        }
        for (name, len) in [
            ("block_seconds", self.block_seconds.len()),
            ("particles", self.particles.len()),
            ("contacts", self.contacts.len()),
        ] {
            if len != blocks {
                return Err(format!(
                    "{name} has {len} entries, expected one per block ({blocks})"
                ));
            }
        }
        if self.worker_seconds.len() != workers {
            return Err(format!(
                "worker_seconds has {} entries, expected one per worker ({workers})",
                self.worker_seconds.len()
            ));
        }
        let bad = |v: &[f64]| v.iter().position(|t| !t.is_finite() || *t < 0.0);
        if let Some(b) = bad(&self.block_seconds) {
            return Err(format!(
                "block_seconds[{b}] = {} is not a time",
                self.block_seconds[b]
            ));
        }
        if let Some(w) = bad(&self.worker_seconds) {
            return Err(format!(
                "worker_seconds[{w}] = {} is not a time",
                self.worker_seconds[w]
            ));
        }
        Ok(())
    }
}

/// One observed window, kept for the medians.
#[derive(Debug, Clone)]
struct Observation {
    /// Measured seconds per step, by block.
    per_step: Vec<f64>,
    /// Worker that ran each block during the window.
    placement: Vec<u32>,
    /// That window's slowdown estimate per worker (NaN: the worker ran no block).
    slowdown: Vec<f64>,
}

/// Predicts each block's cost for the next window, and each worker's slowdown, from the last
/// N observed windows (see the module documentation for the model).
#[derive(Debug, Clone)]
pub struct LoadModel {
    history: usize,
    workers: usize,
    recent: VecDeque<Observation>,
    slowdown: Vec<f64>,
    intrinsic: Vec<f64>,
}

impl LoadModel {
    /// A model for `blocks` blocks on `workers` workers, predicting from the median of the
    /// last `history` windows (at least 1). Before any observation, every block costs 0 and
    /// every worker has slowdown 1.
    pub fn new(blocks: usize, workers: usize, history: usize) -> Self {
        LoadModel {
            history: history.max(1),
            workers,
            recent: VecDeque::new(),
            slowdown: vec![1.0; workers],
            intrinsic: vec![0.0; blocks],
        }
    }

    /// Number of windows observed so far.
    pub fn windows(&self) -> usize {
        self.recent.len()
    }

    /// Takes in one window's measurements, `placement[b]` being the worker that ran block `b`
    /// during that window.
    ///
    /// Panics if the lengths do not match the model's blocks and workers, or a worker is out
    /// of range (check input with [`WindowLoad::validate`] first).
    pub fn observe(&mut self, load: &WindowLoad, placement: &[u32]) {
        let blocks = self.intrinsic.len();
        assert_eq!(load.block_seconds.len(), blocks, "one time per block");
        assert_eq!(placement.len(), blocks, "one worker per block");
        assert!(
            placement.iter().all(|&w| (w as usize) < self.workers),
            "worker out of range"
        );
        let steps = load.steps.max(1) as f64;
        let per_step: Vec<f64> = load.block_seconds.iter().map(|t| t / steps).collect();
        let slowdown = fit_slowdowns(
            &per_step,
            &load.particles,
            &load.contacts,
            placement,
            self.workers,
        );
        if self.recent.len() == self.history {
            self.recent.pop_front();
        }
        self.recent.push_back(Observation {
            per_step,
            placement: placement.to_vec(),
            slowdown,
        });
        self.update();
    }

    /// Recomputes the pooled slowdowns and the per-block medians.
    fn update(&mut self) {
        let mut vals = Vec::with_capacity(self.recent.len());
        for w in 0..self.workers {
            vals.clear();
            vals.extend(
                self.recent
                    .iter()
                    .map(|o| o.slowdown[w])
                    .filter(|s| s.is_finite()),
            );
            self.slowdown[w] = if vals.is_empty() {
                1.0
            } else {
                median(&mut vals)
            };
        }
        let fastest = self.slowdown.iter().copied().fold(f64::INFINITY, f64::min);
        if fastest.is_finite() && fastest > 0.0 {
            self.slowdown.iter_mut().for_each(|s| *s /= fastest);
        }
        for (b, cost) in self.intrinsic.iter_mut().enumerate() {
            vals.clear();
            vals.extend(
                self.recent
                    .iter()
                    .map(|o| o.per_step[b] / self.slowdown[o.placement[b] as usize]),
            );
            *cost = median(&mut vals);
        }
    }

    /// Each worker's time multiplier (the fastest is 1), by worker id.
    pub fn slowdowns(&self) -> &[f64] {
        &self.slowdown
    }

    /// Each block's predicted cost per step on a worker of slowdown 1, in seconds, by block.
    pub fn intrinsic_costs(&self) -> &[f64] {
        &self.intrinsic
    }

    /// Predicted seconds per step of block `block` if worker `worker` runs it.
    ///
    /// Panics if either is out of range.
    pub fn predict(&self, block: usize, worker: usize) -> f64 {
        self.intrinsic[block] * self.slowdown[worker]
    }
}

/// Median of `v` (the mean of the middle two for an even length; 0 when empty). Reorders `v`.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One window's slowdown per worker (NaN for workers without blocks), fastest = 1: alternates
/// a least-squares fit of `seconds / slowdown ≈ a + b·particles + c·contacts` with
/// `slowdown(w) = Σ measured / Σ fitted` over the blocks of `w`.
fn fit_slowdowns(
    per_step: &[f64],
    particles: &[u64],
    contacts: &[u64],
    placement: &[u32],
    workers: usize,
) -> Vec<f64> {
    let n = per_step.len();
    let mean = |v: &[u64]| (v.iter().map(|&x| x as f64).sum::<f64>() / n.max(1) as f64).max(1.0);
    // Features scaled to a mean of about 1, for a well-conditioned fit.
    let (mp, mc) = (mean(particles), mean(contacts));
    let features = |b: usize| [1.0, particles[b] as f64 / mp, contacts[b] as f64 / mc];
    let mut slowdown = vec![1.0; workers];
    let mut fitted = vec![0.0; n];
    for _ in 0..FIT_ROUNDS {
        let mut ata = [[0.0f64; 3]; 3];
        let mut aty = [0.0f64; 3];
        for b in 0..n {
            let x = features(b);
            let y = per_step[b] / slowdown[placement[b] as usize];
            for i in 0..3 {
                aty[i] += x[i] * y;
                for j in 0..3 {
                    ata[i][j] += x[i] * x[j];
                }
            }
        }
        let theta = solve3(ata, aty);
        let floor = per_step.iter().copied().fold(0.0, f64::max) * 1e-6;
        for (b, f) in fitted.iter_mut().enumerate() {
            let x = features(b);
            *f = (theta[0] * x[0] + theta[1] * x[1] + theta[2] * x[2]).max(floor);
        }
        let mut measured = vec![0.0; workers];
        let mut model = vec![0.0; workers];
        for b in 0..n {
            let w = placement[b] as usize;
            measured[w] += per_step[b];
            model[w] += fitted[b];
        }
        for w in 0..workers {
            slowdown[w] = if model[w] > 0.0 {
                measured[w] / model[w]
            } else {
                f64::NAN
            };
        }
        let fastest = slowdown
            .iter()
            .copied()
            .filter(|s| s.is_finite() && *s > 0.0)
            .fold(f64::INFINITY, f64::min);
        if !fastest.is_finite() {
            return vec![f64::NAN; workers];
        }
        // Workers without blocks (no estimate) count as 1 in the next round's division, which
        // none of their blocks takes part in anyway.
        for s in &mut slowdown {
            *s = if s.is_finite() && *s > 0.0 {
                *s / fastest
            } else {
                1.0
            };
        }
    }
    // Workers without blocks have no estimate.
    let mut has = vec![false; workers];
    placement.iter().for_each(|&w| has[w as usize] = true);
    slowdown
        .iter()
        .zip(&has)
        .map(|(&s, &h)| if h { s } else { f64::NAN })
        .collect()
}

/// Solves the 3×3 system `a·x = y` (symmetric, positive semi-definite) by Gaussian elimination
/// with partial pivoting, after a tiny ridge; a singular direction gets 0.
fn solve3(mut a: [[f64; 3]; 3], mut y: [f64; 3]) -> [f64; 3] {
    let trace = a[0][0] + a[1][1] + a[2][2];
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += 1e-9 * trace.max(f64::MIN_POSITIVE);
    }
    for col in 0..3 {
        let pivot = (col..3)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        a.swap(col, pivot);
        y.swap(col, pivot);
        if a[col][col].abs() < 1e-300 {
            continue;
        }
        for row in col + 1..3 {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col];
            for (x, p) in a[row].iter_mut().zip(pivot_row).skip(col) {
                *x -= f * p;
            }
            y[row] -= f * y[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        if a[row][row].abs() < 1e-300 {
            continue;
        }
        let s: f64 = (row + 1..3).map(|k| a[row][k] * x[k]).sum();
        x[row] = (y[row] - s) / a[row][row];
    }
    x
}

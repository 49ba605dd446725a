//! Offline replay of a recorded history with any strategy and any number of workers.
//!
//! [`replay`] runs the load balancing of a whole run window by window without running the
//! physics: each block's cost per step in window `i` is the recorded one with the recorded
//! worker's slowdown divided out (estimated by a [`LoadModel`] over the record), times the
//! slowdown of the simulated worker that holds it. To simulate more blocks than were recorded,
//! the recorded grid is tiled ([`super::tile`]: 16 blocks × 625 = 10 000) with the tiled grid's
//! neighbour relations.
//!
//! Per window, a simulated coordinator sees what a real one would — the measured block
//! seconds, particles and contacts — feeds its own [`LoadModel`], and asks the strategy for
//! moves, which apply from the next window on (so predictions lag by one window, as in a
//! run). The predicted time of a window is that of its most loaded worker (the dataflow step
//! time, communication ignored) plus the migrations made after it. The first window starts
//! from [`super::contiguous_placement`] of its costs, as a Hilbert placement would; the same
//! placement never rebalanced gives the static figures.

use crate::actor::ActorId;

use super::grid::{grid_neighbours, tile};
use super::history::History;
use super::load::{LoadModel, WindowLoad, DEFAULT_HISTORY};
use super::runs::contiguous_placement;
use super::strategy::{BalanceView, Strategy};

/// Seconds per migrated block when neither the configuration nor the record gives one.
pub const DEFAULT_MIGRATION_SECONDS: f64 = 0.01;

/// Default cap on moves per rebalance in replays.
pub const DEFAULT_MAX_MOVES: usize = 256;

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Number of simulated workers.
    pub workers: u32,
    /// Tiling of the recorded grid along x, y, z (`[1, 1, 1]`: as recorded).
    pub scale: [u32; 3],
    /// Windows in the load model's median.
    pub history: usize,
    /// Cap on moves per rebalance.
    pub max_moves: usize,
    /// Seconds per migrated block; `None`: the record's mean, else
    /// [`DEFAULT_MIGRATION_SECONDS`].
    pub migration_seconds: Option<f64>,
    /// Simulated slow workers: (worker, time multiplier ≥ 1); the others run at 1.
    pub slowdowns: Vec<(u32, f64)>,
}

impl SimConfig {
    /// Replay on `workers` workers, grid as recorded, defaults otherwise.
    pub fn new(workers: u32) -> Self {
        SimConfig {
            workers,
            scale: [1, 1, 1],
            history: DEFAULT_HISTORY,
            max_moves: DEFAULT_MAX_MOVES,
            migration_seconds: None,
            slowdowns: Vec::new(),
        }
    }
}

/// One replayed window.
#[derive(Debug, Clone, PartialEq)]
pub struct SimWindow {
    /// First step.
    pub first_step: u64,
    /// Steps.
    pub steps: u64,
    /// Predicted seconds of the most loaded worker over the window.
    pub max_seconds: f64,
    /// Mean worker seconds over the window.
    pub mean_seconds: f64,
    /// `max / mean` of the placement that ran the window (1 is perfect balance).
    pub imbalance: f64,
    /// `max / mean` of the static placement in the same window.
    pub static_imbalance: f64,
    /// Blocks moved after the window.
    pub moves: usize,
    /// Seconds those migrations cost.
    pub migration_seconds: f64,
}

/// What a replay predicts.
#[derive(Debug, Clone, PartialEq)]
pub struct SimReport {
    /// The strategy's name.
    pub strategy: &'static str,
    /// Simulated blocks.
    pub blocks: usize,
    /// Simulated workers.
    pub workers: u32,
    /// Per window.
    pub windows: Vec<SimWindow>,
    /// Predicted run time with the strategy: Σ window maxima + migrations, in seconds.
    pub predicted_seconds: f64,
    /// Predicted run time of the static placement.
    pub static_seconds: f64,
    /// Blocks moved in all.
    pub moves: usize,
    /// Mean over windows of the imbalance with the strategy.
    pub mean_imbalance: f64,
    /// Mean over windows of the imbalance of the static placement.
    pub mean_static_imbalance: f64,
}

/// Why a replay cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    /// The configuration does not fit the history.
    #[error("lb-sim: {0}")]
    Config(String),
    /// The strategy returned an impossible move (a bug in the strategy).
    #[error("lb-sim: strategy {0} moved block {1} from worker {2}, where it is not")]
    BadMove(&'static str, ActorId, u32),
}

/// Per-worker seconds, max and mean of `cost_per_step` under `placement`.
fn window_times(cost: &[f64], slow: &[f64], placement: &[u32], steps: f64) -> (Vec<f64>, f64, f64) {
    let mut t = vec![0.0; slow.len()];
    for (b, &w) in placement.iter().enumerate() {
        t[w as usize] += cost[b] * slow[w as usize] * steps;
    }
    let max = t.iter().copied().fold(0.0, f64::max);
    let mean = t.iter().sum::<f64>() / t.len().max(1) as f64;
    (t, max, mean)
}

fn ratio(max: f64, mean: f64) -> f64 {
    if mean > 0.0 {
        max / mean
    } else {
        1.0
    }
}

/// Replays `history` with `strategy` as configured; `order` is the Hilbert order of the
/// tiled grid (`tile(history.header.blocks, config.scale).0`), computed by the caller.
pub fn replay(
    history: &History,
    strategy: &mut dyn Strategy,
    config: &SimConfig,
    order: &[ActorId],
) -> Result<SimReport, SimError> {
    let h = &history.header;
    if config.workers == 0 {
        return Err(SimError::Config("0 workers".into()));
    }
    if config.scale.contains(&0) {
        return Err(SimError::Config(format!(
            "block scale {:?} has a 0",
            config.scale
        )));
    }
    let tiled_count = h
        .blocks
        .iter()
        .zip(config.scale)
        .map(|(&d, s)| u64::from(d) * u64::from(s));
    if tiled_count.product::<u64>() > u64::from(u32::MAX) {
        return Err(SimError::Config(format!(
            "{:?} × {:?}: too many blocks",
            h.blocks, config.scale
        )));
    }
    let (dims, source) = tile(h.blocks, config.scale);
    let n = source.len();
    let mut seen = vec![false; n];
    if order.len() != n
        || !order
            .iter()
            .all(|&b| (b as usize) < n && !std::mem::replace(&mut seen[b as usize], true))
    {
        return Err(SimError::Config(format!(
            "the order is not a permutation of the {n} blocks of {dims:?}"
        )));
    }
    let w = config.workers as usize;
    let mut slow = vec![1.0; w];
    for &(worker, f) in &config.slowdowns {
        if worker as usize >= w || !(f.is_finite() && f > 0.0) {
            return Err(SimError::Config(format!(
                "slowdown {f} of worker {worker}: needs a worker in 0..{w} and a factor > 0"
            )));
        }
        slow[worker as usize] = f;
    }
    let neighbours = grid_neighbours(dims);
    let per_block = config
        .migration_seconds
        .or_else(|| history.mean_migration_seconds())
        .unwrap_or(DEFAULT_MIGRATION_SECONDS);
    let migration = vec![per_block; n];
    let end = history.end_step();
    let mut recorded = LoadModel::new(h.block_count(), h.workers as usize, config.history);
    let mut model = LoadModel::new(n, w, config.history);
    let mut placement: Vec<u32> = Vec::new();
    let mut fixed: Vec<u32> = Vec::new();
    let mut windows = Vec::with_capacity(history.windows.len());
    let (mut total, mut static_total) = (0.0, 0.0);
    for (i, rec) in history.windows.iter().enumerate() {
        rec.load
            .validate(h.block_count(), h.workers as usize)
            .map_err(|e| SimError::Config(format!("window {i}: {e}")))?;
        if rec.placement.len() != h.block_count() || rec.placement.iter().any(|&x| x >= h.workers) {
            return Err(SimError::Config(format!(
                "window {i}: placement does not fit the header"
            )));
        }
        recorded.observe(&rec.load, &rec.placement);
        let rs = recorded.slowdowns();
        let steps = rec.load.steps as f64;
        let src_cost: Vec<f64> = (0..h.block_count())
            .map(|b| rec.load.block_seconds[b] / steps / rs[rec.placement[b] as usize])
            .collect();
        let cost: Vec<f64> = source.iter().map(|&s| src_cost[s as usize]).collect();
        if i == 0 {
            placement = contiguous_placement(order, &cost, &vec![1.0; w], config.workers);
            fixed.clone_from(&placement);
        }
        let (worker_seconds, max, mean) = window_times(&cost, &slow, &placement, steps);
        let (_, smax, smean) = window_times(&cost, &slow, &fixed, steps);
        let load = WindowLoad {
            steps: rec.load.steps,
            block_seconds: (0..n)
                .map(|b| cost[b] * slow[placement[b] as usize] * steps)
                .collect(),
            particles: source
                .iter()
                .map(|&s| rec.load.particles[s as usize])
                .collect(),
            contacts: source
                .iter()
                .map(|&s| rec.load.contacts[s as usize])
                .collect(),
            worker_seconds,
        };
        model.observe(&load, &placement);
        let view = BalanceView {
            workers: config.workers,
            placement: &placement,
            order,
            cost: model.intrinsic_costs(),
            slowdown: model.slowdowns(),
            neighbours: &neighbours,
            remaining_steps: end.saturating_sub(rec.first_step + rec.load.steps),
            migration_cost: &migration,
            max_moves: config.max_moves,
        };
        let moves = strategy.plan(&view);
        let mut spent = 0.0;
        for m in moves.iter().take(config.max_moves) {
            let b = m.block as usize;
            if b >= n || placement[b] != m.from || m.to as usize >= w {
                return Err(SimError::BadMove(strategy.name(), m.block, m.from));
            }
            placement[b] = m.to;
            spent += migration[b];
        }
        total += max + spent;
        static_total += smax;
        windows.push(SimWindow {
            first_step: rec.first_step,
            steps: rec.load.steps,
            max_seconds: max,
            mean_seconds: mean,
            imbalance: ratio(max, mean),
            static_imbalance: ratio(smax, smean),
            moves: moves.len().min(config.max_moves),
            migration_seconds: spent,
        });
    }
    let count = windows.len().max(1) as f64;
    Ok(SimReport {
        strategy: strategy.name(),
        blocks: n,
        workers: config.workers,
        predicted_seconds: total,
        static_seconds: static_total,
        moves: windows.iter().map(|x| x.moves).sum(),
        mean_imbalance: windows.iter().map(|x| x.imbalance).sum::<f64>() / count,
        mean_static_imbalance: windows.iter().map(|x| x.static_imbalance).sum::<f64>() / count,
        windows,
    })
}

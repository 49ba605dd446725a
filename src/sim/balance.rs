//! Dynamic load balancing of a distributed run: between segments of `every` steps the
//! coordinator measures each block's compute time, feeds the runtime's load model, asks the
//! chosen strategy for moves, and returns the new placement; the runtime migrates the
//! blocks. Optionally every window is recorded for `grainflow lb-sim` and `plot lb`.
//!
//! Particle and contact counts per block come from the statistics reports the reducer
//! sees (the latest statistics step of the window), so the model can tell a heavy block
//! from a slow worker.

use std::fs::File;
use std::io::LineWriter;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use grainflow_runtime::balance::{
    grid_neighbours, strategy_by_name, BalanceView, HistoryHeader, HistoryWriter, LoadModel, Move,
    Strategy, WindowLoad, WindowRecord, DEFAULT_HISTORY,
};
use grainflow_runtime::dist::{Rebalance, SegmentLoads};

use super::placement::hilbert_order;

/// How a distributed run balances its load.
#[derive(Debug, Clone, PartialEq)]
pub struct BalanceSetup {
    /// Strategy: `runs`, `refine`, `none`, or `rotate` (moves every block every window, to
    /// exercise migration).
    pub strategy: String,
    /// Steps per window (a rebalance may happen between windows).
    pub every: u64,
    /// Record the history (JSON lines) to this file.
    pub history: Option<PathBuf>,
    /// At most this many blocks move per rebalance (`None`: a quarter of the blocks).
    pub max_moves: Option<usize>,
}

/// Strategy names `--balance` accepts.
pub const BALANCE_STRATEGIES: &[&str] = &["runs", "refine", "none", "rotate"];

/// Why load balancing cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum BalanceError {
    /// Unknown strategy name.
    #[error("unknown load-balancing strategy `{0}`: expected one of runs, refine, none, rotate")]
    Strategy(String),
    /// `every` is zero.
    #[error("--balance-every 0: a window needs at least one step")]
    Window,
    /// The history file cannot be created.
    #[error("{path}: cannot create the load-balancing history: {source}")]
    History {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// The latest particle and contact counts of each block, shared by the reducer (which
/// writes them) and the rebalance callback (which reads them).
pub(super) type Counts = Arc<Mutex<Vec<(u64, u64)>>>;

/// Estimated seconds to migrate a block of `particles` particles (pack, relay, unpack: a
/// few hundred bytes per particle through the coordinator), until measured figures exist.
fn migration_estimate(particles: u64) -> f64 {
    2e-3 + 4e-7 * particles as f64
}

/// Rotates every block to the next worker: a strategy for testing migration.
struct Rotate;

impl Strategy for Rotate {
    fn name(&self) -> &'static str {
        "rotate"
    }

    fn plan(&mut self, view: &BalanceView<'_>) -> Vec<Move> {
        view.placement
            .iter()
            .enumerate()
            .map(|(b, &from)| Move {
                block: b as u32,
                from,
                to: (from + 1) % view.workers,
            })
            .collect()
    }
}

/// Builds the rebalance callback of a run of `steps` steps on `workers` workers over a
/// `dims` block grid, and the counts the reducer must keep up to date.
pub(super) fn rebalancer(
    setup: &BalanceSetup,
    dims: [u32; 3],
    workers: usize,
    steps: u64,
) -> Result<(Rebalance, Counts), BalanceError> {
    if setup.every == 0 {
        return Err(BalanceError::Window);
    }
    let mut strategy: Box<dyn Strategy> = match setup.strategy.as_str() {
        "rotate" => Box::new(Rotate),
        name => strategy_by_name(name).map_err(|_| BalanceError::Strategy(name.into()))?,
    };
    let blocks = dims.iter().map(|&d| d as usize).product::<usize>();
    let counts: Counts = Arc::new(Mutex::new(vec![(0, 0); blocks]));
    let mut history = match &setup.history {
        None => None,
        Some(path) => {
            let file = File::create(path).map_err(|source| BalanceError::History {
                path: path.clone(),
                source,
            })?;
            let header = HistoryHeader::new(dims, workers as u32);
            let writer = HistoryWriter::new(LineWriter::new(file), &header).map_err(|source| {
                BalanceError::History {
                    path: path.clone(),
                    source,
                }
            })?;
            Some((path.clone(), writer))
        }
    };
    let mut model = LoadModel::new(blocks, workers, DEFAULT_HISTORY);
    let neighbours = grid_neighbours(dims);
    let order = hilbert_order(dims);
    let max_moves = setup.max_moves.unwrap_or(blocks / 4).max(1);
    let shared = counts.clone();
    let callback = move |loads: &SegmentLoads| -> Option<Vec<u32>> {
        let window = loads.steps.end.saturating_sub(loads.steps.start).max(1);
        let mut load = WindowLoad::zeroed(window, blocks, workers);
        {
            let counts = shared.lock().unwrap_or_else(PoisonError::into_inner);
            for (b, &(p, c)) in counts.iter().enumerate().take(blocks) {
                load.particles[b] = p;
                load.contacts[b] = c;
            }
        }
        for a in &loads.actors {
            let (b, w) = (a.id as usize, a.worker as usize);
            if b < blocks && w < workers {
                load.block_seconds[b] += a.compute.as_secs_f64();
                load.worker_seconds[w] += a.compute.as_secs_f64();
            }
        }
        model.observe(&load, &loads.placement);
        let migration_cost: Vec<f64> = load
            .particles
            .iter()
            .map(|&p| migration_estimate(p))
            .collect();
        let view = BalanceView {
            workers: workers as u32,
            placement: &loads.placement,
            order: &order,
            cost: model.intrinsic_costs(),
            slowdown: model.slowdowns(),
            neighbours: &neighbours,
            remaining_steps: steps.saturating_sub(loads.steps.end),
            migration_cost: &migration_cost,
            max_moves,
        };
        let moves = if view.remaining_steps == 0 {
            Vec::new()
        } else {
            strategy.plan(&view)
        };
        let mut placement = loads.placement.clone();
        for m in &moves {
            if let Some(slot) = placement.get_mut(m.block as usize) {
                *slot = m.to;
            }
        }
        if !moves.is_empty() {
            tracing::info!(
                epoch = loads.epoch,
                at = loads.steps.end,
                moves = moves.len(),
                strategy = strategy.name(),
                "rebalancing"
            );
        }
        let mut failed = false;
        if let Some((path, writer)) = history.as_mut() {
            let record = WindowRecord {
                first_step: loads.steps.start,
                migration_seconds: moves
                    .iter()
                    .map(|m| migration_cost[m.block as usize])
                    .collect(),
                load,
                placement: loads.placement.clone(),
                moves: moves.clone(),
            };
            if let Err(e) = writer.window(&record) {
                tracing::error!(file = %path.display(), "cannot record the load-balancing history: {e}");
                failed = true;
            }
        }
        if failed {
            history = None;
        }
        (!moves.is_empty()).then_some(placement)
    };
    Ok((Box::new(callback), counts))
}

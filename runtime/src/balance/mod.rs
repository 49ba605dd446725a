//! Dynamic load balancing by moving whole block actors between workers.
//!
//! Block boundaries never move: over-decomposition gives each worker many actors, and load is
//! balanced by migrating some of them. This module is the part that needs no network: what is
//! measured, how the next window is predicted, which actors to move, the record of a run and
//! its offline replay. The coordinator drives it once per window of K steps:
//!
//! 1. gather a [`WindowLoad`] (each actor's compute seconds over the window, its particle and
//!    contact counts, each worker's total) and the placement that ran the window;
//! 2. [`LoadModel::observe`] it; the model predicts each actor's cost per step (median of the
//!    last N windows) and each worker's slowdown;
//! 3. build a [`BalanceView`] (placement, Hilbert order, predicted costs, slowdowns,
//!    neighbours, remaining steps, migration cost per actor, cap) and ask the
//!    [`Strategy`] for [`Move`]s, which already pay for their migrations;
//! 4. migrate them at the next step boundary, measure each migration's seconds, and append a
//!    [`WindowRecord`] to the [`HistoryWriter`].
//!
//! A tour, one concept per file:
//! - `load`: [`WindowLoad`] and [`LoadModel`];
//! - `strategy`: the [`Strategy`] trait, [`BalanceView`], [`Move`], [`strategy_by_name`],
//!   [`best_prefix`] (the gain-versus-migration test) and [`NoBalancing`];
//! - `runs`: [`Runs`], contiguous Hilbert runs with moving boundaries (the default), and
//!   [`contiguous_placement`];
//! - `refine`: [`Refine`], few moves from the most to the least loaded worker;
//! - `times`: per-worker times with O(log W) max and min, for the strategies;
//! - `grid`: block ids, neighbours, tiling a grid into a larger one;
//! - `history`: the JSON-lines record ([`History`], [`read_history`], [`HistoryWriter`]);
//! - `sim`: [`replay`] of a record with any strategy on any number of workers;
//! - `synthetic`: [`synthetic_pour`], a made-up record for trying the tools.

mod grid;
mod history;
mod load;
mod refine;
mod runs;
mod sim;
mod strategy;
mod synthetic;
mod times;

pub use grid::{block_count, block_id, coords, grid_neighbours, snake_order, tile};
pub use history::{
    parse_history, read_history, write_history, History, HistoryError, HistoryHeader,
    HistoryWriter, WindowRecord, HISTORY_FORMAT, HISTORY_VERSION,
};
pub use load::{LoadModel, WindowLoad, DEFAULT_HISTORY};
pub use refine::Refine;
pub use runs::{contiguous_placement, Runs};
pub use sim::{
    replay, SimConfig, SimError, SimReport, SimWindow, DEFAULT_MAX_MOVES, DEFAULT_MIGRATION_SECONDS,
};
pub use strategy::{
    best_prefix, strategy_by_name, BalanceView, Move, NoBalancing, Strategy, UnknownStrategy,
    DEFAULT_STRATEGY, PLAN_AHEAD, STRATEGIES,
};
pub use synthetic::{synthetic_pour, PourSpec};

//! A synthetic load-balancing history, to try `lb-sim` and the load plot without a
//! distributed run.
//!
//! [`synthetic_pour`] makes up a pour: a loose cloud of particles falls into a box, so the
//! particles (and even more the contacts) collect in the bottom layer of blocks and heap up in
//! the middle, while one worker may run slower than the others. Block costs follow
//! `overhead + per_particle·particles + per_contact·contacts` with a few per cent of
//! deterministic noise, and the history is "recorded" by running the real [`LoadModel`] and
//! the given strategy on it, so it holds moves and migration times like a real record.

use crate::actor::ActorId;

use super::grid::{block_count, coords};
use super::history::{History, HistoryHeader, WindowRecord};
use super::load::{LoadModel, WindowLoad, DEFAULT_HISTORY};
use super::runs::contiguous_placement;
use super::strategy::{BalanceView, Strategy};

/// What to make up.
#[derive(Debug, Clone, PartialEq)]
pub struct PourSpec {
    /// Block grid (z is up; layer 0 is the bottom).
    pub dims: [u32; 3],
    /// Workers of the made-up run.
    pub workers: u32,
    /// Number of windows.
    pub windows: usize,
    /// Steps per window.
    pub steps_per_window: u64,
    /// Particles in the box.
    pub particles: u64,
    /// A slow worker and its time multiplier, if any.
    pub slow_worker: Option<(u32, f64)>,
    /// Seconds a migration takes (±10 %).
    pub migration_seconds: f64,
    /// Cap on moves per rebalance.
    pub max_moves: usize,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for PourSpec {
    /// 4×2×2 blocks on 2 workers, worker 1 at slowdown 2, 60 windows of 50 steps, 20 000
    /// particles.
    fn default() -> Self {
        PourSpec {
            dims: [4, 2, 2],
            workers: 2,
            windows: 60,
            steps_per_window: 50,
            particles: 20_000,
            slow_worker: Some((1, 2.0)),
            migration_seconds: 0.02,
            max_moves: 4,
            seed: 1,
        }
    }
}

/// Compute seconds per step of an empty block, per particle and per contact.
const OVERHEAD: f64 = 2e-5;
const PER_PARTICLE: f64 = 2e-7;
const PER_CONTACT: f64 = 4e-7;

/// A deterministic number in [-1, 1) from a key (splitmix64).
fn noise(seed: u64, key: u64) -> f64 {
    let mut z = seed.wrapping_add(key.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Particles and contacts of every block at progress `f` in [0, 1] of the pour.
fn pour_state(spec: &PourSpec, f: f64) -> (Vec<u64>, Vec<u64>) {
    let dims = spec.dims;
    let n = block_count(dims);
    // How settled the heap is: 0 while the cloud is loose, 1 once everything has landed.
    let g = {
        let x = (f / 0.7).clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    };
    let weight: Vec<f64> = (0..n as ActorId)
        .map(|b| {
            let c = coords(dims, b);
            let z = f64::from(c[2]) / f64::from(dims[2]);
            let settled_z = (-3.0 * z).exp();
            let mid = |i: usize| {
                let half = f64::from(dims[i]) / 2.0;
                1.0 - ((f64::from(c[i]) + 0.5 - half).abs() / half)
            };
            let heap = 1.0 + 0.8 * g * (mid(0) + mid(1));
            ((1.0 - g) + g * settled_z) * heap
        })
        .collect();
    let sum: f64 = weight.iter().sum();
    let particles: Vec<u64> = weight
        .iter()
        .map(|w| (spec.particles as f64 * w / sum).round() as u64)
        .collect();
    let contacts = particles
        .iter()
        .enumerate()
        .map(|(b, &p)| {
            let bottom = if coords(dims, b as ActorId)[2] == 0 {
                1.0
            } else {
                0.4
            };
            (p as f64 * (0.2 + 2.8 * g * bottom)).round() as u64
        })
        .collect();
    (particles, contacts)
}

/// A made-up pour history (see the module documentation), balanced by `strategy` along
/// `order` (a Hilbert order of `spec.dims`, computed by the caller).
///
/// Panics if `order` is not a permutation of the blocks or `spec.workers` is 0.
pub fn synthetic_pour(spec: &PourSpec, order: &[ActorId], strategy: &mut dyn Strategy) -> History {
    let n = block_count(spec.dims);
    let w = spec.workers as usize;
    assert_eq!(order.len(), n, "one order entry per block");
    let mut slow = vec![1.0; w];
    if let Some((worker, f)) = spec.slow_worker {
        slow[worker as usize] = f;
    }
    let neighbours = super::grid::grid_neighbours(spec.dims);
    let migration = vec![spec.migration_seconds; n];
    let end = spec.windows as u64 * spec.steps_per_window;
    let (p0, _) = pour_state(spec, 0.0);
    let initial: Vec<f64> = p0
        .iter()
        .map(|&p| OVERHEAD + PER_PARTICLE * p as f64)
        .collect();
    let mut placement = contiguous_placement(order, &initial, &vec![1.0; w], spec.workers);
    let mut model = LoadModel::new(n, w, DEFAULT_HISTORY);
    let mut windows = Vec::with_capacity(spec.windows);
    for i in 0..spec.windows {
        let first_step = i as u64 * spec.steps_per_window;
        let f = i as f64 / (spec.windows.max(2) - 1) as f64;
        let (particles, contacts) = pour_state(spec, f);
        let steps = spec.steps_per_window.max(1);
        let mut load = WindowLoad::zeroed(steps, n, w);
        for b in 0..n {
            let cost =
                OVERHEAD + PER_PARTICLE * particles[b] as f64 + PER_CONTACT * contacts[b] as f64;
            let jitter = 1.0 + 0.03 * noise(spec.seed, (i * n + b) as u64);
            let t = cost * slow[placement[b] as usize] * steps as f64 * jitter;
            load.block_seconds[b] = t;
            load.worker_seconds[placement[b] as usize] += t;
        }
        load.particles = particles;
        load.contacts = contacts;
        model.observe(&load, &placement);
        let view = BalanceView {
            workers: spec.workers,
            placement: &placement,
            order,
            cost: model.intrinsic_costs(),
            slowdown: model.slowdowns(),
            neighbours: &neighbours,
            remaining_steps: end - first_step - steps,
            migration_cost: &migration,
            max_moves: spec.max_moves,
        };
        let moves = strategy.plan(&view);
        let migration_seconds = moves
            .iter()
            .map(|m| {
                spec.migration_seconds
                    * (1.0 + 0.1 * noise(spec.seed ^ 0xabc, u64::from(m.block) + first_step))
            })
            .collect();
        let record = WindowRecord {
            first_step,
            load,
            placement: placement.clone(),
            moves: moves.clone(),
            migration_seconds,
        };
        for m in &moves {
            placement[m.block as usize] = m.to;
        }
        windows.push(record);
    }
    History {
        header: HistoryHeader::new(spec.dims, spec.workers),
        windows,
    }
}

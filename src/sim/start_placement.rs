//! The placement a distributed run starts with, from the blocks' particle counts: their
//! estimated loads, the worker of each block (Hilbert runs or the user's file), the
//! estimated imbalance and each worker's interior share.
//!
//! One function for the run ([`super::distributed`]) and for `grainflow check --workers`,
//! which previews it from the scene alone, so that what the check prints is what the run
//! will do.

use std::path::Path;

use super::placement;
use super::{Plan, SimError};
use crate::block::BlockGrid;
use crate::scene::Scene;

/// How the blocks are shared among the workers at the start of a distributed run.
#[derive(Debug, Clone, PartialEq)]
pub struct StartPlacement {
    /// Estimated cost of each block, by id: its particles plus a fixed overhead that makes
    /// empty blocks cost something.
    pub loads: Vec<f64>,
    /// The worker of each block, by id.
    pub placement: Vec<u32>,
    /// Max over mean estimated worker load ([`placement::imbalance`]).
    pub imbalance: f64,
    /// Per worker, the share of its estimated load in blocks with no neighbour on another
    /// worker ([`placement::interior_shares`]).
    pub interior: Vec<f64>,
}

impl StartPlacement {
    /// The placement of blocks of grid `dims` owning `owned[b]` particles each, with
    /// neighbours `neighbours[b]`, on `workers` workers: along the Hilbert curve, or as
    /// `file` says.
    pub fn new<N: AsRef<[u32]>>(
        dims: [u32; 3],
        owned: &[usize],
        neighbours: &[N],
        workers: u32,
        file: Option<&Path>,
    ) -> Result<StartPlacement, SimError> {
        let loads: Vec<f64> = owned.iter().map(|&n| 64.0 + n as f64).collect();
        let placement = match file {
            Some(path) => placement::read_placement_file(path, loads.len(), workers)?,
            None => placement::hilbert_placement(dims, &loads, workers),
        };
        let imbalance = placement::imbalance(&loads, &placement, workers);
        let interior = placement::interior_shares(&loads, &placement, workers, neighbours);
        Ok(StartPlacement {
            loads,
            placement,
            imbalance,
            interior,
        })
    }

    /// The placement a fresh distributed run of `scene`, planned as `plan`, starts with on
    /// `workers` workers (without building the blocks).
    pub fn preview(
        scene: &Scene,
        plan: &Plan,
        workers: u32,
        file: Option<&Path>,
    ) -> Result<StartPlacement, SimError> {
        let grid = BlockGrid::new(scene.domain_min, scene.domain_max, plan.blocks);
        let mut owned = vec![0usize; grid.len()];
        for &x in &scene.particles.x {
            owned[grid.owner_of(x) as usize] += 1;
        }
        let neighbours: Vec<Vec<u32>> =
            (0..grid.len() as u32).map(|b| grid.neighbours(b)).collect();
        StartPlacement::new(plan.blocks, &owned, &neighbours, workers, file)
    }

    /// Per worker: its blocks and its share of the estimated load.
    pub fn per_worker(&self) -> Vec<(usize, f64)> {
        let total: f64 = self.loads.iter().sum();
        // One interior share per worker.
        let mut out = vec![(0usize, 0.0f64); self.interior.len()];
        for (&w, &l) in self.placement.iter().zip(&self.loads) {
            if let Some(slot) = out.get_mut(w as usize) {
                slot.0 += 1;
                slot.1 += l / total.max(f64::MIN_POSITIVE);
            }
        }
        out
    }
}

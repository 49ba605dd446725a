//! What a block reports to the run's reducer: statistics partial sums, and whether it wrote
//! its output piece. Reports cross the network in distributed runs, so they stay small: the
//! particles of an output frame are written by the block itself, never shipped.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::output::ExactSum;

/// Partial sums of one block's owned particles at one step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BlockStats {
    /// The energies summed exactly: the `f64` energy fields are their values, so totals
    /// combined from any decomposition have the same bits.
    pub energy: EnergySums,
    /// Owned particles.
    pub particles: u64,
    /// Translational kinetic energy ½ m v² (J).
    pub ke_translational: f64,
    /// Rotational kinetic energy ½ I ω² (J).
    pub ke_rotational: f64,
    /// Gravitational potential energy −m g·(x − domain min) (J).
    pub potential: f64,
    /// Particle–particle contacts (each counted once, by the owner of its lower-id particle).
    pub contacts: u64,
    /// Particle–wall contacts.
    pub wall_contacts: u64,
    /// Largest overlap / smaller radius over this block's contacts.
    pub max_overlap_ratio: f64,
    /// The fastest owned particle: (id, speed in m/s); the lower id among equals.
    pub fastest: (u64, f64),
    /// Per region of the scene's `[[output.regions]]`, in file order: its particles.
    pub regions: Vec<RegionSums>,
    /// Per sink of the scene's `[[sinks]]`, in file order: the particles removed since the
    /// run's start (before this step).
    pub removed: Vec<RegionSums>,
    /// Per inlet of the scene's `[[inlets]]`, in file order: the particles it added since
    /// the run's start (this step's included).
    pub inserted: Vec<RegionSums>,
}

/// The particles whose centres lie in one region: how many and their mass, summed exactly
/// (so totals from any decomposition have the same bits).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RegionSums {
    /// Particles.
    pub count: u64,
    /// Their mass (kg).
    pub mass: ExactSum,
}

impl RegionSums {
    /// Adds another block's sums.
    pub fn merge(&mut self, other: &RegionSums) {
        self.count += other.count;
        self.mass.merge(&other.mass);
    }
}

/// Exact sums of the energies of [`BlockStats`] (see [`ExactSum`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergySums {
    /// ½ m v² (J).
    pub translational: ExactSum,
    /// ½ I ω² (J).
    pub rotational: ExactSum,
    /// −m g·(x − domain min) (J).
    pub potential: ExactSum,
}

impl EnergySums {
    /// Adds another block's sums.
    pub fn merge(&mut self, other: &EnergySums) {
        self.translational.merge(&other.translational);
        self.rotational.merge(&other.rotational);
        self.potential.merge(&other.potential);
    }
}

impl BlockStats {
    /// Sets the `f64` energy fields from the exact sums.
    pub fn settle_energies(&mut self) {
        self.ke_translational = self.energy.translational.value();
        self.ke_rotational = self.energy.rotational.value();
        self.potential = self.energy.potential.value();
    }

    /// Keeps the faster of `self.fastest` and `(id, speed)`, the lower id among equals.
    pub fn note_speed(&mut self, id: u64, speed: f64) {
        let (best_id, best) = self.fastest;
        if speed > best || (speed == best && id < best_id) {
            self.fastest = (id, speed);
        }
    }
}

/// One block's owned particles at one output step (for VTK pieces).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BlockFrame {
    /// Global ids.
    pub id: Vec<u64>,
    /// Positions (m).
    pub x: Vec<DVec3>,
    /// Velocities v(n) (m/s).
    pub v: Vec<DVec3>,
    /// Angular velocities ω(n) (rad/s).
    pub omega: Vec<DVec3>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// Material indices (the scene's materials in file order).
    pub material: Vec<u16>,
    /// Total contact force (N), gravity excluded.
    pub force: Vec<DVec3>,
}

/// A block's report for one step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BlockReport {
    /// Statistics, on statistics steps.
    pub stats: Option<BlockStats>,
    /// The block wrote its VTK piece of this step (see `crate::output::vtk::piece_file`).
    pub wrote_piece: bool,
    /// The time step this report is for (actor steps differ with multi-stage integrators).
    pub time_step: u64,
    /// Simulated time (s).
    pub time: f64,
}

/// What the integration observed at one step: statistics and the output frame, when due.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Observation {
    pub(crate) stats: Option<BlockStats>,
    pub(crate) frame: Option<BlockFrame>,
    /// The time step observed.
    pub(crate) time_step: u64,
    /// Simulated time (s).
    pub(crate) time: f64,
}

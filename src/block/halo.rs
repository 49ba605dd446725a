//! Messages between neighbouring blocks: ghosts (halo) and hand-offs.
//!
//! Every step a block sends each neighbour one [`HaloMsg`]. Between exchanges the ghost part
//! is an [`GhostPayload::Update`]: positions, velocities and angular velocities only, as
//! contiguous arrays in the order of the last full set. After the sender's owned set changed
//! it is a [`GhostPayload::Full`] set (ids, radii, masses, materials too), and particles that
//! crossed into the receiver travel as hand-offs together with their contact history.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::particles::ParticleState;

/// Contact history of one particle pair, keyed by the ordered global ids (lower first).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairHistory<H> {
    /// Lower global id.
    pub lo: u64,
    /// Higher global id.
    pub hi: u64,
    /// The law's history.
    pub history: H,
}

/// Contact history of one particle–wall-face contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallHistory<H> {
    /// Particle global id.
    pub id: u64,
    /// Wall face index.
    pub face: u16,
    /// The law's history.
    pub history: H,
}

/// A full ghost set: everything the receiver needs to compute contacts with these particles.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GhostSet {
    /// Global ids.
    pub id: Vec<u64>,
    /// Radii (m).
    pub radius: Vec<f64>,
    /// 1 / mass (1/kg).
    pub inv_mass: Vec<f64>,
    /// Material indices.
    pub material: Vec<u16>,
    /// Positions (m).
    pub x: Vec<DVec3>,
    /// Velocities (m/s).
    pub v: Vec<DVec3>,
    /// Angular velocities (rad/s).
    pub omega: Vec<DVec3>,
}

/// The ghost part of a halo message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum GhostPayload {
    /// A new ghost set, replacing the previous one from this sender.
    Full(GhostSet),
    /// New kinematics for the previous set, same order and length.
    Update {
        /// Positions (m).
        x: Vec<DVec3>,
        /// Velocities (m/s).
        v: Vec<DVec3>,
        /// Angular velocities (rad/s); empty when the scene has no rotation.
        omega: Vec<DVec3>,
    },
}

/// One step's message from a block to one neighbour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HaloMsg<H> {
    /// Particles that now belong to the receiver.
    pub arrivals: Vec<ParticleState>,
    /// Contact history of the arrivals' particle contacts.
    pub pair_history: Vec<PairHistory<H>>,
    /// Contact history of the arrivals' wall contacts.
    pub wall_history: Vec<WallHistory<H>>,
    /// Ghosts for the receiver.
    pub ghosts: GhostPayload,
}

impl<H> HaloMsg<H> {
    /// Whether this message changes the receiver's particle layout (arrivals or a new
    /// ghost set), which forces a neighbour-list rebuild there.
    pub fn is_structural(&self) -> bool {
        !self.arrivals.is_empty() || matches!(self.ghosts, GhostPayload::Full(_))
    }
}

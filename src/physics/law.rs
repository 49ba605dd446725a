//! The common interface of contact laws: what the force kernel hands a law for one contact
//! and what it gets back.
//!
//! A law is chosen once per run from the scene ([`super::ModelSpec`]) and the kernel is
//! monomorphised over it, so no branch on the model is taken per contact.
//!
//! Conventions (those of LAMMPS' granular pair styles):
//! - for a particle pair, `i` is the particle with the lower global id and `j` the other; for
//!   a wall contact, `i` is the particle and `j` the wall;
//! - `n` is the unit vector from `j`'s centre (or the wall's contact point) to `i`'s centre;
//! - the returned force acts on `i`; `j` receives its opposite.

use glam::DVec3;
use serde::{de::DeserializeOwned, Serialize};

/// Geometry and kinematics of one contact, computed by the kernel before the law is called.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactKinematics {
    /// Unit normal from `j` to `i`.
    pub n: DVec3,
    /// Overlap δ = r_i + r_j − |x_i − x_j| (m), > 0 in contact.
    pub overlap: f64,
    /// Distance between centres (m); for a wall, the distance from the centre to the wall.
    pub distance: f64,
    /// Effective radius R* = r_i r_j / (r_i + r_j) (m); r_i for a wall.
    pub r_eff: f64,
    /// Effective mass m* = m_i m_j / (m_i + m_j) (kg); m_i for a wall.
    pub m_eff: f64,
    /// Relative velocity of the centres, v_i − v_j (m/s).
    pub v_rel: DVec3,
    /// Radius-weighted angular velocity sum r_i ω_i + r_j ω_j (m/s); r_i ω_i for a wall.
    pub w_lever: DVec3,
    /// Relative angular velocity ω_i − ω_j (rad/s), used by rolling resistance; ω_i for a
    /// wall.
    pub w_rel: DVec3,
    /// Whether `j` is a wall (the geometry of the contact area differs).
    pub wall: bool,
}

impl ContactKinematics {
    /// Normal component of the relative velocity, (v_i − v_j)·n (m/s); negative while the
    /// bodies approach.
    #[inline(always)]
    pub fn vn(&self) -> f64 {
        self.v_rel.dot(self.n)
    }

    /// Relative tangential (slip) velocity at the contact point (m/s):
    /// (v_rel − (v_rel·n) n) + n × (r_i ω_i + r_j ω_j).
    #[inline(always)]
    pub fn slip_velocity(&self) -> DVec3 {
        let vt = self.v_rel - self.n * self.vn();
        vt + self.n.cross(self.w_lever)
    }
}

/// Result of a law for one contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// Force on `i` (N); `j` receives −`force`.
    pub force: DVec3,
    /// Lever of the tangential force, n × Ft (N): the torque on `i` is −r_i · lever and on
    /// `j` is −r_j · lever (N·m).
    pub lever: DVec3,
    /// Rolling-resistance torque on `i` (N·m); `j` receives −`rolling`.
    pub rolling: DVec3,
    /// Magnitude of the repulsive normal force (N), elastic and damping, without a
    /// cohesion's attraction: what the Coulomb and rolling limits see.
    pub normal_magnitude: f64,
}

/// A contact law: a normal, damping, tangential and rolling sub-model composed.
///
/// `History` is the per-contact state carried from step to step (tangential spring,
/// rolling spring); it is `()`-sized when the law has none, so frictionless scenes pay for no
/// history. `History::default()` is the state of a fresh contact.
///
/// A law is plain data (its coefficient tables) and serialisable, so a block carries it when
/// it migrates.
pub trait ContactLaw:
    Send + Sync + Clone + std::fmt::Debug + Serialize + DeserializeOwned + 'static
{
    /// Per-contact history; `Default` is a fresh contact.
    type History: Copy
        + Default
        + PartialEq
        + std::fmt::Debug
        + Serialize
        + DeserializeOwned
        + Send
        + Sync
        + 'static;
    /// Whether contacts produce torques (tangential or rolling terms present); when false the
    /// kernel skips rotation entirely.
    const ROTATES: bool;
    /// Whether `ContactForce::rolling` may be non-zero.
    const ROLLS: bool;
    /// Whether `History` carries information (false for `()`-like history).
    const HAS_HISTORY: bool;

    /// Computes the force of one contact between material `mi` (of `i`) and `mj` (of `j`,
    /// a particle or wall material), updating its history. `dt` is the time step (s).
    fn force(
        &self,
        mi: u16,
        mj: u16,
        k: &ContactKinematics,
        history: &mut Self::History,
        dt: f64,
    ) -> ContactForce;

    /// A human-readable name of the composed law, e.g. `hooke + history + constant-torque`.
    fn describe(&self) -> String;
}

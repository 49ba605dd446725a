//! The five sub-model slots a contact law is composed of — normal, damping, tangential,
//! rolling, cohesion — as small traits (after LAMMPS' `granular_model.h` slots).
//!
//! Each sub-model declares:
//! - its per-material-pair coefficients (`Coeffs`) and the mixing rule that builds them from
//!   two [`MaterialProps`] (`mix`), evaluated once per run into a
//!   [`PairTable`](super::PairTable);
//! - its per-contact history (`History`, `()` when absent, so it costs nothing);
//! - its contribution to the critical time step (`time_step_bound`).
//!
//! [`Composed`](super::Composed) calls them in the order of LAMMPS' `calculate_forces`:
//! normal, damping, Coulomb limit, tangential, rolling, then the cohesion's attraction;
//! absent slots (`PRESENT == false`) are skipped at compile time.

use std::fmt::Debug;

use glam::DVec3;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

use super::law::ContactKinematics;
use super::spec::MaterialProps;
use super::timestep::{CriticalStep, PairBound};

/// What the normal sub-model computed for one contact, handed to the later slots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalState {
    /// Elastic (spring) part of the normal force (N), ≥ 0 for δ ≥ 0.
    pub elastic: f64,
    /// Secant stiffness F_el/δ (N/m): `kn` for Hooke, 4/3 E* sqrt(R*δ) for Hertz. Used by the
    /// rolling spring.
    pub stiffness: f64,
    /// Tangent stiffness dF_el/dδ (N/m): `kn` for Hooke, Sn = 2 E* sqrt(R*δ) for Hertz. Used
    /// by the damping.
    pub tangent_stiffness: f64,
    /// sqrt(R* δ) (m), the Hertz contact radius; 0 for Hooke (unused).
    pub contact_radius: f64,
}

/// Everything the tangential and rolling slots see of one contact.
#[derive(Debug, Clone, Copy)]
pub struct ContactState<'a> {
    /// The contact's kinematics.
    pub kin: &'a ContactKinematics,
    /// Output of the normal slot.
    pub normal: NormalState,
    /// Normal damping coefficient c (kg/s), F_d = −c vn.
    pub damping: f64,
    /// Total normal force (N), elastic + damping, along n (positive = repulsive). Not
    /// clipped at zero; the Coulomb and rolling limits use its absolute value, as LAMMPS'
    /// `fabs(ccel*r)` does.
    pub normal_force: f64,
    /// Time step (s).
    pub dt: f64,
}

/// Bounds every coefficient type satisfies.
pub trait Coefficients: Copy + Debug + PartialEq + Send + Sync + 'static {}
impl<T: Copy + Debug + PartialEq + Send + Sync + 'static> Coefficients for T {}

/// Bounds every history type satisfies (those of `ContactLaw::History`).
pub trait HistoryState:
    Copy + Default + PartialEq + Debug + Serialize + DeserializeOwned + Send + Sync + 'static
{
}
impl<T> HistoryState for T where
    T: Copy + Default + PartialEq + Debug + Serialize + DeserializeOwned + Send + Sync + 'static
{
}

/// Normal elastic sub-model (slot 1).
pub trait Normal: Send + Sync + 'static {
    /// Mixed per-pair coefficients.
    type Coeffs: Coefficients;
    /// Keyword, e.g. `hooke`.
    const NAME: &'static str;
    /// Mixing rule: the coefficients of a contact between materials `a` and `b`.
    fn mix(a: &MaterialProps, b: &MaterialProps) -> Self::Coeffs;
    /// The elastic normal force and stiffnesses at the contact's overlap.
    fn elastic(c: &Self::Coeffs, k: &ContactKinematics) -> NormalState;
    /// The stiffness (N/m) if it does not depend on the overlap (linear law), else `None`.
    fn linear_stiffness(c: &Self::Coeffs) -> Option<f64>;
    /// This sub-model's bound on the time step for one material pair, if it has one.
    fn time_step_bound(c: &Self::Coeffs, pair: &PairBound<'_>) -> Option<CriticalStep>;
    /// The elastic force as a power law F = coefficient · δ^exponent of the overlap, for
    /// a pair of effective radius `r_eff` (m): what the adaptive time step needs to predict
    /// how deep an impact goes and how stiff the contact then is.
    fn force_law(c: &Self::Coeffs, r_eff: f64) -> PowerLaw;
}

/// A power law `coefficient · δ^exponent` of the normal overlap δ (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerLaw {
    /// Coefficient (units such that the law gives N or N/m).
    pub coefficient: f64,
    /// Exponent of the overlap.
    pub exponent: f64,
}

impl PowerLaw {
    /// The law's value at overlap `delta` (m); δ⁰ = 1 even at δ = 0.
    pub fn at(&self, delta: f64) -> f64 {
        self.coefficient * delta.max(0.0).powf(self.exponent)
    }

    /// The derivative law d/dδ (for a force law: the tangent stiffness).
    pub fn derivative(&self) -> PowerLaw {
        PowerLaw {
            coefficient: self.coefficient * self.exponent,
            exponent: self.exponent - 1.0,
        }
    }
}

/// Normal damping sub-model (slot 2): F_d = −c vn.
pub trait Damping: Send + Sync + 'static {
    /// Mixed per-pair coefficients.
    type Coeffs: Coefficients;
    /// Keyword, e.g. `viscous`.
    const NAME: &'static str;
    /// Mixing rule.
    fn mix(a: &MaterialProps, b: &MaterialProps) -> Self::Coeffs;
    /// Damping coefficient c (kg/s) for the normal state `s` and effective mass `m_eff` (kg).
    fn coefficient(c: &Self::Coeffs, s: &NormalState, m_eff: f64) -> f64;
    /// Damping ratio ζ (dimensionless) of the linearised oscillator, for time-step bounds.
    fn damping_ratio(c: &Self::Coeffs) -> f64;
}

/// Tangential sub-model (slot 4; slot 3, the Coulomb limit μ|Fn|, is computed inside it
/// from [`ContactState::normal_force`]).
pub trait Tangential: Send + Sync + 'static {
    /// Mixed per-pair coefficients.
    type Coeffs: Coefficients;
    /// Per-contact history (`()` when absent).
    type History: HistoryState;
    /// Keyword, e.g. `cundall-strack`.
    const NAME: &'static str;
    /// Whether this slot is filled (false for [`NoTangential`](super::tangential::NoTangential)).
    const PRESENT: bool;
    /// Mixing rule.
    fn mix(a: &MaterialProps, b: &MaterialProps) -> Self::Coeffs;
    /// The tangential force on `i` (N), updating the history.
    fn force(c: &Self::Coeffs, s: &ContactState<'_>, h: &mut Self::History) -> DVec3;
    /// This sub-model's bound on the time step for one material pair, if it has one.
    fn time_step_bound(c: &Self::Coeffs, pair: &PairBound<'_>) -> Option<CriticalStep>;
}

/// Rolling-resistance sub-model (slot 5).
pub trait Rolling: Send + Sync + 'static {
    /// Mixed per-pair coefficients.
    type Coeffs: Coefficients;
    /// Per-contact history (`()` when absent).
    type History: HistoryState;
    /// Keyword, e.g. `epsd`.
    const NAME: &'static str;
    /// Whether this slot is filled (false for [`NoRolling`](super::rolling::NoRolling)).
    const PRESENT: bool;
    /// Mixing rule.
    fn mix(a: &MaterialProps, b: &MaterialProps) -> Self::Coeffs;
    /// The rolling-resistance torque on `i` (N·m), updating the history.
    fn torque(c: &Self::Coeffs, s: &ContactState<'_>, h: &mut Self::History) -> DVec3;
    /// This sub-model's bound on the time step for one material pair, if it has one.
    fn time_step_bound(c: &Self::Coeffs, pair: &PairBound<'_>) -> Option<CriticalStep>;
}

/// Cohesion sub-model (slot 6): an attractive normal force while the bodies overlap.
pub trait Cohesion: Send + Sync + 'static {
    /// Mixed per-pair coefficients.
    type Coeffs: Coefficients;
    /// Keyword, e.g. `sjkr`.
    const NAME: &'static str;
    /// Whether this slot is filled (false for [`NoCohesion`](super::cohesion::NoCohesion)).
    const PRESENT: bool;
    /// Mixing rule.
    fn mix(a: &MaterialProps, b: &MaterialProps) -> Self::Coeffs;
    /// The magnitude (N, ≥ 0) of the force pulling the two bodies together.
    fn attraction(c: &Self::Coeffs, k: &ContactKinematics) -> f64;
    /// The attraction per unit overlap (N/m) at small overlaps, for a pair of effective
    /// radius `r_eff` (m): what the adaptive time step adds to an impact's energy balance.
    fn attraction_per_overlap(c: &Self::Coeffs, r_eff: f64) -> f64;
}

/// Component of `v` in the tangent plane of the unit normal `n`: v − (v·n) n.
#[inline]
pub fn tangent_part(v: DVec3, n: DVec3) -> DVec3 {
    v - n * v.dot(n)
}

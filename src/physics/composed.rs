//! [`Composed`]: a [`ContactLaw`] assembled from one sub-model per slot.
//!
//! The force of one contact is computed in the order of LAMMPS' `calculate_forces`:
//! 1. normal spring F_el ([`Normal::elastic`]);
//! 2. damping c, total normal force Fn = F_el − c vn (not clipped at zero, LAMMPS' default:
//!    near the end of a damped contact Fn is slightly attractive; clipping would change the
//!    realised restitution and break the comparison with LAMMPS);
//! 3. Coulomb limit μ|Fn| and 4. tangential force, if the tangential slot is present;
//! 5. rolling torque, if the rolling slot is present;
//! 6. cohesion: an attraction added to the normal force, if the cohesion slot is present.
//!    The Coulomb and rolling limits do not see it (see [`super::cohesion`]).
//!
//! Absent slots are `PRESENT == false` constants, so their code is removed at compile time.

use std::marker::PhantomData;
use std::sync::Arc;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::cohesion::NoCohesion;
use super::law::{ContactForce, ContactKinematics, ContactLaw};
use super::spec::MaterialProps;
use super::submodel::{Cohesion, ContactState, Damping, Normal, Rolling, Tangential};
use super::table::{Models, PairTable};

/// Per-contact history of a composed law: the tangential and rolling slots' histories.
/// Zero-sized when neither slot keeps any.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ComposedHistory<TH, RH> {
    /// Tangential history (ξ, m), `()` when absent.
    pub tangential: TH,
    /// Rolling history (spring torque, N·m), `()` when absent.
    pub rolling: RH,
}

/// A contact law made of a normal spring `N`, a damping `D`, a tangential model `T`, a
/// rolling model `R` and a cohesion model `C` (none by default), holding the per-pair coefficient table (shared, cheap to clone).
///
/// It serialises as the material list it was built from (the table is rebuilt on
/// deserialisation), so a migrating block carries its law.
pub struct Composed<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion = NoCohesion> {
    table: Arc<PairTable<N, D, T, R, C>>,
    materials: Arc<Vec<MaterialProps>>,
    _models: Models<N, D, T, R, C>,
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Composed<N, D, T, R, C> {
    /// Builds the law and its coefficient table from the scene's materials.
    pub fn new(materials: &[MaterialProps]) -> Self {
        Composed {
            table: Arc::new(PairTable::new(materials)),
            materials: Arc::new(materials.to_vec()),
            _models: PhantomData,
        }
    }

    /// The mixed coefficient table.
    pub fn table(&self) -> &PairTable<N, D, T, R, C> {
        &self.table
    }

    /// `normal + damping + tangential + rolling` keywords, e.g.
    /// `hooke + viscous + cundall-strack + none`, then `+ cohesion` when present (e.g.
    /// `+ sjkr`).
    pub fn name() -> String {
        let base = format!("{} + {} + {} + {}", N::NAME, D::NAME, T::NAME, R::NAME);
        if C::PRESENT {
            format!("{base} + {}", C::NAME)
        } else {
            base
        }
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Clone
    for Composed<N, D, T, R, C>
{
    fn clone(&self) -> Self {
        Composed {
            table: Arc::clone(&self.table),
            materials: Arc::clone(&self.materials),
            _models: PhantomData,
        }
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Serialize
    for Composed<N, D, T, R, C>
{
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.materials.as_slice().serialize(s)
    }
}

impl<'de, N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> Deserialize<'de>
    for Composed<N, D, T, R, C>
{
    fn deserialize<De: serde::Deserializer<'de>>(d: De) -> Result<Self, De::Error> {
        let materials = Vec::<MaterialProps>::deserialize(d)?;
        Ok(Composed::new(&materials))
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> std::fmt::Debug
    for Composed<N, D, T, R, C>
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Composed")
            .field("name", &Self::name())
            .field("table", &self.table)
            .finish()
    }
}

impl<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion> ContactLaw
    for Composed<N, D, T, R, C>
{
    type History = ComposedHistory<T::History, R::History>;
    const ROTATES: bool = T::PRESENT || R::PRESENT;
    const ROLLS: bool = R::PRESENT;
    const HAS_HISTORY: bool = std::mem::size_of::<Self::History>() > 0;

    #[inline(always)]
    fn force(
        &self,
        mi: u16,
        mj: u16,
        k: &ContactKinematics,
        history: &mut Self::History,
        dt: f64,
    ) -> ContactForce {
        let pc = self.table.get(mi, mj);
        let normal = N::elastic(&pc.normal, k);
        let damping = D::coefficient(&pc.damping, &normal, k.m_eff);
        let normal_force = normal.elastic - damping * k.vn();
        let fnv = k.n * normal_force;
        let mut out = ContactForce {
            force: fnv,
            lever: DVec3::ZERO,
            rolling: DVec3::ZERO,
            normal_magnitude: normal_force.abs(),
        };
        if T::PRESENT || R::PRESENT {
            let s = ContactState {
                kin: k,
                normal,
                damping,
                normal_force,
                dt,
            };
            if T::PRESENT {
                let ft = T::force(&pc.tangential, &s, &mut history.tangential);
                out.force = fnv + ft;
                out.lever = k.n.cross(ft);
            }
            if R::PRESENT {
                out.rolling = R::torque(&pc.rolling, &s, &mut history.rolling);
            }
        }
        if C::PRESENT {
            let pull = C::attraction(&pc.cohesion, k);
            if pull != 0.0 {
                out.force -= k.n * pull;
            }
        }
        out
    }

    fn describe(&self) -> String {
        Self::name()
    }
}

//! Plain-data description of the physics a scene asks for: material properties and the
//! choice of contact sub-models. The scene parser fills these; [`crate::physics`] turns them
//! into coefficient tables and a monomorphised contact law.

use serde::{Deserialize, Serialize};

/// Properties of one material, as given in a scene (SI units).
///
/// Which fields matter depends on the contact law: `kn`/`kt` for the linear law, `young` and
/// `poisson` for Hertz–Mindlin. Unused fields keep their defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MaterialProps {
    /// Density, kg/m³ (> 0).
    pub density: f64,
    /// Young's modulus E, Pa (> 0), for Hertz–Mindlin.
    pub young: f64,
    /// Poisson's ratio ν, in (-1, 0.5), for Hertz–Mindlin.
    pub poisson: f64,
    /// Normal coefficient of restitution e, in (0, 1].
    pub restitution: f64,
    /// Coulomb friction coefficient μ (≥ 0); 0 makes the tangential law vanish.
    pub friction: f64,
    /// Rolling friction coefficient μr (≥ 0, dimensionless): the rolling torque is limited
    /// to μr · R* · |Fn|.
    pub rolling_friction: f64,
    /// Normal spring stiffness kn, N/m (> 0), for the linear law.
    pub kn: f64,
    /// Tangential spring stiffness kt, N/m (> 0), for the linear law; defaults to 2/7 kn.
    pub kt: f64,
    /// Tangential damping as a fraction of the normal damping coefficient, in [0, 1]
    /// (LAMMPS' gammat / gamman); default 0.5.
    pub tangential_damping_ratio: f64,
    /// Cohesion energy density k (J/m³, ≥ 0) of the simplified JKR model: a contact of
    /// area A pulls its bodies together with k·A. 0 (the default) is a dry material.
    pub cohesion_energy_density: f64,
}

impl Default for MaterialProps {
    fn default() -> Self {
        MaterialProps {
            density: 2500.0,
            young: 1.0e7,
            poisson: 0.3,
            restitution: 0.9,
            friction: 0.5,
            rolling_friction: 0.0,
            kn: 2000.0,
            kt: 2000.0 * 2.0 / 7.0,
            tangential_damping_ratio: 0.5,
            cohesion_energy_density: 0.0,
        }
    }
}

/// Normal contact sub-model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NormalModel {
    /// Linear spring–dashpot (Hooke), `kn` per material.
    Hooke,
    /// Hertz with restitution-based damping, `young` and `poisson` per material.
    Hertz,
}

/// Tangential contact sub-model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TangentialModel {
    /// No tangential force (frictionless scene): no history, no rotation from contacts.
    None,
    /// Tangential spring with history (Cundall–Strack / Mindlin), Coulomb limit μ|Fn|.
    History,
}

/// Rolling resistance sub-model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RollingModel {
    /// No rolling resistance.
    None,
    /// Constant torque μr R* |Fn| opposing the relative rolling velocity.
    ConstantTorque,
    /// Elastic–plastic spring–dashpot (EPSD): a rolling spring with history, limited to
    /// μr R* |Fn|.
    ElasticPlastic,
}

/// Cohesion sub-model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CohesionModel {
    /// Dry contacts.
    None,
    /// Simplified JKR: an attractive normal force k·A while in contact, A the contact area.
    Sjkr,
}

/// The contact model a scene selected, sub-model by sub-model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// Normal sub-model.
    pub normal: NormalModel,
    /// Tangential sub-model.
    pub tangential: TangentialModel,
    /// Rolling sub-model.
    pub rolling: RollingModel,
    /// Cohesion sub-model.
    pub cohesion: CohesionModel,
}

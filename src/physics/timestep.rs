//! The critical time step of a scene's contact law, from its sub-models' bounds.
//!
//! Each sub-model declares a bound for one material-pair configuration
//! ([`PairBound`]): the lightest and smallest particles of each particle material
//! ([`ParticleExtent`]) meeting either a particle of the other material or a wall made of
//! it (any material may be a wall's, so both are checked). The critical step is the
//! smallest bound; the caller multiplies it by a safety fraction.
//!
//! - Linear law (Hooke, Cundall–Strack, EPSD): velocity-Verlet (central-difference)
//!   stability of the damped oscillator x'' + 2ζω0 x' + ω0² x = 0,
//!   dt ≤ (2/ω0)(sqrt(1+ζ²) − ζ) (Belytschko, Liu & Moran, *Nonlinear Finite Elements for
//!   Continua and Structures*, 2000, §6.2), i.e. 2 sqrt(m*/k) undamped, for the normal
//!   (k = kn), tangential (k = 3.5 kt, see
//!   [`CundallStrack`](super::tangential::CundallStrack)) and rolling modes.
//! - Hertz: the Rayleigh step π R sqrt(ρ/G)/(0.1631 ν + 0.8766), G = E/(2(1+ν)), of each
//!   particle material at its smallest radius (Li, Xu & Thornton 2005, Powder Technol.
//!   160:219; Thornton & Randall 1988). It is a wave-propagation time, not a stability
//!   limit: 10–30 % of it is the usual choice.

use std::fmt;

use super::dispatch::{visit_sub_models, SubModelVisitor};
use super::spec::{MaterialProps, ModelSpec};
use super::submodel::{Cohesion, Damping, Normal, Rolling, Tangential};
use super::table::PairTable;

/// Size of the smallest particles of one material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleExtent {
    /// Smallest radius (m) of the material's particles.
    pub min_radius: f64,
    /// Smallest mass (kg) of the material's particles.
    pub min_mass: f64,
}

impl ParticleExtent {
    /// Moment of inertia of a solid sphere of mass `min_mass` and radius `min_radius`,
    /// 2/5 m r² (kg·m²).
    pub fn min_inertia(&self) -> f64 {
        0.4 * self.min_mass * self.min_radius * self.min_radius
    }
}

/// A time-step bound (s) and the reason for it (which sub-model, pair and formula).
#[derive(Debug, Clone, PartialEq)]
pub struct CriticalStep {
    /// The bound (s); `f64::INFINITY` when nothing bounds the step.
    pub dt: f64,
    /// What produced it, e.g. `hooke normal oscillator of materials 0–1: …`.
    pub reason: String,
}

impl CriticalStep {
    /// A one-line description, e.g. `critical step 1.234e-5 s (hooke normal oscillator …)`.
    pub fn describe(&self) -> String {
        self.to_string()
    }
}

impl fmt::Display for CriticalStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "critical step {:.4e} s ({})", self.dt, self.reason)
    }
}

/// One side of a pair configuration that is a particle.
#[derive(Debug, Clone, Copy)]
pub struct Side<'a> {
    /// The side's material.
    pub props: &'a MaterialProps,
    /// Its smallest particles.
    pub extent: ParticleExtent,
}

/// One material-pair configuration a sub-model bounds: two particles, or a particle
/// (`sides[0]`) and a wall (`sides[1] == None`).
#[derive(Debug, Clone, Copy)]
pub struct PairBound<'a> {
    /// Material indices (first is a particle material).
    pub materials: (usize, usize),
    /// The particle sides.
    pub sides: [Option<Side<'a>>; 2],
    /// Effective mass m* (kg) of the lightest particles (m_i for a wall).
    pub m_eff: f64,
    /// Effective radius R* (m) of the smallest particles (r_i for a wall).
    pub r_eff: f64,
    /// Effective moment of inertia I* = I_i I_j/(I_i + I_j) (kg·m²) (I_i for a wall).
    pub inertia_eff: f64,
    /// Damping ratio ζ of the normal damping sub-model.
    pub zeta: f64,
    /// Normal stiffness (N/m) if the normal law is linear.
    pub kn_linear: Option<f64>,
}

/// Velocity-Verlet stability limit of a damped linear oscillator of angular frequency
/// `omega` (rad/s) and damping ratio `zeta`: (2/ω)(sqrt(1+ζ²) − ζ) (s).
pub fn damped_verlet_bound(omega: f64, zeta: f64) -> f64 {
    2.0 / omega * ((1.0 + zeta * zeta).sqrt() - zeta)
}

/// Rayleigh time step π R sqrt(ρ/G)/(0.1631 ν + 0.8766) (s) for a sphere of radius
/// `radius` (m) of density `density` (kg/m³), Young's modulus `young` (Pa) and Poisson's
/// ratio `poisson`, with G = E/(2(1+ν)).
pub fn rayleigh_step(radius: f64, density: f64, young: f64, poisson: f64) -> f64 {
    let g = young / (2.0 * (1.0 + poisson));
    std::f64::consts::PI * radius * (density / g).sqrt() / (0.1631 * poisson + 0.8766)
}

/// The critical time step of the law `spec` selects, for `materials` (scene order) whose
/// smallest particles are `extents[m]` (`None` for a material only walls use; missing
/// entries count as `None`). Returns `dt = ∞` if no material has particles.
pub fn critical_time_step(
    spec: &ModelSpec,
    materials: &[MaterialProps],
    extents: &[Option<ParticleExtent>],
) -> CriticalStep {
    struct Bound<'a> {
        materials: &'a [MaterialProps],
        extents: &'a [Option<ParticleExtent>],
    }
    impl SubModelVisitor for Bound<'_> {
        type Output = CriticalStep;
        fn visit<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(
            self,
        ) -> CriticalStep {
            let table = PairTable::<N, D, T, R, C>::new(self.materials);
            critical_time_step_for(&table, self.materials, self.extents)
        }
    }
    let mut step = visit_sub_models(spec, Bound { materials, extents });
    step.reason = format!("{}: {}", super::dispatch::describe(spec), step.reason);
    step
}

/// [`critical_time_step`] for an already built table.
pub fn critical_time_step_for<N: Normal, D: Damping, T: Tangential, R: Rolling, C: Cohesion>(
    table: &PairTable<N, D, T, R, C>,
    materials: &[MaterialProps],
    extents: &[Option<ParticleExtent>],
) -> CriticalStep {
    let mut best = CriticalStep {
        dt: f64::INFINITY,
        reason: "no particle material, no bound".to_string(),
    };
    let mut consider = |step: Option<CriticalStep>, what: &str| {
        if let Some(s) = step {
            if s.dt < best.dt {
                best = CriticalStep {
                    dt: s.dt,
                    reason: format!("{} ({what})", s.reason),
                };
            }
        }
    };
    for_each_config(materials, extents, |a, b, pair, what| {
        let pc = table.get(a as u16, b as u16);
        let pair = PairBound {
            zeta: D::damping_ratio(&pc.damping),
            kn_linear: N::linear_stiffness(&pc.normal),
            ..*pair
        };
        consider(N::time_step_bound(&pc.normal, &pair), what);
        consider(T::time_step_bound(&pc.tangential, &pair), what);
        consider(R::time_step_bound(&pc.rolling, &pair), what);
    });
    best
}

/// Calls `visit(a, b, pair, what)` for every configuration a bound must cover: for each
/// particle material `a` (one whose `extents` entry is set), its smallest particles against
/// a wall of every material `b` (`what` = `particle–wall`), and against the smallest
/// particles of every particle material `b ≥ a` (`particle–particle`). `pair.zeta` and
/// `pair.kn_linear` are left at 0 and `None` for the caller to fill from the pair's
/// coefficients.
pub fn for_each_config<'a>(
    materials: &'a [MaterialProps],
    extents: &[Option<ParticleExtent>],
    mut visit: impl FnMut(usize, usize, &PairBound<'a>, &str),
) {
    let extent = |m: usize| extents.get(m).copied().flatten();
    for (a, pa) in materials.iter().enumerate() {
        let Some(ea) = extent(a) else { continue };
        let side_a = Side {
            props: pa,
            extent: ea,
        };
        for (b, pb) in materials.iter().enumerate() {
            let wall = PairBound {
                materials: (a, b),
                sides: [Some(side_a), None],
                m_eff: ea.min_mass,
                r_eff: ea.min_radius,
                inertia_eff: ea.min_inertia(),
                zeta: 0.0,
                kn_linear: None,
            };
            visit(a, b, &wall, "particle–wall");
            if let Some(eb) = extent(b).filter(|_| a <= b) {
                let (ia, ib) = (ea.min_inertia(), eb.min_inertia());
                let pair = PairBound {
                    materials: (a, b),
                    sides: [
                        Some(side_a),
                        Some(Side {
                            props: pb,
                            extent: eb,
                        }),
                    ],
                    m_eff: ea.min_mass * eb.min_mass / (ea.min_mass + eb.min_mass),
                    r_eff: ea.min_radius * eb.min_radius / (ea.min_radius + eb.min_radius),
                    inertia_eff: ia * ib / (ia + ib),
                    zeta: 0.0,
                    kn_linear: None,
                };
                visit(a, b, &pair, "particle–particle");
            }
        }
    }
}

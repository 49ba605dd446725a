//! What a sweep measures each run against: an analytic result where the scene has one,
//! else the sweep's finest run.
//!
//! Recognised scenes: a single sphere with no wall (free fall: x(T) = x₀ + v₀T + ½gT² exactly),
//! and two spheres with no wall and no gravity (a binary impact: the restitution realised,
//! from the velocities after separation, against the material's). Any other scene is
//! compared with the finest run: RMS of the particle position differences (matched by id)
//! normalised by the mean radius, and the relative difference of the final kinetic energy.

use glam::DVec3;

use crate::output::FinalState;
use crate::physics::mixing::effective_young;
use crate::physics::NormalModel;
use crate::scene::Scene;
use crate::walls::{WallMotion, WallShape};

/// The kind of reference a scene is measured against.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// One sphere falling freely: exact position at the end.
    FreeFall {
        /// Initial position (m).
        x0: DVec3,
        /// Initial velocity (m/s).
        v0: DVec3,
        /// Gravity (m/s²).
        g: DVec3,
        /// Radius (m), the error's unit.
        radius: f64,
    },
    /// Two spheres colliding: the realised restitution against the material's.
    BinaryImpact {
        /// Input coefficient of restitution.
        restitution: f64,
        /// Initial relative velocity along the line of centres (m/s, < 0: approaching).
        approach: f64,
        /// Unit vector from sphere 0 to sphere 1 at the start.
        normal: DVec3,
    },
    /// One sphere released at rest on an inclined plane with friction enough to roll
    /// without slipping: it accelerates at 5/7 g sin θ down the slope.
    Incline {
        /// Initial position (m).
        x0: DVec3,
        /// The acceleration down the slope, 5/7 of gravity's component along the plane
        /// (m/s²).
        accel: DVec3,
        /// Radius (m), the error's unit.
        radius: f64,
    },
    /// No closed form: the finest run of the sweep.
    Finest,
}

impl Reference {
    /// The reference for `scene` (with its particles, before the run).
    pub fn for_scene(scene: &Scene) -> Reference {
        let p = &scene.particles;
        if p.len() == 1 && scene.walls.is_empty() {
            return Reference::FreeFall {
                x0: p.x[0],
                v0: p.v[0],
                g: scene.gravity,
                radius: p.radius[0],
            };
        }
        if let Some(incline) = Self::incline(scene) {
            return incline;
        }
        if p.len() == 2 && scene.walls.is_empty() && scene.gravity == DVec3::ZERO {
            let normal = (p.x[1] - p.x[0]).normalize_or_zero();
            let approach = (p.v[1] - p.v[0]).dot(normal);
            let same = p.material[0] == p.material[1];
            if same && approach < 0.0 && normal != DVec3::ZERO {
                let m = &scene.materials[p.material[0] as usize].props;
                return Reference::BinaryImpact {
                    restitution: m.restitution,
                    approach,
                    normal,
                };
            }
        }
        Reference::Finest
    }

    /// The rolling reference, if `scene` is one sphere at rest on one fixed plane, pressed
    /// onto it by gravity, touching it (within 1 % of its radius), without rolling
    /// resistance and with friction μ ≥ 2/7 tan θ (both materials' μ, the smaller).
    fn incline(scene: &Scene) -> Option<Reference> {
        let p = &scene.particles;
        let [wall] = scene.walls.as_slice() else {
            return None;
        };
        let WallShape::Plane { point, normal } = wall.shape else {
            return None;
        };
        if p.len() != 1 || wall.motion != WallMotion::Fixed {
            return None;
        }
        let (x0, r) = (p.x[0], p.radius[0]);
        let g = scene.gravity;
        let pressing = -g.dot(normal);
        let gap = (x0 - point).dot(normal) - r;
        if p.v[0] != DVec3::ZERO || p.omega[0] != DVec3::ZERO || pressing <= 0.0 {
            return None;
        }
        if gap.abs() > 0.01 * r {
            return None;
        }
        let along = g + pressing * normal;
        let props = |m: u16| &scene.materials[m as usize].props;
        let (a, b) = (props(p.material[0]), props(wall.material));
        let mu = a.friction.min(b.friction);
        let rolls = mu > 0.0 && mu >= 2.0 / 7.0 * along.length() / pressing;
        (rolls && a.rolling_friction == 0.0 && b.rolling_friction == 0.0).then(|| {
            Reference::Incline {
                x0,
                accel: 5.0 / 7.0 * along,
                radius: r,
            }
        })
    }

    /// A short name for tables and charts.
    pub fn name(&self) -> &'static str {
        match self {
            Reference::FreeFall { .. } => "free fall: |x - x_exact| / r",
            Reference::Incline { .. } => "rolling on an incline: distance error / r",
            Reference::BinaryImpact { .. } => "binary impact: |e - e_input| / e_input",
            Reference::Finest => "finest run: RMS(x - x_finest) / mean r",
        }
    }

    /// The error of a run ending in `state` at time `t_end`, against the analytic result;
    /// `None` for [`Reference::Finest`] or if the result is not measurable (the spheres
    /// still touch at the end).
    pub fn analytic_error(&self, state: &FinalState, t_end: f64, radii: &[f64]) -> Option<f64> {
        match *self {
            Reference::FreeFall { x0, v0, g, radius } => {
                let exact = x0 + v0 * t_end + 0.5 * g * t_end * t_end;
                Some((state.x[0] - exact).length() / radius)
            }
            Reference::BinaryImpact {
                restitution,
                approach,
                normal,
            } => {
                let gap = (state.x[1] - state.x[0]).length() - radii[0] - radii[1];
                if state.len() != 2 || gap <= 0.0 {
                    return None;
                }
                let separation = (state.v[1] - state.v[0]).dot(normal);
                let realised = -separation / approach;
                Some((realised - restitution).abs() / restitution)
            }
            Reference::Incline { x0, accel, radius } => {
                // Down the slope only: the resting overlap the sphere settles to is not
                // part of the rolling motion.
                let down = accel.normalize_or_zero();
                let travelled = (state.x[0] - x0).dot(down);
                let exact = 0.5 * accel.length() * t_end * t_end;
                Some((travelled - exact).abs() / radius)
            }
            Reference::Finest => None,
        }
    }
}

/// The elastic (e = 1) two-sphere impact in closed form: how long the contact lasts and how
/// deep it goes. Hooke: δmax = v sqrt(m*/k), t = π sqrt(m*/k). Hertz: δmax = (15 m* v² /
/// (16 E* sqrt(R*)))^(2/5), t = 2.9433 δmax / v (2 ∫₀¹ (1 − x^(5/2))^(−1/2) dx; Johnson,
/// *Contact Mechanics*, §11.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactTheory {
    /// Contact duration (s).
    pub duration: f64,
    /// Largest overlap over the smaller radius.
    pub peak_overlap_ratio: f64,
    /// The elastic force grows as overlap^exponent: the peak force's error follows.
    pub exponent: f64,
}

impl ImpactTheory {
    /// The theory for `scene` if it is an elastic binary impact of one material.
    pub fn for_scene(scene: &Scene) -> Option<ImpactTheory> {
        let Reference::BinaryImpact {
            restitution,
            approach,
            ..
        } = Reference::for_scene(scene)
        else {
            return None;
        };
        if restitution != 1.0 {
            return None;
        }
        let p = &scene.particles;
        let m = &scene.materials[p.material[0] as usize].props;
        let (r0, r1) = (p.radius[0], p.radius[1]);
        let mass = |r: f64| crate::sim::plan::sphere_mass(r, m.density);
        let m_eff = mass(r0) * mass(r1) / (mass(r0) + mass(r1));
        let r_eff = r0 * r1 / (r0 + r1);
        let v = -approach;
        let (delta, duration, exponent) = match scene.model.normal {
            NormalModel::Hooke => {
                let tau = (m_eff / m.kn).sqrt();
                (v * tau, std::f64::consts::PI * tau, 1.0)
            }
            NormalModel::Hertz => {
                let e_star = effective_young(m.young, m.poisson, m.young, m.poisson);
                let delta = (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
                (delta, 2.943_275_184 * delta / v, 1.5)
            }
        };
        Some(ImpactTheory {
            duration,
            peak_overlap_ratio: delta / r0.min(r1),
            exponent,
        })
    }

    /// Relative errors of a run's contact duration (`steps` in contact of `dt`) and peak
    /// force (from its largest overlap ratio).
    pub fn errors(&self, steps: u64, dt: f64, peak_overlap_ratio: f64) -> (f64, f64) {
        let duration = (steps as f64 * dt - self.duration).abs() / self.duration;
        let force =
            ((peak_overlap_ratio / self.peak_overlap_ratio).powf(self.exponent) - 1.0).abs();
        (duration, force)
    }
}

/// RMS over particles of |x − x_ref| / `mean_radius`, matching particles by id; `None` if
/// the two states do not hold the same particles.
pub fn rms_position_error(
    state: &FinalState,
    reference: &FinalState,
    mean_radius: f64,
) -> Option<f64> {
    if state.id != reference.id || state.is_empty() {
        return None;
    }
    let sum: f64 = state
        .x
        .iter()
        .zip(&reference.x)
        .map(|(a, b)| (*a - *b).length_squared())
        .sum();
    Some((sum / state.len() as f64).sqrt() / mean_radius)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::output::FinalParticle;

    fn state(x: &[DVec3], v: &[DVec3]) -> FinalState {
        let mut s = FinalState::default();
        for (k, (x, v)) in x.iter().zip(v).enumerate() {
            s.push(FinalParticle {
                id: k as u64,
                x: *x,
                v: *v,
                omega: DVec3::ZERO,
                radius: 0.5,
                material: 0,
            });
        }
        s
    }

    #[test]
    fn free_fall_error_is_distance_to_the_parabola_in_radii() {
        let r = Reference::FreeFall {
            x0: DVec3::ZERO,
            v0: DVec3::X,
            g: DVec3::new(0.0, 0.0, -10.0),
            radius: 0.5,
        };
        let exact = state(&[DVec3::new(2.0, 0.0, -20.0)], &[DVec3::ZERO]);
        assert!(r.analytic_error(&exact, 2.0, &[0.5]).unwrap() < 1e-15);
        let off = state(&[DVec3::new(2.0, 0.0, -19.0)], &[DVec3::ZERO]);
        assert!((r.analytic_error(&off, 2.0, &[0.5]).unwrap() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn impact_error_compares_realised_and_input_restitution() {
        let r = Reference::BinaryImpact {
            restitution: 0.8,
            approach: -2.0,
            normal: DVec3::X,
        };
        let x = [DVec3::new(-0.01, 0.0, 0.0), DVec3::new(0.01, 0.0, 0.0)];
        let exact = state(&x, &[DVec3::new(-0.8, 0.0, 0.0), DVec3::new(0.8, 0.0, 0.0)]);
        assert!(r.analytic_error(&exact, 1.0, &[0.001, 0.001]).unwrap() < 1e-15);
        let low = state(&x, &[DVec3::new(-0.6, 0.0, 0.0), DVec3::new(0.6, 0.0, 0.0)]);
        assert!((r.analytic_error(&low, 1.0, &[0.001, 0.001]).unwrap() - 0.25).abs() < 1e-12);
        // Still in contact: not measurable.
        assert!(r.analytic_error(&exact, 1.0, &[0.011, 0.011]).is_none());
    }

    #[test]
    fn rms_error_matches_by_id_in_radii() {
        let a = state(&[DVec3::ZERO, DVec3::X], &[DVec3::ZERO; 2]);
        let b = state(
            &[DVec3::new(0.0, 3.0, 0.0), DVec3::new(1.0, 4.0, 0.0)],
            &[DVec3::ZERO; 2],
        );
        let e = rms_position_error(&b, &a, 0.5).unwrap();
        assert!((e - (12.5f64).sqrt() / 0.5).abs() < 1e-12);
        let one = state(&[DVec3::ZERO], &[DVec3::ZERO]);
        assert!(rms_position_error(&one, &a, 1.0).is_none());
    }
}

//! Simplified JKR cohesion: while two bodies overlap, an attractive normal force F = k A,
//! with k the pair's cohesion energy density (J/m³) and A the area of the contact (as
//! LIGGGHTS' `cohesion sjkr`).
//!
//! The area is that of the circle where the two undeformed spheres' surfaces cross,
//! π a² with, for radii r_i, r_j at distance d (overlap δ = r_i + r_j − d),
//! a² = δ (2r_i − δ)(2r_j − δ)(2(r_i + r_j) − δ) / (4 d²)
//! (the sphere–sphere intersection; about 2 R* δ for a small overlap), and for a sphere on
//! a wall a² = δ (2r − δ) (the plane's cut). [`contact_area`] writes it with the law's own
//! kinematics: the sum r_i + r_j = d + δ and the product r_i r_j = R* (r_i + r_j).
//!
//! Pair mixing: the arithmetic mean of the two materials' `cohesion_energy_density`, like
//! restitution and friction (a dry wall halves a wet sphere's cohesion; give the wall its
//! own material for another value).
//!
//! With the Hertz spring, 4/3 E* sqrt(R*) δ^{3/2}, against an attraction of about
//! 2π k R* δ, a contact at rest sits at δ* = 9π² k² R* / (4 E*²) (no gravity): its relative
//! depth δ*/R* = (3π k / (2E*))² depends on the materials only ([`rest_overlap_ratio`]),
//! which the scene checks against the divergence threshold. A linear spring has no such
//! rest point (both forces grow as δ), so the scene refuses cohesion with `hooke`. The
//! attraction softens a contact (its stiffness is −2π k R*), so it lowers no critical
//! step; but a contact that snaps shut from rest overshoots to about (5/4)² δ*, where the
//! Hertz spring is stiffer: the adaptive step's impact depth counts the attraction's work
//! (see [`crate::physics::adaptive`]).
//!
//! LIGGGHTS' tangential model sees the attraction by default (`tangential_reduce off`);
//! here, as with its `tangential_reduce on`, the Coulomb and rolling limits see the
//! repulsive force only, which at rest is the attraction itself, so a sticky contact holds
//! more friction than a dry one under the same net load, none of it lost to cohesion. Edge
//! and corner contacts of meshes and cone rims use the plane's area.

use std::f64::consts::PI;

use crate::physics::law::ContactKinematics;
use crate::physics::mixing::arithmetic_mean;
use crate::physics::spec::MaterialProps;
use crate::physics::submodel::Cohesion;

/// Simplified JKR cohesion F = k A.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sjkr;

/// Pair coefficients of [`Sjkr`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SjkrCoeffs {
    /// Cohesion energy density k of the pair (J/m³).
    pub energy_density: f64,
}

impl Cohesion for Sjkr {
    type Coeffs = SjkrCoeffs;
    const NAME: &'static str = "sjkr";
    const PRESENT: bool = true;

    fn mix(a: &MaterialProps, b: &MaterialProps) -> SjkrCoeffs {
        SjkrCoeffs {
            energy_density: arithmetic_mean(a.cohesion_energy_density, b.cohesion_energy_density),
        }
    }

    #[inline(always)]
    fn attraction(c: &SjkrCoeffs, k: &ContactKinematics) -> f64 {
        if c.energy_density == 0.0 {
            return 0.0;
        }
        c.energy_density * contact_area(k)
    }

    /// 2π k R*: the area is about 2π R* δ at small overlaps.
    fn attraction_per_overlap(c: &SjkrCoeffs, r_eff: f64) -> f64 {
        2.0 * PI * c.energy_density * r_eff
    }
}

/// The area (m²) of the circle where the two bodies' undeformed surfaces cross, for a
/// contact with overlap `k.overlap` > 0 (0 otherwise).
#[inline(always)]
pub fn contact_area(k: &ContactKinematics) -> f64 {
    let delta = k.overlap;
    if delta <= 0.0 {
        return 0.0;
    }
    let a2 = if k.wall {
        // r = R*: the plane cuts the sphere in a circle of radius² r² − (r − δ)².
        delta * (2.0 * k.r_eff - delta)
    } else {
        let d = k.distance;
        let sum = d + delta;
        // (2r_i − δ)(2r_j − δ) = 4 r_i r_j − 2δ (r_i + r_j) + δ², r_i r_j = R* (r_i + r_j).
        let product = 4.0 * k.r_eff * sum - 2.0 * delta * sum + delta * delta;
        delta * product * (2.0 * sum - delta) / (4.0 * d * d)
    };
    PI * a2.max(0.0)
}

/// The cohesion energy density k (J/m³) and the Hertz modulus E* (Pa) of a contact between
/// materials `a` and `b`, by the law's own mixing rules ([`Sjkr`] and
/// [`Hertz`](crate::physics::normal::Hertz)): what the rest overlap, the pull-off force and
/// the well depend on.
pub fn pair_constants(a: &MaterialProps, b: &MaterialProps) -> (f64, f64) {
    use crate::physics::submodel::Normal;
    (
        Sjkr::mix(a, b).energy_density,
        crate::physics::normal::Hertz::mix(a, b).e_star,
    )
}

/// The overlap δ*/R* of a contact at rest under the pair's cohesion `energy_density` (J/m³)
/// and Hertz modulus `e_star` (Pa), with no other load: (3π k / (2E*))², from
/// 4/3 E* sqrt(R*) δ^{3/2} = 2π k R* δ.
pub fn rest_overlap_ratio(energy_density: f64, e_star: f64) -> f64 {
    let s = 3.0 * PI * energy_density / (2.0 * e_star);
    s * s
}

/// The pull-off force (N) of a pair of effective radius `r_eff` (m): the largest net
/// attraction, max over δ of 2π k R* δ − 4/3 E* sqrt(R*) δ^{3/2} (small-overlap area),
/// (2/3) π³ k³ R*² / E*², reached at δ = π² k² R* / E*², 4/9 of the rest overlap. Over a
/// sphere's weight, the pair's cohesive Bond number: above 1, a sphere can hang from
/// another (or a wall) against gravity.
pub fn pull_off_force(energy_density: f64, e_star: f64, r_eff: f64) -> f64 {
    let k = energy_density;
    2.0 / 3.0 * PI.powi(3) * k * k * k * r_eff * r_eff / (e_star * e_star)
}

/// The energy (J) a contact of effective radius `r_eff` (m) releases as it snaps shut
/// from touching to rest, the depth of its well: ∫₀^δ* (2π k R* δ − 4/3 E* sqrt(R*) δ^{3/2})
/// dδ = 2π k R* δ*² / 10 (small-overlap area). Cohesion is conservative: a contact gives
/// it back as it separates, so at any time the attraction has turned at most this much per
/// contact into motion.
pub fn well_energy(energy_density: f64, e_star: f64, r_eff: f64) -> f64 {
    let rest = rest_overlap_ratio(energy_density, e_star) * r_eff;
    2.0 * PI * energy_density * r_eff * rest * rest / 10.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn kin(distance: f64, overlap: f64, r_eff: f64, wall: bool) -> ContactKinematics {
        ContactKinematics {
            n: DVec3::Z,
            overlap,
            distance,
            r_eff,
            m_eff: 1.0,
            v_rel: DVec3::ZERO,
            w_lever: DVec3::ZERO,
            w_rel: DVec3::ZERO,
            wall,
        }
    }

    /// The circle's radius from plane geometry: the intersection plane lies at
    /// h = (d² + r_i² − r_j²) / (2d) from i's centre, a² = r_i² − h².
    fn lens_area(ri: f64, rj: f64, d: f64) -> f64 {
        let h = (d * d + ri * ri - rj * rj) / (2.0 * d);
        PI * (ri * ri - h * h)
    }

    #[test]
    fn pair_area_is_the_spheres_intersection_circle() {
        for (ri, rj) in [
            (1e-3f64, 1e-3f64),
            (1e-3, 2.5e-3),
            (4e-4, 1.7e-3),
            (2e-3, 5e-4),
        ] {
            for frac in [1e-6, 1e-3, 0.01, 0.1, 0.3] {
                let delta = frac * ri.min(rj);
                let d = ri + rj - delta;
                let a = contact_area(&kin(d, delta, ri * rj / (ri + rj), false));
                let want = lens_area(ri, rj, d);
                assert!(
                    (a - want).abs() <= 1e-9 * want,
                    "ri {ri} rj {rj} δ {delta}: {a} vs {want}"
                );
                // Small overlaps: A ≈ 2π R* δ.
                if frac <= 1e-3 {
                    let r_eff = ri * rj / (ri + rj);
                    assert!((a / (2.0 * PI * r_eff * delta) - 1.0).abs() < 2e-3);
                }
            }
        }
    }

    #[test]
    fn wall_area_is_the_limit_of_a_huge_partner() {
        let r = 1.5e-3;
        for frac in [1e-5, 0.01, 0.2] {
            let delta = frac * r;
            let wall = contact_area(&kin(r - delta, delta, r, true));
            // r² − (r − δ)² loses digits to cancellation at small δ: 1e-9.
            assert!((wall - PI * (r * r - (r - delta) * (r - delta))).abs() < 1e-9 * wall);
            // A partner of radius R differs from the plane by O(r / R); the lens formula
            // cancels too many digits at the smallest overlap to compare there.
            if frac < 1e-3 {
                continue;
            }
            let big = 10.0;
            let pair = lens_area(r, big, r + big - delta);
            assert!((wall / pair - 1.0).abs() < r / big, "{wall} vs {pair}");
        }
        assert_eq!(contact_area(&kin(r, 0.0, r, true)), 0.0);
        assert_eq!(contact_area(&kin(2.0 * r, -1e-6, r / 2.0, false)), 0.0);
    }

    #[test]
    fn the_well_is_the_net_attractions_work_to_the_rest_overlap() {
        let (k, e_star, r_eff) = (4e4, 2.7e6, 7e-4);
        let rest = rest_overlap_ratio(k, e_star) * r_eff;
        let n = 100_000;
        let h = rest / n as f64;
        // Midpoint rule on 2π k R* δ − 4/3 E* sqrt(R*) δ^{3/2}.
        let work: f64 = (0..n)
            .map(|i| {
                let d = (i as f64 + 0.5) * h;
                (2.0 * PI * k * r_eff * d - 4.0 / 3.0 * e_star * r_eff.sqrt() * d.powf(1.5)) * h
            })
            .sum();
        let want = well_energy(k, e_star, r_eff);
        assert!((work / want - 1.0).abs() < 1e-8, "{work} vs {want}");
    }

    #[test]
    fn pull_off_is_the_largest_net_attraction() {
        let (k, e_star, r_eff) = (4e4, 2.7e6, 7e-4);
        let net =
            |d: f64| 2.0 * PI * k * r_eff * d - 4.0 / 3.0 * e_star * r_eff.sqrt() * d.powf(1.5);
        let rest = rest_overlap_ratio(k, e_star) * r_eff;
        let best = (1..=10_000)
            .map(|i| net(rest * i as f64 / 10_000.0))
            .fold(f64::MIN, f64::max);
        let want = pull_off_force(k, e_star, r_eff);
        assert!((best / want - 1.0).abs() < 1e-6, "{best} vs {want}");
        assert!((net(4.0 / 9.0 * rest) / want - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rest_overlap_balances_hertz_against_the_small_overlap_attraction() {
        let (k, e_star, r_eff) = (4e4, 2.7e6, 7e-4);
        let ratio = rest_overlap_ratio(k, e_star);
        let delta = ratio * r_eff;
        let hertz = 4.0 / 3.0 * e_star * r_eff.sqrt() * delta.powf(1.5);
        let attraction = 2.0 * PI * k * r_eff * delta;
        assert!((hertz / attraction - 1.0).abs() < 1e-12);
    }
}

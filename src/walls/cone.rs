//! A band of a circular cone (a hopper): a thin sheet that keeps spheres off both its
//! sides, and its two rims.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A band of a circular cone, a thin sheet that keeps spheres off both its sides, and its
/// two rims.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cone {
    /// Unit axis direction, from the apex into the cone.
    pub axis: DVec3,
    /// Cosine of the half-angle between axis and surface.
    pub cos: f64,
    /// Sine of the half-angle.
    pub sin: f64,
    /// Where the band starts along the axis, from the apex (m).
    pub from: f64,
    /// Where it ends (m).
    pub to: f64,
}

impl Cone {
    /// The band `from..to` along `axis` (any length) of the cone of half-angle `half_angle`
    /// (rad).
    pub fn new(axis: DVec3, half_angle: f64, from: f64, to: f64) -> Cone {
        Cone {
            axis: axis.normalize(),
            cos: half_angle.cos(),
            sin: half_angle.sin(),
            from,
            to,
        }
    }

    /// The distance (m) from `d` (relative to the apex) to the band and the unit normal
    /// there towards `d`. The band is a thin sheet: the distance is never negative, on
    /// either side of it, and beyond its ends the nearest point is on a rim, a circle.
    #[inline]
    pub fn contact(&self, d: DVec3) -> (f64, DVec3) {
        let h = d.dot(self.axis);
        let radial = d - self.axis * h;
        let r = radial.length();
        // On the axis every direction is as near: any fixed one.
        let out = if r > 0.0 {
            radial / r
        } else {
            self.axis.any_orthonormal_vector()
        };
        // In the half-plane (h, r) the surface is the line r = h tan α, inside normal
        // (sin α, −cos α).
        let dist = h * self.sin - r * self.cos;
        let foot = h - dist * self.sin;
        if (self.from..=self.to).contains(&foot) {
            let inside = self.axis * self.sin - out * self.cos;
            // A sheet: a sphere outside it (one that went over the top) is kept off it too.
            return if dist >= 0.0 {
                (dist, inside)
            } else {
                (-dist, -inside)
            };
        }
        let edge = foot.clamp(self.from, self.to);
        let rim = self.axis * edge + out * (edge * self.sin / self.cos);
        let v = d - rim;
        let dist = v.length();
        (dist, if dist > 0.0 { v / dist } else { self.axis })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cone_band_is_its_inside_and_its_rims() {
        // Apex at the origin, axis +z, 45°, the band from 1 to 3 m along the axis.
        let c = Cone::new(DVec3::Z, std::f64::consts::FRAC_PI_4, 1.0, 3.0);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let close = |a: DVec3, b: DVec3| (a - b).length() < 1e-12;
        // Inside, over the band: the distance to the surface line r = h, normal inwards.
        let (d, n) = c.contact(DVec3::new(1.5, 0.0, 2.0));
        assert!(
            (d - 0.5 * s).abs() < 1e-12 && close(n, DVec3::new(-s, 0.0, s)),
            "{d} {n}"
        );
        // On the axis: as far from every side.
        assert!((c.contact(DVec3::new(0.0, 0.0, 2.0)).0 - 2.0 * s).abs() < 1e-12);
        // Level with the outlet but below the band's start: the outlet's rim, a circle of
        // radius 1 at height 1, is the nearest.
        let (d, n) = c.contact(DVec3::new(0.5, 0.0, 0.5));
        assert!(
            (d - s).abs() < 1e-12 && close(n, DVec3::new(-s, 0.0, -s)),
            "{d} {n}"
        );
        // Outside the sheet, level with its middle: kept off it too, normal outwards.
        let (d, n) = c.contact(DVec3::new(2.5, 0.0, 2.0));
        assert!(
            (d - 0.5 * s).abs() < 1e-12 && close(n, DVec3::new(s, 0.0, -s)),
            "{d} {n}"
        );
        // At the apex, below the outlet: every point of its rim is √2 away.
        assert!((c.contact(DVec3::ZERO).0 - 2f64.sqrt()).abs() < 1e-12);
    }
}

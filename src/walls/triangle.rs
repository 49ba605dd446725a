//! A triangle of a mesh wall: a thin sheet that keeps spheres off both its sides, its edges
//! and corners included, and the rule that makes a sphere touching several triangles of one
//! mesh at one place feel it once.
//!
//! The nearest point of a triangle to a sphere's centre is inside it, on one of its edges or
//! at a corner. Where triangles share an edge or a corner, a sphere near it finds the same
//! place on several of them: over a flat mesh, the triangle under it (its inside) and the
//! neighbour's edge; over a ridge, the edge on both. [`Triangle::nearest`] says which case
//! it is, and the contact kernel keeps one contact per place (see
//! [`covered_by`]), so a triangulated floor pushes as a plane does.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A triangle `a, a + e1, a + e2` (its corner `a` is the face's point).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Triangle {
    /// From the first corner to the second (m).
    pub e1: DVec3,
    /// From the first corner to the third (m).
    pub e2: DVec3,
    /// Unit normal, `e1 × e2` normalised (the side does not matter: a sheet).
    pub normal: DVec3,
}

/// Where on a triangle the nearest point to a query lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// Strictly inside: the contact is with the triangle's own face.
    Inside,
    /// On an edge or at a corner, which a neighbouring triangle may share.
    Boundary,
}

impl Triangle {
    /// The triangle through `a`, `b`, `c`, or `None` if they are (nearly) on one line:
    /// its area under 1e-12 of the square of its longest edge.
    pub fn new(a: DVec3, b: DVec3, c: DVec3) -> Option<Triangle> {
        let (e1, e2) = (b - a, c - a);
        let cross = e1.cross(e2);
        let longest = e1
            .length_squared()
            .max(e2.length_squared())
            .max((c - b).length_squared());
        // Not `<=`: a NaN corner is no triangle either.
        let has_area = cross.length() > 1e-12 * longest;
        if !has_area {
            return None;
        }
        Some(Triangle {
            e1,
            e2,
            normal: cross.normalize(),
        })
    }

    /// The nearest point of the triangle to `d` (both relative to the first corner), and
    /// whether it is inside or on the boundary. Voronoi regions of the corners, edges and
    /// face, in that order (as in Ericson, *Real-Time Collision Detection*, 5.1.5).
    #[inline]
    pub fn nearest(&self, d: DVec3) -> (DVec3, Region) {
        let (ab, ac) = (self.e1, self.e2);
        let d1 = ab.dot(d);
        let d2 = ac.dot(d);
        if d1 <= 0.0 && d2 <= 0.0 {
            return (DVec3::ZERO, Region::Boundary);
        }
        let bp = d - ab;
        let d3 = ab.dot(bp);
        let d4 = ac.dot(bp);
        if d3 >= 0.0 && d4 <= d3 {
            return (ab, Region::Boundary);
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            return (ab * (d1 / (d1 - d3)), Region::Boundary);
        }
        let cp = d - ac;
        let d5 = ab.dot(cp);
        let d6 = ac.dot(cp);
        if d6 >= 0.0 && d5 <= d6 {
            return (ac, Region::Boundary);
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            return (ac * (d2 / (d2 - d6)), Region::Boundary);
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
            return (ab + (ac - ab) * w, Region::Boundary);
        }
        // Inside: the projection onto the plane.
        (d - self.normal * self.normal.dot(d), Region::Inside)
    }

    /// The distance (m) from `d` (relative to the first corner) to the triangle, never
    /// negative, and the unit normal there towards `d` (the triangle's normal, on the side
    /// of `d`, if `d` lies on it).
    #[inline]
    pub fn contact(&self, d: DVec3) -> (f64, DVec3) {
        let (dist, normal, _) = self.contact_region(d);
        (dist, normal)
    }

    /// [`Self::contact`], and whether the nearest point is inside or on the boundary.
    #[inline]
    pub fn contact_region(&self, d: DVec3) -> (f64, DVec3, Region) {
        let (p, region) = self.nearest(d);
        let v = d - p;
        let dist = v.length();
        if dist > 0.0 {
            (dist, v / dist, region)
        } else {
            (0.0, self.normal, region)
        }
    }
}

/// Whether a sphere's contact with a triangle at a point on that triangle's boundary is
/// already felt through `other`, a triangle of the same mesh that the sphere touches too,
/// its nearest point to the sphere in `other_region`; `point` is the contact point relative
/// to `other`'s first corner, in `other`'s frame. If `point` lies on `other` (within `tol`,
/// m), the place is one, and it belongs to `other` when its contact is inside it, or, when
/// both are on boundaries (a shared edge or corner), to the one with the lower face index
/// (`other_first`).
#[inline]
pub fn covered_by(
    point: DVec3,
    other: &Triangle,
    other_region: Region,
    other_first: bool,
    tol: f64,
) -> bool {
    if other_region == Region::Boundary && !other_first {
        return false;
    }
    let (on_other, _) = other.nearest(point);
    (point - on_other).length_squared() <= tol * tol
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Triangle {
        Triangle::new(DVec3::ZERO, DVec3::X, DVec3::Y).expect("a triangle")
    }

    #[test]
    fn the_nearest_point_is_found_in_each_region() {
        let t = unit();
        let cases = [
            // Above the inside: the foot of the perpendicular.
            (
                DVec3::new(0.2, 0.3, 0.5),
                DVec3::new(0.2, 0.3, 0.0),
                Region::Inside,
            ),
            // Beyond each corner.
            (DVec3::new(-1.0, -1.0, 0.2), DVec3::ZERO, Region::Boundary),
            (DVec3::new(2.0, -0.5, 0.0), DVec3::X, Region::Boundary),
            (DVec3::new(-0.5, 2.0, 1.0), DVec3::Y, Region::Boundary),
            // Beyond each edge.
            (
                DVec3::new(0.4, -1.0, 0.0),
                DVec3::new(0.4, 0.0, 0.0),
                Region::Boundary,
            ),
            (
                DVec3::new(-1.0, 0.7, 0.3),
                DVec3::new(0.0, 0.7, 0.0),
                Region::Boundary,
            ),
            (
                DVec3::new(1.0, 1.0, 0.0),
                DVec3::new(0.5, 0.5, 0.0),
                Region::Boundary,
            ),
        ];
        for (q, want, region) in cases {
            let (p, r) = t.nearest(q);
            assert!((p - want).length() < 1e-15, "{q}: {p} instead of {want}");
            assert_eq!(r, region, "{q}");
        }
        // Below the sheet as above it: the distance is never negative.
        let (d, n) = t.contact(DVec3::new(0.2, 0.2, -0.25));
        assert!((d - 0.25).abs() < 1e-15 && (n + DVec3::Z).length() < 1e-15);
        assert!(Triangle::new(DVec3::ZERO, DVec3::X, DVec3::X * 2.0).is_none());
    }

    #[test]
    fn a_neighbours_edge_under_a_sphere_over_a_flat_mesh_is_covered() {
        // Two triangles of the unit square, sharing the diagonal from (1,0) to (0,1).
        let (a, b) = (
            unit(),
            Triangle::new(DVec3::X, DVec3::ONE.with_z(0.0), DVec3::Y),
        );
        let b = b.expect("a triangle");
        // A sphere centre over `a`, near the diagonal: inside `a`; on `b`, the diagonal.
        let q = DVec3::new(0.45, 0.45, 0.1);
        let (pa, ra) = a.nearest(q);
        let (pb, rb) = b.nearest(q - DVec3::X);
        assert_eq!((ra, rb), (Region::Inside, Region::Boundary));
        let pb = pb + DVec3::X;
        assert!(covered_by(pb, &a, ra, false, 1e-12));
        // And `a`'s inside is never covered by `b`'s boundary.
        assert!(!covered_by(pa - DVec3::X, &b, rb, false, 1e-12));
        // Over the diagonal itself both are on it: the lower index keeps it.
        let q = DVec3::new(0.5, 0.5, 0.1);
        let (pa, ra) = a.nearest(q);
        let (pb, rb) = b.nearest(q - DVec3::X);
        assert_eq!((ra, rb), (Region::Boundary, Region::Boundary));
        assert!(covered_by(pb + DVec3::X, &a, ra, true, 1e-12));
        assert!(!covered_by(pa - DVec3::X, &b, rb, false, 1e-12));
    }
}

//! Geometry shared by the particle sources: a hashed cell grid for O(n) overlap tests, and
//! the clearance between a sphere and the domain or a wall.

use std::collections::HashMap;

use glam::DVec3;

use crate::walls::{WallCandidates, WallFace};

/// Spheres bucketed by cell; with a cell size of at least twice the largest radius, every
/// sphere touching a given one lies in the 27 cells around its centre.
pub(crate) struct CellGrid {
    h: f64,
    cells: HashMap<[i64; 3], Vec<u32>>,
}

impl CellGrid {
    /// An empty grid with cells of size `h` (m, > 0).
    pub(crate) fn new(h: f64) -> Self {
        CellGrid {
            h,
            cells: HashMap::new(),
        }
    }

    fn key(&self, x: DVec3) -> [i64; 3] {
        // `as` saturates for out-of-range values; positions are finite and checked.
        [
            (x.x / self.h).floor() as i64,
            (x.y / self.h).floor() as i64,
            (x.z / self.h).floor() as i64,
        ]
    }

    /// Adds sphere `i` centred at `x`.
    pub(crate) fn insert(&mut self, i: u32, x: DVec3) {
        let k = self.key(x);
        self.cells.entry(k).or_default().push(i);
    }

    /// Calls `f` with every sphere in the 27 cells around `x`; stops early if `f` returns
    /// true, and then returns true.
    pub(crate) fn any_near(&self, x: DVec3, mut f: impl FnMut(u32) -> bool) -> bool {
        let [a, b, c] = self.key(x);
        for i in a.saturating_sub(1)..=a.saturating_add(1) {
            for j in b.saturating_sub(1)..=b.saturating_add(1) {
                for k in c.saturating_sub(1)..=c.saturating_add(1) {
                    if let Some(list) = self.cells.get(&[i, j, k]) {
                        if list.iter().any(|&p| f(p)) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }
}

/// How far a sphere (centre `x`, radius `r`) is from leaving the box [min, max]: ≥ 0 when it
/// lies entirely inside, minus the depth it sticks out otherwise.
pub(crate) fn box_clearance(min: DVec3, max: DVec3, x: DVec3, r: f64) -> f64 {
    (x - min).min(max - x).min_element() - r
}

/// The walls' faces at t = 0, as the placement and the start check see them, with the
/// candidates of each place in the domain (a mesh's triangles near it only).
pub(crate) struct WallClearance<'a> {
    faces: &'a [WallFace],
    candidates: WallCandidates,
}

impl<'a> WallClearance<'a> {
    /// For spheres of radius at most `r_max` (m) in the domain `[lo, hi]`.
    pub(crate) fn new(faces: &'a [WallFace], (lo, hi): (DVec3, DVec3), r_max: f64) -> Self {
        // Twice the radius: a sphere that overlaps a triangle is nearer than its radius.
        let candidates = WallCandidates::new(faces, &[lo, hi], 2.0 * r_max, 0.0);
        WallClearance { faces, candidates }
    }

    /// Whether a sphere (centre `x`, radius `r` ≤ the `r_max` given) touches or crosses a
    /// wall: is not on the particles' side of each (inside a box or a cylinder, off a
    /// cone's or a mesh's sheet, on the side a plane's normal points to) clear of it.
    pub(crate) fn touches(&self, x: DVec3, r: f64) -> bool {
        let mut touches = false;
        self.candidates.for_each(x, |f| {
            touches |= self.faces[f as usize].distance(x, 0.0) < r;
        });
        touches
    }

    /// The first wall (by index) that a sphere (centre `x`, radius `r`) overlaps by more
    /// than `tolerance · r`, and its clearance (m, negative: minus the overlap depth).
    pub(crate) fn first_overlapped(
        &self,
        x: DVec3,
        r: f64,
        tolerance: f64,
    ) -> Option<(usize, f64)> {
        // Faces come in ascending order, so wall by wall: the nearest face of the wall at
        // hand, and the first wall found overlapped.
        let overlapped = |c: f64| c < -tolerance * r;
        // (wall, its nearest face's clearance)
        let mut current: Option<(usize, f64)> = None;
        let mut found: Option<(usize, f64)> = None;
        self.candidates.for_each(x, |f| {
            let face = &self.faces[f as usize];
            let (w, c) = (face.wall as usize, face.distance(x, 0.0) - r);
            match current.as_mut() {
                Some((at, best)) if *at == w => *best = best.min(c),
                _ => {
                    if found.is_none() {
                        found = current.filter(|&(_, c)| overlapped(c));
                    }
                    current = Some((w, c));
                }
            }
        });
        found.or(current.filter(|&(_, c)| overlapped(c)))
    }
}

/// `[x, y, z]` with short numbers, for messages.
pub(crate) fn fmt_vec(v: DVec3) -> String {
    use crate::scene::errors::fmt_num;
    format!("[{}, {}, {}]", fmt_num(v.x), fmt_num(v.y), fmt_num(v.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::{WallShape, WallSpec};

    #[test]
    fn grid_finds_neighbours_across_cell_faces() {
        let mut g = CellGrid::new(1.0);
        g.insert(0, DVec3::new(0.99, 0.0, 0.0));
        g.insert(1, DVec3::new(5.0, 0.0, 0.0));
        let mut seen = Vec::new();
        g.any_near(DVec3::new(1.01, 0.0, 0.0), |i| {
            seen.push(i);
            false
        });
        assert_eq!(seen, vec![0]);
    }

    #[test]
    fn clearances() {
        let b = box_clearance(DVec3::ZERO, DVec3::ONE, DVec3::splat(0.5), 0.1);
        assert!((b - 0.4).abs() < 1e-12);
        let w = WallSpec {
            name: "floor".into(),
            shape: WallShape::Plane {
                point: DVec3::ZERO,
                normal: DVec3::Z,
            },
            material: 0,
            motion: Default::default(),
            until: None,
        };
        let faces = crate::walls::faces(&[w]).expect("faces");
        let walls = WallClearance::new(&faces, (DVec3::splat(-5.0), DVec3::splat(5.0)), 0.1);
        let (x, r) = (DVec3::new(3.0, 0.0, 0.05), 0.1);
        assert!(walls.touches(x, r));
        let (wall, c) = walls.first_overlapped(x, r, 0.1).expect("overlapped");
        assert!(wall == 0 && (c + 0.05).abs() < 1e-12, "{c}");
        // Within the tolerance, or clear of it.
        assert!(walls.first_overlapped(x, r, 0.6).is_none());
        assert!(!walls.touches(DVec3::new(3.0, 0.0, 0.15), r));
    }
}

//! Geometry shared by the particle sources: a hashed cell grid for O(n) overlap tests, and
//! the clearance between a sphere and the domain or a wall.

use std::collections::HashMap;

use glam::DVec3;

use crate::walls::WallSpec;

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

/// Clearance of a sphere from a wall: ≥ 0 when the sphere is on the particles' side (inside
/// a box or a cylinder, off a cone's sheet, on the side a plane's normal points to) without
/// touching it, minus the overlap depth otherwise.
pub(crate) fn wall_clearance(w: &WallSpec, x: DVec3, r: f64) -> f64 {
    w.shape.clearance(x) - r
}

/// `[x, y, z]` with short numbers, for messages.
pub(crate) fn fmt_vec(v: DVec3) -> String {
    use crate::scene::errors::fmt_num;
    format!("[{}, {}, {}]", fmt_num(v.x), fmt_num(v.y), fmt_num(v.z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::WallShape;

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
        assert!((wall_clearance(&w, DVec3::new(3.0, 0.0, 0.05), 0.1) + 0.05).abs() < 1e-12);
    }
}

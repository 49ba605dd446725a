//! The fixed grid of blocks that cuts the domain: which block owns a position, what region a
//! block covers and who its neighbours are.
//!
//! Boundary blocks extend to infinity outwards, so a particle that leaves the domain is still
//! owned (by the nearest boundary block) and never lost.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// An axis-aligned region, possibly unbounded on some sides (`±inf`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Lower corner (m); components may be `-inf`.
    pub lo: DVec3,
    /// Upper corner (m); components may be `+inf`.
    pub hi: DVec3,
}

impl Region {
    /// Squared distance (m²) from `p` to the region (0 inside).
    #[inline]
    pub fn distance_squared(&self, p: DVec3) -> f64 {
        let dx = (self.lo.x - p.x).max(0.0).max(p.x - self.hi.x);
        let dy = (self.lo.y - p.y).max(0.0).max(p.y - self.hi.y);
        let dz = (self.lo.z - p.z).max(0.0).max(p.z - self.hi.z);
        dx * dx + dy * dy + dz * dz
    }

    /// Whether `p` is at least `margin` inside every finite face.
    #[inline]
    pub fn contains_with_margin(&self, p: DVec3, margin: f64) -> bool {
        p.x >= self.lo.x + margin
            && p.x <= self.hi.x - margin
            && p.y >= self.lo.y + margin
            && p.y <= self.hi.y - margin
            && p.z >= self.lo.z + margin
            && p.z <= self.hi.z - margin
    }
}

/// The Bx×By×Bz block decomposition of a domain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BlockGrid {
    /// Lower corner of the domain (m).
    pub min: DVec3,
    /// Upper corner of the domain (m).
    pub max: DVec3,
    /// Number of blocks along each axis.
    pub dims: [u32; 3],
}

impl BlockGrid {
    /// A grid of `dims` blocks over `[min, max]`.
    pub fn new(min: DVec3, max: DVec3, dims: [u32; 3]) -> Self {
        BlockGrid { min, max, dims }
    }

    /// Total number of blocks.
    pub fn len(&self) -> usize {
        self.dims[0] as usize * self.dims[1] as usize * self.dims[2] as usize
    }

    /// Whether the grid has no block (never true for a valid grid).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Width of one block along each axis (m).
    pub fn block_size(&self) -> DVec3 {
        (self.max - self.min)
            / DVec3::new(
                self.dims[0] as f64,
                self.dims[1] as f64,
                self.dims[2] as f64,
            )
    }

    /// Id of the block with grid coordinates `c` (x fastest).
    pub fn id_of(&self, c: [u32; 3]) -> u32 {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Grid coordinates of block `id`.
    pub fn coords_of(&self, id: u32) -> [u32; 3] {
        let x = id % self.dims[0];
        let y = (id / self.dims[0]) % self.dims[1];
        let z = id / (self.dims[0] * self.dims[1]);
        [x, y, z]
    }

    fn axis_index(&self, axis: usize, value: f64) -> u32 {
        let lo = self.min[axis];
        let width = (self.max[axis] - lo) / self.dims[axis] as f64;
        let f = ((value - lo) / width).floor();
        if f.is_nan() || f < 0.0 {
            0
        } else if f >= (self.dims[axis] - 1) as f64 {
            self.dims[axis] - 1
        } else {
            f as u32
        }
    }

    /// Id of the block that owns position `p` (clamped: outside the domain, the nearest
    /// boundary block).
    pub fn owner_of(&self, p: DVec3) -> u32 {
        self.id_of([
            self.axis_index(0, p.x),
            self.axis_index(1, p.y),
            self.axis_index(2, p.z),
        ])
    }

    /// Region owned by block `id`; boundary blocks extend to infinity outwards.
    pub fn region(&self, id: u32) -> Region {
        let c = self.coords_of(id);
        let size = self.block_size();
        let mut lo = DVec3::ZERO;
        let mut hi = DVec3::ZERO;
        for axis in 0..3 {
            let i = c[axis];
            lo[axis] = if i == 0 {
                f64::NEG_INFINITY
            } else {
                self.min[axis] + size[axis] * i as f64
            };
            hi[axis] = if i + 1 == self.dims[axis] {
                f64::INFINITY
            } else {
                self.min[axis] + size[axis] * (i + 1) as f64
            };
        }
        Region { lo, hi }
    }

    /// The up-to-26 neighbours of block `id`, ascending.
    pub fn neighbours(&self, id: u32) -> Vec<u32> {
        let c = self.coords_of(id);
        let mut out = Vec::with_capacity(26);
        for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dx == 0 && dy == 0 && dz == 0 {
                        continue;
                    }
                    let n = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                    if (0..3).all(|a| n[a] >= 0 && n[a] < self.dims[a] as i64) {
                        out.push(self.id_of([n[0] as u32, n[1] as u32, n[2] as u32]));
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> BlockGrid {
        BlockGrid::new(DVec3::ZERO, DVec3::new(3.0, 2.0, 4.0), [3, 2, 4])
    }

    #[test]
    fn ids_and_coords_round_trip() {
        let g = grid();
        for id in 0..g.len() as u32 {
            assert_eq!(g.id_of(g.coords_of(id)), id);
        }
    }

    #[test]
    fn owner_is_clamped_and_inside_region() {
        let g = grid();
        for p in [
            DVec3::new(0.5, 0.5, 0.5),
            DVec3::new(2.99, 1.99, 3.99),
            DVec3::new(-5.0, 10.0, 2.5),
            DVec3::new(1.0, 1.0, 1.0),
        ] {
            let o = g.owner_of(p);
            assert_eq!(g.region(o).distance_squared(p), 0.0, "{p:?} owner {o}");
        }
        assert_eq!(
            g.owner_of(DVec3::new(f64::NAN, 0.5, 0.5)),
            g.id_of([0, 0, 0])
        );
    }

    #[test]
    fn neighbours_are_symmetric_and_bounded() {
        let g = grid();
        for id in 0..g.len() as u32 {
            let n = g.neighbours(id);
            assert!(n.len() <= 26 && !n.contains(&id));
            for &m in &n {
                assert!(g.neighbours(m).contains(&id));
            }
        }
        // An interior block of a 3x3x3 grid has 26 neighbours.
        let g3 = BlockGrid::new(DVec3::ZERO, DVec3::ONE, [3, 3, 3]);
        assert_eq!(g3.neighbours(g3.id_of([1, 1, 1])).len(), 26);
    }
}

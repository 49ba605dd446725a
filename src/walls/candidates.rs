//! Which wall faces a particle may touch: every unbounded face (planes, cylinders, cones),
//! and of a mesh's triangles only those near the particle. Used at each list build of a
//! block (over the box of its particles) and to check that particles start clear of the
//! walls (over the domain).
//!
//! A mesh may have tens of thousands of triangles and a block thousands of particles, so
//! testing every pair at each list build would cost more than the steps in between. The
//! triangles are binned instead into a grid over the box of the particles: each
//! into the cells its own box, grown by the largest reach (radius + skin), overlaps. A
//! particle then tests the unbounded faces and the triangles of its cell. A triangle
//! within a particle's reach has the particle inside its grown box, so it is in the
//! particle's cell: nothing within reach is missed, whatever the cell size.

use glam::DVec3;

use super::WallFace;

/// Cells along the longest side of the particles' box, at most.
const MAX_CELLS_PER_SIDE: f64 = 64.0;

/// The faces each particle of a region may touch (see the module's documentation).
pub struct WallCandidates {
    /// Faces without bounds, ascending.
    unbounded: Vec<u16>,
    /// The grid's lower corner and cell size (m).
    lo: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// Cell `c`'s triangles are `triangles[starts[c]..starts[c + 1]]`, ascending.
    starts: Vec<u32>,
    triangles: Vec<u16>,
}

impl WallCandidates {
    /// The candidates of `walls` at time `t` for particles inside the box of the points
    /// `x` that reach at most `reach` (m) beyond their centres.
    pub fn new(walls: &[WallFace], x: &[DVec3], reach: f64, t: f64) -> Self {
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for &p in x {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let mut unbounded = Vec::new();
        let mut boxes = Vec::new();
        for (f, face) in walls.iter().enumerate() {
            match face.bounds(t) {
                None => unbounded.push(f as u16),
                Some((flo, fhi)) => {
                    let (flo, fhi) = ((flo - reach).max(lo), (fhi + reach).min(hi));
                    if flo.cmple(fhi).all() {
                        boxes.push((f as u16, flo, fhi));
                    }
                }
            }
        }
        // Without triangles, one cell holds nothing.
        let extent = if x.is_empty() || boxes.is_empty() {
            DVec3::ZERO
        } else {
            hi - lo
        };
        let cell = (2.0 * reach)
            .max(extent.max_element() / MAX_CELLS_PER_SIDE)
            .max(f64::MIN_POSITIVE);
        let dims = (extent / cell)
            .floor()
            .as_uvec3()
            .to_array()
            .map(|d| d as usize + 1);
        let mut grid = WallCandidates {
            unbounded,
            lo,
            cell,
            dims,
            starts: vec![0; dims[0] * dims[1] * dims[2] + 1],
            triangles: Vec::new(),
        };
        // Count, then fill in face order, so each cell's list ascends.
        for &(_, flo, fhi) in &boxes {
            grid.for_cells(flo, fhi, |c, starts| starts[c + 1] += 1);
        }
        for c in 0..grid.starts.len() - 1 {
            grid.starts[c + 1] += grid.starts[c];
        }
        let mut next: Vec<u32> = grid.starts[..grid.starts.len() - 1].to_vec();
        grid.triangles = vec![0; grid.starts[grid.starts.len() - 1] as usize];
        let mut triangles = std::mem::take(&mut grid.triangles);
        for &(f, flo, fhi) in &boxes {
            grid.for_cells(flo, fhi, |c, _| {
                triangles[next[c] as usize] = f;
                next[c] += 1;
            });
        }
        grid.triangles = triangles;
        grid
    }

    /// The cell coordinates of `p`, clamped to the grid.
    fn coords(&self, p: DVec3) -> [usize; 3] {
        let q = ((p - self.lo) / self.cell).floor();
        std::array::from_fn(|a| (q[a].max(0.0) as usize).min(self.dims[a] - 1))
    }

    /// Calls `f` with every cell that the box `[lo, hi]` overlaps (and the cell starts).
    fn for_cells(&mut self, lo: DVec3, hi: DVec3, mut f: impl FnMut(usize, &mut [u32])) {
        let (a, b) = (self.coords(lo), self.coords(hi));
        for k in a[2]..=b[2] {
            for j in a[1]..=b[1] {
                for i in a[0]..=b[0] {
                    f(i + self.dims[0] * (j + self.dims[1] * k), &mut self.starts);
                }
            }
        }
    }

    /// Calls `f` with each face a particle at `p` may touch, in ascending face order.
    pub fn for_each(&self, p: DVec3, mut f: impl FnMut(u16)) {
        let [i, j, k] = self.coords(p);
        let c = i + self.dims[0] * (j + self.dims[1] * k);
        let cell = &self.triangles[self.starts[c] as usize..self.starts[c + 1] as usize];
        // Merge the two ascending lists.
        let (mut u, mut m) = (0, 0);
        while u < self.unbounded.len() || m < cell.len() {
            let take_unbounded =
                m == cell.len() || (u < self.unbounded.len() && self.unbounded[u] < cell[m]);
            if take_unbounded {
                f(self.unbounded[u]);
                u += 1;
            } else {
                f(cell[m]);
                m += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::{faces, WallMotion, WallShape, WallSpec};

    #[test]
    fn every_face_within_reach_is_a_candidate_in_order() {
        // A plane, a floor of 2 × 20 × 20 triangles, another plane: faces 0, 1..=800, 801.
        let n = 20;
        let h = 0.05;
        let mut triangles = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let at = |a: usize, b: usize| DVec3::new(a as f64 * h, b as f64 * h, 0.0);
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        let wall = |shape| WallSpec {
            name: "w".into(),
            shape,
            material: 0,
            motion: WallMotion::Fixed,
            until: None,
        };
        let plane = |z: f64| WallShape::Plane {
            point: DVec3::new(0.0, 0.0, z),
            normal: DVec3::Z,
        };
        let walls = faces(&[
            wall(plane(-1.0)),
            wall(WallShape::Mesh { triangles }),
            wall(plane(-2.0)),
        ])
        .unwrap();
        // Particles scattered over and above the floor.
        let x: Vec<DVec3> = (0..500)
            .map(|k| {
                let f = |m: u64| ((k as u64 * m) % 1000) as f64 / 1000.0;
                DVec3::new(
                    f(7919) * 1.1 - 0.05,
                    f(104_729) * 1.1 - 0.05,
                    f(1_299_709) * 0.3,
                )
            })
            .collect();
        let reach = 0.04;
        let grid = WallCandidates::new(&walls, &x, reach, 0.0);
        let mut tested = 0;
        for &p in &x {
            let mut got = Vec::new();
            grid.for_each(p, |f| got.push(f));
            tested += got.len();
            assert!(
                got.windows(2).all(|w| w[0] < w[1]),
                "not ascending: {got:?}"
            );
            for (f, face) in walls.iter().enumerate() {
                if face.distance(p, 0.0) < reach {
                    assert!(
                        got.contains(&(f as u16)),
                        "face {f} within reach of {p} missed"
                    );
                }
            }
        }
        // And it does prune: far fewer than every face for every particle.
        assert!(tested < x.len() * walls.len() / 10, "{tested} tests");
    }
}

//! Linked cells: particles binned into a uniform grid of cubic cells no smaller than the
//! interaction range, so that every partner of a particle lies in its own or one of the 26
//! adjacent cells.
//!
//! The grid covers the bounding box of the positions given; its cell count is capped so that
//! a stray particle far away cannot make it explode in memory (cells then grow, which keeps
//! the search correct and only costs speed).

use glam::DVec3;

/// A cell grid with particles sorted by cell (counting sort).
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    origin: DVec3,
    inv_size: f64,
    dims: [usize; 3],
    /// `start[c]..start[c+1]` indexes `sorted` for cell `c`.
    start: Vec<u32>,
    /// Particle indices sorted by cell.
    sorted: Vec<u32>,
    /// Cell of each particle.
    cell_of: Vec<u32>,
}

impl CellGrid {
    /// Bins `x` into cells of at least `min_size` (m). `max_cells` caps the grid size.
    pub fn build(x: &[DVec3], min_size: f64, max_cells: usize) -> CellGrid {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in x {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        if x.is_empty() {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        let extent = (hi - lo).max(DVec3::splat(0.0));
        let mut size = min_size;
        let mut dims;
        loop {
            dims = [
                ((extent.x / size).floor() as usize + 1).max(1),
                ((extent.y / size).floor() as usize + 1).max(1),
                ((extent.z / size).floor() as usize + 1).max(1),
            ];
            let total = dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]);
            if total <= max_cells.max(1) {
                break;
            }
            size *= 1.5;
        }
        let n_cells = dims[0] * dims[1] * dims[2];
        let inv_size = 1.0 / size;
        let mut grid = CellGrid {
            origin: lo,
            inv_size,
            dims,
            start: vec![0; n_cells + 1],
            sorted: vec![0; x.len()],
            cell_of: Vec::with_capacity(x.len()),
        };
        for p in x {
            let c = grid.cell_index(*p);
            grid.cell_of.push(c as u32);
            grid.start[c + 1] += 1;
        }
        for c in 0..n_cells {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        for (i, &c) in grid.cell_of.iter().enumerate() {
            let slot = &mut fill[c as usize];
            grid.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
        grid
    }

    fn coord(&self, axis: usize, v: f64) -> usize {
        let f = ((v - self.origin[axis]) * self.inv_size).floor();
        if f.is_nan() || f < 0.0 {
            0
        } else {
            (f as usize).min(self.dims[axis] - 1)
        }
    }

    /// Cell index of a position (clamped into the grid).
    pub fn cell_index(&self, p: DVec3) -> usize {
        let cx = self.coord(0, p.x);
        let cy = self.coord(1, p.y);
        let cz = self.coord(2, p.z);
        cx + self.dims[0] * (cy + self.dims[1] * cz)
    }

    /// Cell of particle `i`.
    pub fn cell_of(&self, i: usize) -> usize {
        self.cell_of[i] as usize
    }

    /// Particles in cell `c`.
    pub fn particles_in(&self, c: usize) -> &[u32] {
        &self.sorted[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// All particle indices, sorted by cell.
    pub fn sorted(&self) -> &[u32] {
        &self.sorted
    }

    /// Calls `f` with every cell adjacent to (or equal to) cell `c`.
    #[inline]
    pub fn for_each_adjacent(&self, c: usize, mut f: impl FnMut(usize)) {
        let cx = c % self.dims[0];
        let cy = (c / self.dims[0]) % self.dims[1];
        let cz = c / (self.dims[0] * self.dims[1]);
        let z0 = cz.saturating_sub(1);
        let z1 = (cz + 1).min(self.dims[2] - 1);
        let y0 = cy.saturating_sub(1);
        let y1 = (cy + 1).min(self.dims[1] - 1);
        let x0 = cx.saturating_sub(1);
        let x1 = (cx + 1).min(self.dims[0] - 1);
        for z in z0..=z1 {
            for y in y0..=y1 {
                let row = self.dims[0] * (y + self.dims[1] * z);
                for x in x0..=x1 {
                    f(row + x);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_particle_is_in_exactly_one_cell() {
        let x: Vec<DVec3> = (0..500)
            .map(|i| {
                let f = i as f64;
                DVec3::new(
                    (f * 0.37).sin(),
                    (f * 0.11).cos() * 2.0,
                    (f * 0.05).sin() * 3.0,
                )
            })
            .collect();
        let g = CellGrid::build(&x, 0.3, 1 << 20);
        let mut seen = vec![0; x.len()];
        for c in 0..g.start.len() - 1 {
            for &i in g.particles_in(c) {
                seen[i as usize] += 1;
                assert_eq!(g.cell_of(i as usize), c);
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }

    #[test]
    fn cap_grows_cells_instead_of_memory() {
        let x = vec![DVec3::ZERO, DVec3::splat(1.0e6)];
        let g = CellGrid::build(&x, 1.0e-3, 1000);
        assert!(g.start.len() <= 1001);
    }
}

//! Letting in the spheres of the scene's inlets (`[[inlets]]`).
//!
//! Batch b of an inlet is due at the first time step whose time reaches the batch's. Every
//! block computes the same batch (it depends only on the seed, the inlet and b) and keeps
//! the spheres whose centres it owns. Such a sphere enters, at the start of the step, after
//! the inbox, if it touches no particle the block holds (owned or ghost: the halo holds every
//! particle that could touch a sphere of the block's region), no wall at that time, and no
//! sphere of an earlier batch due at the same step (whoever owns it: the test is the same on
//! every block). Entering spheres touch nothing, so in that first step they exert no force
//! on the neighbours that do not know them yet; from the next step, the full ghost sets the
//! block sends carry them. The decisions depend only on bitwise-identical states, so the
//! run is the same whatever the blocks.

use glam::DVec3;

use super::{Block, RegionSums};
use crate::particles::ParticleState;
use crate::physics::ContactLaw;
use crate::scene::sources::space::CellGrid;

/// A batch due at this step: its inlet, its index and its spheres (centre, radius).
struct DueBatch {
    inlet: usize,
    batch: u64,
    spheres: Vec<(DVec3, f64)>,
}

impl<L: ContactLaw> Block<L> {
    /// Lets in the spheres of the batches due at actor step `step` whose centres this block
    /// owns (at whole time steps, not on the last).
    pub(crate) fn admit_inlets(&mut self, step: u64) {
        let params = &self.params;
        let Some(n) = self.clock.whole_step(params, step) else {
            return;
        };
        if self.clock.is_last(params, step) {
            return;
        }
        let t = self.clock.time(params, step);
        // (inlet, batch, its spheres) due now, in inlet then batch order.
        let mut due: Vec<DueBatch> = Vec::new();
        for (i, inlet) in params.inlets.iter().enumerate() {
            loop {
                let b = self.next_batch[i];
                let tb = inlet.batch_time(b);
                if tb >= inlet.until || inlet.due_step(b, params.dt) > n {
                    break;
                }
                self.next_batch[i] += 1;
                due.push(DueBatch {
                    inlet: i,
                    batch: b,
                    spheres: inlet.batch(params.seed, i, b),
                });
            }
        }
        let mine = |x: DVec3| params.grid.owner_of(x) == self.id;
        if !due.iter().any(|d| d.spheres.iter().any(|&(x, _)| mine(x))) {
            return;
        }
        // The particles the block holds, and the spheres of the batches before, bucketed by
        // cells of the largest diameter (every sphere that can touch another lies in the 27
        // cells around it).
        let reach = 2.0 * params.max_radius;
        let p = &self.p;
        let mut held = CellGrid::new(reach);
        for (k, &x) in p.x.iter().enumerate() {
            held.insert(k as u32, x);
        }
        let mut earlier = CellGrid::new(reach);
        let mut earlier_spheres: Vec<(DVec3, f64)> = Vec::new();
        let walls = &params.walls;
        let inlets = params.inlets.len() as u64;
        let mut entering: Vec<(usize, ParticleState)> = Vec::new();
        for d in &due {
            let (i, spheres) = (d.inlet, &d.spheres);
            let inlet = &params.inlets[i];
            let first_id =
                params.first_inserted_id + (d.batch * inlets + i as u64) * params.inlet_id_stride;
            for (j, &(x, r)) in spheres.iter().enumerate() {
                if !mine(x) {
                    continue;
                }
                let touches_held = held.any_near(x, |k| {
                    let k = k as usize;
                    let reach = r + p.radius[k];
                    (x - p.x[k]).length_squared() <= reach * reach
                });
                let touches_earlier = earlier.any_near(x, |k| {
                    let (xk, rk) = earlier_spheres[k as usize];
                    (x - xk).length_squared() <= (r + rk) * (r + rk)
                });
                let touches_wall = walls.iter().any(|f| f.distance(x, t) <= r);
                if touches_held || touches_earlier || touches_wall {
                    continue;
                }
                let id = first_id + j as u64;
                let state = ParticleState::sphere(
                    id,
                    x,
                    inlet.velocity,
                    DVec3::ZERO,
                    (r, inlet.density),
                    inlet.material,
                );
                entering.push((i, state));
            }
            for &(x, r) in spheres.iter() {
                earlier.insert(earlier_spheres.len() as u32, x);
                earlier_spheres.push((x, r));
            }
        }
        if entering.is_empty() {
            return;
        }
        for (i, s) in &entering {
            let sums: &mut RegionSums = &mut self.inserted[*i];
            sums.count += 1;
            sums.mass.add(1.0 / s.inv_mass);
        }
        // The lists index the particles: save the histories by ids before the layout
        // changes, and rebuild before the forces.
        self.extract_histories();
        let states: Vec<ParticleState> = entering.into_iter().map(|(_, s)| s).collect();
        self.p.push_owned_keep_ghosts(&states);
        self.owned_changed = true;
        self.needs_rebuild = true;
    }
}

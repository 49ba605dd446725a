//! Applying a step's inbox to the block's particle layout: arrivals become owned particles,
//! full ghost sets replace a neighbour's ghost section, updates overwrite ghost kinematics
//! in place (velocities copied, positions drifted as the owner drifted them).
//!
//! A layout change (arrivals or a full set) invalidates the local indices of the Verlet
//! lists, so the current contact histories are first extracted by global ids
//! (`Block::extract_histories`) and the lists are rebuilt before the next force
//! computation.

use glam::DVec3;

use super::halo::buffers;
use super::{Block, BlockError, GhostPayload, GhostSection, HaloMsg, PairHistory, WallHistory};
use crate::physics::ContactLaw;

impl<L: ContactLaw> Block<L> {
    /// Saves the histories of the current contacts by global ids, unless already saved.
    pub(crate) fn extract_histories(&mut self) {
        if self.carried_valid {
            return;
        }
        self.carried.pairs.clear();
        self.carried.walls.clear();
        if L::HAS_HISTORY {
            let fresh = L::History::default();
            for (k, h) in self.pair_history.iter().enumerate() {
                if *h != fresh {
                    self.carried.pairs.push(PairHistory {
                        lo: self.p.id[self.pairs.ab[k].0 as usize],
                        hi: self.p.id[self.pairs.ab[k].1 as usize],
                        history: *h,
                    });
                }
            }
            for (k, h) in self.wall_history.iter().enumerate() {
                if *h != fresh {
                    self.carried.walls.push(WallHistory {
                        id: self.p.id[self.wall_list.particle[k] as usize],
                        face: self.wall_list.face[k],
                        history: *h,
                    });
                }
            }
        }
        self.carried_valid = true;
    }

    /// The step size the senders of this step's messages drifted their particles by: the
    /// one this block's own last step used (all clocks agree). Ghost updates are drifted by
    /// it (see [`GhostPayload::Update`]).
    fn sender_drift_step(&self) -> f64 {
        self.clock.dt_prev()
    }

    /// Applies the messages for step `step` (one per neighbour, sorted by sender).
    pub(crate) fn apply_inbox(
        &mut self,
        step: u64,
        inbox: Vec<(u32, HaloMsg<L::History>)>,
    ) -> Result<(), BlockError> {
        let block = self.id;
        let bad = |from: u32, detail: String| BlockError::BadMessage {
            block,
            step,
            from,
            detail,
        };
        for (_, m) in &inbox {
            self.clock.receive(m.probe);
        }
        if inbox.len() != self.neighbours.len() {
            return Err(bad(
                u32::MAX,
                format!(
                    "{} messages for {} neighbours",
                    inbox.len(),
                    self.neighbours.len()
                ),
            ));
        }
        let own_section = self
            .ghost_sections
            .last()
            .is_some_and(|s| s.from == self.id);
        if !inbox.iter().any(|(_, m)| m.is_structural())
            && self.departed.id.is_empty()
            && !own_section
        {
            return self.apply_updates(step, inbox);
        }
        self.extract_histories();
        let dt = self.sender_drift_step();
        // Take the old ghosts out, append the arrivals to the owned particles, then lay the
        // ghost sections out again in neighbour order.
        let n_owned = self.p.n_owned;
        let old_id = self.p.id.split_off(n_owned);
        let old_x = self.p.x.split_off(n_owned);
        let old_v = self.p.v.split_off(n_owned);
        let old_w = self.p.omega.split_off(n_owned);
        let old_r = self.p.radius.split_off(n_owned);
        let old_m = self.p.inv_mass.split_off(n_owned);
        let old_mat = self.p.material.split_off(n_owned);
        self.p.x_list.truncate(n_owned);
        let old_sections = std::mem::take(&mut self.ghost_sections);
        for (_, msg) in &inbox {
            if !msg.arrivals.is_empty() {
                self.owned_changed = true;
            }
            for a in &msg.arrivals {
                self.p.push_owned(a);
            }
            self.carried.pairs.extend_from_slice(&msg.pair_history);
            self.carried.walls.extend_from_slice(&msg.wall_history);
        }
        let mut start = 0u32;
        for (k, (from, msg)) in inbox.into_iter().enumerate() {
            if from != self.neighbours[k] {
                return Err(bad(from, format!("expected block {}", self.neighbours[k])));
            }
            let len = match msg.ghosts {
                GhostPayload::Full(set) => {
                    let n = set.id.len();
                    if [set.radius.len(), set.inv_mass.len(), set.material.len()]
                        .iter()
                        .chain([set.x.len(), set.v.len()].iter())
                        .any(|&l| l != n)
                        || (!set.omega.is_empty() && set.omega.len() != n)
                    {
                        return Err(bad(from, "ghost set arrays of unequal length".into()));
                    }
                    self.p.id.extend_from_slice(&set.id);
                    self.p.x.extend_from_slice(&set.x);
                    self.p.v.extend_from_slice(&set.v);
                    if set.omega.is_empty() {
                        self.p.omega.extend(std::iter::repeat_n(DVec3::ZERO, n));
                    } else {
                        self.p.omega.extend_from_slice(&set.omega);
                    }
                    self.p.radius.extend_from_slice(&set.radius);
                    self.p.inv_mass.extend_from_slice(&set.inv_mass);
                    self.p.material.extend_from_slice(&set.material);
                    n
                }
                GhostPayload::Update { v, omega } => {
                    let Some(old) = old_sections.iter().find(|s| s.from == from) else {
                        return Err(bad(from, "ghost update before any full set".into()));
                    };
                    let (s, n) = (old.start as usize, old.len as usize);
                    if v.len() != n || (!omega.is_empty() && omega.len() != n) {
                        return Err(bad(
                            from,
                            format!("ghost update of {} particles for a set of {n}", v.len()),
                        ));
                    }
                    self.p.id.extend_from_slice(&old_id[s..s + n]);
                    // The owner's drift, repeated on the same bits (see `GhostPayload::Update`).
                    self.p
                        .x
                        .extend(old_x[s..s + n].iter().zip(&v).map(|(&x, &v)| x + v * dt));
                    self.p.v.extend_from_slice(&v);
                    if omega.is_empty() {
                        self.p.omega.extend_from_slice(&old_w[s..s + n]);
                    } else {
                        self.p.omega.extend_from_slice(&omega);
                    }
                    self.p.radius.extend_from_slice(&old_r[s..s + n]);
                    self.p.inv_mass.extend_from_slice(&old_m[s..s + n]);
                    self.p.material.extend_from_slice(&old_mat[s..s + n]);
                    buffers::give(v);
                    buffers::give(omega);
                    n
                }
            };
            self.ghost_sections.push(GhostSection {
                from,
                start,
                len: len as u32,
            });
            start += len as u32;
        }
        // Particles this block handed off last step: ghosts of its own for this one step.
        let departed = std::mem::take(&mut self.departed);
        if !departed.id.is_empty() {
            let n = departed.id.len();
            self.p.id.extend_from_slice(&departed.id);
            self.p.x.extend_from_slice(&departed.x);
            self.p.v.extend_from_slice(&departed.v);
            self.p.omega.extend_from_slice(&departed.omega);
            self.p.radius.extend_from_slice(&departed.radius);
            self.p.inv_mass.extend_from_slice(&departed.inv_mass);
            self.p.material.extend_from_slice(&departed.material);
            self.ghost_sections.push(GhostSection {
                from: self.id,
                start,
                len: n as u32,
            });
        }
        drop((old_x, old_v));
        let total = self.p.id.len();
        self.p.x_list.resize(total, DVec3::ZERO);
        self.needs_rebuild = true;
        Ok(())
    }

    fn apply_updates(
        &mut self,
        step: u64,
        inbox: Vec<(u32, HaloMsg<L::History>)>,
    ) -> Result<(), BlockError> {
        let base = self.p.n_owned;
        let dt = self.sender_drift_step();
        let half = 0.5 * self.params.skin;
        let limit = half * half;
        for (k, (from, msg)) in inbox.into_iter().enumerate() {
            let section = self.ghost_sections.get(k).copied().unwrap_or_default();
            let block = self.id;
            let bad = |detail: String| BlockError::BadMessage {
                block,
                step,
                from,
                detail,
            };
            if section.from != from {
                return Err(bad("message from an unexpected sender".into()));
            }
            let GhostPayload::Update { v, omega } = msg.ghosts else {
                return Err(bad("unexpected full set".into()));
            };
            let n = section.len as usize;
            if v.len() != n || (!omega.is_empty() && omega.len() != n) {
                return Err(bad(format!(
                    "ghost update of {} particles for a set of {n}",
                    v.len()
                )));
            }
            let s = base + section.start as usize;
            // The owner's drift, repeated on the same bits (see `GhostPayload::Update`).
            let dst = &mut self.p.x[s..s + n];
            if self.ghost_moved_since_list {
                for (d, &vn) in dst.iter_mut().zip(&v) {
                    *d += vn * dt;
                }
            } else {
                // Drift and watch the displacement since the list build in one pass.
                let mut moved = false;
                for ((d, &vn), &x0) in dst.iter_mut().zip(&v).zip(&self.p.x_list[s..s + n]) {
                    let xn = *d + vn * dt;
                    *d = xn;
                    moved |= (xn - x0).length_squared() > limit;
                }
                self.ghost_moved_since_list = moved;
            }
            self.p.v[s..s + n].copy_from_slice(&v);
            if !omega.is_empty() {
                self.p.omega[s..s + n].copy_from_slice(&omega);
            }
            buffers::give(v);
            buffers::give(omega);
        }
        Ok(())
    }
}

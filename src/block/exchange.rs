//! Exchanges: handing off particles that left the block, choosing which owned particles
//! each neighbour receives as ghosts, and producing the step's outgoing messages.
//!
//! A block exchanges when one of its owned particles has moved more than skin/2 since its
//! last exchange (`x_exch`), or when one entered a sink: that particle is removed there, at
//! the step its own trajectory decides, whatever the blocks (its neighbours receive full
//! ghost sets without it, and drop its contacts at their next list build). Ghosts are chosen from `x_exch`, within the halo width
//! (2 r_max + skin) of the neighbour's region: then a particle stays within skin/2 of where it
//! was chosen until the next exchange, which is what makes the ghost sets sufficient for every
//! contact (see DESIGN.md, "Blocks, halos").
//!
//! A particle handed off at the end of step n is still sent as a ghost by its old owner in the
//! messages for step n+1 (to every neighbour but its new owner, which receives it as an
//! arrival), and kept by the old owner itself as a ghost of its own (`departed`) for that one
//! step; from step n+2 its new owner includes it in its own ghost sets.

use super::clock::Probe;
use super::halo::buffers;
use super::{
    Block, BlockError, GhostPayload, GhostSet, HaloMsg, PairHistory, SendList, WallHistory,
};
use crate::physics::ContactLaw;
use grainflow_runtime::Outbox;

/// Destination of an owned particle that stays.
const STAYS: u32 = u32::MAX;
/// Destination of an owned particle that entered a sink.
const REMOVED: u32 = u32::MAX - 1;

/// Whether destination `d` is a neighbour (the particle is handed off to it).
fn leaves(d: u32) -> bool {
    d != STAYS && d != REMOVED
}

impl<L: ContactLaw> Block<L> {
    /// Exchanges if needed; returns the messages for step `step + 1` when it did.
    pub(crate) fn exchange_if_needed(
        &mut self,
        step: u64,
    ) -> Result<Option<Vec<HaloMsg<L::History>>>, BlockError> {
        let n_owned = self.p.n_owned;
        if !self.owned_moved_since_exchange && !self.owned_in_sink {
            return Ok(None);
        }
        self.owned_moved_since_exchange = false;
        self.extract_histories();
        // Destination (neighbour index) of every owned particle.
        let mut dest = vec![STAYS; n_owned];
        let mut any_leaver = false;
        let check_sinks = std::mem::take(&mut self.owned_in_sink);
        for (i, d) in dest.iter_mut().enumerate() {
            if check_sinks {
                let x = self.p.x[i];
                if let Some(k) = self.params.sinks.iter().position(|s| s.contains(x)) {
                    *d = REMOVED;
                    self.removed[k].count += 1;
                    self.removed[k].mass.add(1.0 / self.p.inv_mass[i]);
                    continue;
                }
            }
            let owner = self.params.grid.owner_of(self.p.x[i]);
            if owner != self.id {
                match self.neighbours.binary_search(&owner) {
                    Ok(k) => {
                        *d = k as u32;
                        any_leaver = true;
                    }
                    Err(_) => {
                        return Err(BlockError::TooFast {
                            step,
                            particle: self.p.id[i],
                            from: self.id,
                            to: owner,
                        })
                    }
                }
            }
        }
        self.p.x_exch[..n_owned].copy_from_slice(&self.p.x[..n_owned]);
        let lists = self.select_ghosts(&dest);
        let mut out: Vec<HaloMsg<L::History>> = lists
            .iter()
            .map(|index| HaloMsg {
                arrivals: Vec::new(),
                pair_history: Vec::new(),
                wall_history: Vec::new(),
                probe: Probe::default(),
                ghosts: GhostPayload::Full(self.ghost_set(index)),
            })
            .collect();
        if any_leaver {
            self.hand_off(&dest, &mut out);
            let leavers: Vec<u32> = (0..n_owned as u32)
                .filter(|&i| leaves(dest[i as usize]))
                .collect();
            let mut departed = self.ghost_set(&leavers);
            if departed.omega.is_empty() {
                departed.omega = vec![glam::DVec3::ZERO; leavers.len()];
            }
            self.departed = departed;
            self.handoffs += leavers.len() as u64;
        }
        // Keep the stayers, in id order: the pair list is sorted by ids (the summation rule),
        // so id-ordered storage makes its accesses sequential; ids are spatially coherent
        // from the scene's sources, which keeps neighbours near in memory.
        let mut order: Vec<u32> = (0..n_owned as u32)
            .filter(|&i| dest[i as usize] == STAYS)
            .collect();
        order.sort_unstable_by_key(|&i| self.p.id[i as usize]);
        self.p.reorder_owned_keep_ghosts(&order);
        self.p.shrink();
        // The sets just sent include leavers: recompute them for the next step.
        self.send = lists
            .into_iter()
            .zip(&self.neighbours)
            .zip(&out)
            .map(|((_, &to), msg)| SendList {
                to,
                index: Vec::new(),
                ids: match &msg.ghosts {
                    GhostPayload::Full(set) => set.id.clone(),
                    GhostPayload::Update { .. } => Vec::new(),
                },
            })
            .collect();
        self.owned_changed = true;
        self.needs_rebuild = true;
        Ok(Some(out))
    }

    /// Moves the leavers' states and contact histories into the messages of their new owners.
    fn hand_off(&self, dest: &[u32], out: &mut [HaloMsg<L::History>]) {
        for (i, &d) in dest.iter().enumerate() {
            if leaves(d) {
                out[d as usize].arrivals.push(self.p.state(i));
            }
        }
        if !L::HAS_HISTORY {
            return;
        }
        let fresh = L::History::default();
        // A removed particle's contacts go nowhere: its partners' blocks drop them.
        let leaving = |i: u32| dest.get(i as usize).is_some_and(|&d| leaves(d));
        for (k, h) in self.pair_history.iter().enumerate() {
            if *h == fresh {
                continue;
            }
            let (a, b) = self.pairs.ab[k];
            let entry = PairHistory {
                lo: self.p.id[a as usize],
                hi: self.p.id[b as usize],
                history: *h,
            };
            if leaving(a) {
                out[dest[a as usize] as usize].pair_history.push(entry);
            }
            if leaving(b) && !(leaving(a) && dest[a as usize] == dest[b as usize]) {
                out[dest[b as usize] as usize].pair_history.push(entry);
            }
        }
        let wl = &self.wall_list;
        for (k, h) in self.wall_history.iter().enumerate() {
            let i = wl.particle[k];
            if *h != fresh && leaving(i) {
                out[dest[i as usize] as usize]
                    .wall_history
                    .push(WallHistory {
                        id: self.p.id[i as usize],
                        face: wl.face[k],
                        history: *h,
                    });
            }
        }
    }

    /// For each neighbour, the owned particles whose `x_exch` lies within the halo width of
    /// its region, skipping a particle's own destination (`dest`) and the removed ones.
    fn select_ghosts(&self, dest: &[u32]) -> Vec<Vec<u32>> {
        let halo = self.params.halo;
        let halo2 = halo * halo;
        let mut lists = vec![Vec::new(); self.neighbours.len()];
        for i in 0..self.p.n_owned {
            if dest.get(i) == Some(&REMOVED) {
                continue;
            }
            let xe = self.p.x_exch[i];
            if self.region.contains_with_margin(xe, halo) {
                continue;
            }
            for (k, region) in self.neighbour_regions.iter().enumerate() {
                if dest.get(i).copied().unwrap_or(STAYS) == k as u32 {
                    continue;
                }
                if region.distance_squared(xe) <= halo2 {
                    lists[k].push(i as u32);
                }
            }
        }
        lists
    }

    fn ghost_set(&self, index: &[u32]) -> GhostSet {
        let p = &self.p;
        let pick = |i: &u32| *i as usize;
        GhostSet {
            id: index.iter().map(|i| p.id[pick(i)]).collect(),
            radius: index.iter().map(|i| p.radius[pick(i)]).collect(),
            inv_mass: index.iter().map(|i| p.inv_mass[pick(i)]).collect(),
            material: index.iter().map(|i| p.material[pick(i)]).collect(),
            x: index.iter().map(|i| p.x[pick(i)]).collect(),
            v: index.iter().map(|i| p.v[pick(i)]).collect(),
            omega: if L::ROTATES {
                index.iter().map(|i| p.omega[pick(i)]).collect()
            } else {
                Vec::new()
            },
        }
    }

    fn update_payload(&self, index: &[u32]) -> GhostPayload {
        let p = &self.p;
        // The list is ascending, mostly runs of consecutive particles (the rows of a layer
        // along a face): copied run by run into recycled arrays (see `buffers`).
        let gather = |from: &[glam::DVec3]| {
            let mut out = buffers::take(index.len());
            let mut k = 0;
            while k < index.len() {
                let start = index[k] as usize;
                let mut end = start + 1;
                k += 1;
                while index.get(k).is_some_and(|&i| i as usize == end) {
                    end += 1;
                    k += 1;
                }
                out.extend_from_slice(&from[start..end]);
            }
            out
        };
        GhostPayload::Update {
            v: gather(&p.v),
            omega: if L::ROTATES {
                gather(&p.omega)
            } else {
                Vec::new()
            },
        }
    }

    /// The messages for the next step: those prepared by an exchange, else full sets where
    /// the owned set changed, else updates.
    pub(crate) fn produce_messages(
        &mut self,
        prepared: Option<Vec<HaloMsg<L::History>>>,
    ) -> Outbox<HaloMsg<L::History>> {
        if let Some(msgs) = prepared {
            return self.neighbours.iter().copied().zip(msgs).collect();
        }
        if self.owned_changed {
            let lists = self.select_ghosts(&[]);
            let old = std::mem::take(&mut self.send);
            let mut out = Vec::with_capacity(self.neighbours.len());
            for (k, index) in lists.into_iter().enumerate() {
                let ids: Vec<u64> = index.iter().map(|&i| self.p.id[i as usize]).collect();
                let unchanged = old.get(k).is_some_and(|o| o.ids == ids);
                let ghosts = if unchanged {
                    self.update_payload(&index)
                } else {
                    GhostPayload::Full(self.ghost_set(&index))
                };
                out.push((
                    self.neighbours[k],
                    HaloMsg {
                        arrivals: Vec::new(),
                        pair_history: Vec::new(),
                        wall_history: Vec::new(),
                        probe: Probe::default(),
                        ghosts,
                    },
                ));
                self.send.push(SendList {
                    to: self.neighbours[k],
                    index,
                    ids,
                });
            }
            self.owned_changed = false;
            return out;
        }
        self.send
            .iter()
            .map(|s| {
                (
                    s.to,
                    HaloMsg {
                        arrivals: Vec::new(),
                        pair_history: Vec::new(),
                        wall_history: Vec::new(),
                        probe: Probe::default(),
                        ghosts: self.update_payload(&s.index),
                    },
                )
            })
            .collect()
    }

    /// Placeholder messages after the last step (never delivered).
    pub(crate) fn produce_empty_messages(&self) -> Outbox<HaloMsg<L::History>> {
        self.neighbours
            .iter()
            .map(|&to| {
                (
                    to,
                    HaloMsg {
                        arrivals: Vec::new(),
                        pair_history: Vec::new(),
                        wall_history: Vec::new(),
                        probe: Probe::default(),
                        ghosts: GhostPayload::Update {
                            v: Vec::new(),
                            omega: Vec::new(),
                        },
                    },
                )
            })
            .collect()
    }
}

//! Verlet-list rebuilds: when they are needed, how contact histories survive them, and the
//! brute-force check of debug runs.
//!
//! Rebuild timing is a local decision of each block and never changes results: forces only
//! come from pairs in contact, which every valid list holds, and histories are carried over
//! by global ids.

use super::{Block, BlockError, WallList};
use crate::neighbour::{brute, PairList};
use crate::physics::ContactLaw;
use crate::walls::WallCandidates;

impl<L: ContactLaw> Block<L> {
    /// Whether any particle (owned or ghost) or moving wall has moved more than skin/2 since
    /// the last list build. The particles' part was recorded by the drift and the ghost
    /// updates as they wrote the positions.
    pub(crate) fn moved_beyond_half_skin(&self, step: u64) -> bool {
        if self.owned_moved_since_list || self.ghost_moved_since_list {
            return true;
        }
        let half = 0.5 * self.params.skin;
        let elapsed = (self.clock.time(&self.params, step) - self.list_time).abs();
        self.params.wall_speed * elapsed > half
    }

    /// Rebuilds the pair and wall lists for step `step` and carries histories over.
    pub(crate) fn rebuild_lists(&mut self, step: u64) {
        self.extract_histories();
        let carried = std::mem::take(&mut self.carried);
        let mut pair_hist = carried.pairs;
        pair_hist.sort_unstable_by_key(|h| (h.lo, h.hi));
        pair_hist.dedup_by_key(|h| (h.lo, h.hi));
        let mut wall_hist = carried.walls;
        wall_hist.sort_unstable_by_key(|h| (h.id, h.face));
        wall_hist.dedup_by_key(|h| (h.id, h.face));

        let n_owned = self.p.n_owned;
        let expected = if self.pairs.is_empty() {
            4 * n_owned
        } else {
            self.pairs.len()
        };
        // Free the old list and scratch before building the new one (lower memory peak).
        self.pairs = PairList::default();
        self.scratch = Default::default();
        self.pairs = PairList::build(
            &self.p.x,
            &self.p.radius,
            &self.p.id,
            n_owned,
            self.params.max_radius,
            self.params.skin,
            expected,
        );
        self.pair_history.clear();
        if L::HAS_HISTORY {
            let id = &self.p.id;
            self.pair_history
                .extend(self.pairs.ab.iter().map(|&(a, b)| {
                    let key = (id[a as usize], id[b as usize]);
                    match pair_hist.binary_search_by_key(&key, |h| (h.lo, h.hi)) {
                        Ok(k) => pair_hist[k].history,
                        Err(_) => L::History::default(),
                    }
                }));
        } else {
            self.pair_history
                .resize(self.pairs.len(), L::History::default());
        }
        self.pair_history.shrink_to_fit();

        let t = self.clock.time(&self.params, step);
        let mut wl = WallList {
            particle: Vec::new(),
            face: Vec::new(),
            offsets: Vec::with_capacity(n_owned + 1),
        };
        wl.offsets.push(0);
        let candidates = WallCandidates::new(
            &self.params.walls,
            &self.p.x[..n_owned],
            self.params.max_radius + self.params.skin,
            t,
        );
        for i in 0..n_owned {
            let (x, reach) = (self.p.x[i], self.p.radius[i] + self.params.skin);
            candidates.for_each(x, |f| {
                if self.params.walls[f as usize].distance(x, t) < reach {
                    wl.particle.push(i as u32);
                    wl.face.push(f);
                }
            });
            wl.offsets.push(wl.particle.len() as u32);
        }
        self.wall_history.clear();
        for k in 0..wl.particle.len() {
            let key = (self.p.id[wl.particle[k] as usize], wl.face[k]);
            let h = if L::HAS_HISTORY {
                match wall_hist.binary_search_by_key(&key, |h| (h.id, h.face)) {
                    Ok(j) => wall_hist[j].history,
                    Err(_) => L::History::default(),
                }
            } else {
                L::History::default()
            };
            self.wall_history.push(h);
        }
        self.wall_list = wl;
        self.p.x_list.copy_from_slice(&self.p.x);
        self.owned_moved_since_list = false;
        self.ghost_moved_since_list = false;
        self.carried_valid = false;
        self.needs_rebuild = false;
        self.list_time = self.clock.time(&self.params, step);
        self.rebuilds += 1;
        self.lists_built_for = self.p.len();
    }

    /// Debug check: every pair and wall contact in contact now must be in the lists.
    pub(crate) fn check_lists_against_brute_force(&self, step: u64) -> Result<(), BlockError> {
        let p = &self.p;
        let want = brute::pairs_within(&p.x, &p.radius, &p.id, p.n_owned, 0.0);
        let mut have: Vec<(u32, u32)> = self.pairs.ab.clone();
        have.sort_unstable();
        for (a, b) in want {
            if have.binary_search(&(a, b)).is_err() {
                return Err(BlockError::MissedContact {
                    step,
                    block: self.id,
                    a: p.id[a as usize],
                    b: p.id[b as usize],
                });
            }
        }
        let t = self.clock.time(&self.params, step);
        for i in 0..p.n_owned {
            let range = self.wall_list.offsets[i] as usize..self.wall_list.offsets[i + 1] as usize;
            for (f, face) in self.params.walls.iter().enumerate() {
                if face.distance(p.x[i], t) < p.radius[i]
                    && !self.wall_list.face[range.clone()].contains(&(f as u16))
                {
                    return Err(BlockError::MissedContact {
                        step,
                        block: self.id,
                        a: p.id[i],
                        b: u64::MAX - f as u64,
                    });
                }
            }
        }
        Ok(())
    }
}

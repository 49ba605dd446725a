//! Verlet pair lists over a block's owned particles and ghosts.
//!
//! A pair is stored once, oriented canonically: `a` is the particle with the lower global id.
//! Owned–owned and owned–ghost pairs are listed; ghost–ghost pairs are not (their owner
//! computes them). Because every pair force is a function of the ordered pair only, the two
//! blocks that see an owned–ghost pair compute exactly opposite forces.
//!
//! The list is sorted by `(id[a], id[b])`. Then, for every particle, the pairs it belongs to
//! come in ascending order of the partner's id: first the partners with lower ids (as `a` of
//! earlier pairs, ascending), then those with higher ids (its own run, ascending). Adding
//! each pair's force into both particles in list order therefore sums every particle's forces
//! in ascending partner-id order — the same additions, in the same order, whatever the block
//! layout, the list's extent or the rebuild timing. That is the determinism contract's
//! summation rule, at the cost of one sort per rebuild and no per-pair force storage.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::CellGrid;

/// Verlet list: candidate pairs `(a, b)` of local indices with `id[a] < id[b]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PairList {
    /// The pairs: (local index of the lower-id particle, of the higher-id one).
    pub ab: Vec<(u32, u32)>,
}

impl PairList {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.ab.len()
    }

    /// Whether the list is empty.
    pub fn is_empty(&self) -> bool {
        self.ab.is_empty()
    }

    /// Builds the list of pairs with `|x_i − x_j| < r_i + r_j + skin` and at least one owned
    /// particle (`i < n_owned`). `max_radius` bounds every radius; `expected` is a guess of
    /// the pair count (e.g. the previous list's) so the list is allocated about once.
    pub fn build(
        x: &[DVec3],
        radius: &[f64],
        id: &[u64],
        n_owned: usize,
        max_radius: f64,
        skin: f64,
        expected: usize,
    ) -> PairList {
        let grid = CellGrid::build(x, 2.0 * max_radius + skin, 8 * x.len() + 64);
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(expected + expected / 16 + 16);
        // Visit owned particles in cell order for locality of the resulting list.
        for &i in grid.sorted() {
            let i = i as usize;
            if i >= n_owned {
                continue;
            }
            let xi = x[i];
            let ri = radius[i] + skin;
            grid.for_each_adjacent(grid.cell_of(i), |c| {
                for &j in grid.particles_in(c) {
                    let j = j as usize;
                    if j == i || (j < n_owned && j < i) {
                        continue;
                    }
                    let d = xi - x[j];
                    let cut = ri + radius[j];
                    if d.dot(d) < cut * cut {
                        let (a, b) = if id[i] < id[j] { (i, j) } else { (j, i) };
                        pairs.push((a as u32, b as u32));
                    }
                }
            });
        }
        drop(grid);
        // Sorted by ids (see the module docs); keys are looked up rather than stored to
        // keep the rebuild's memory peak low.
        pairs.sort_unstable_by_key(|&(a, b)| (id[a as usize], id[b as usize]));
        pairs.shrink_to_fit();
        PairList { ab: pairs }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbour::brute;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The Verlet list holds every pair within the cut-off (brute force is the oracle),
        /// each once, canonically oriented.
        #[test]
        fn list_contains_every_brute_force_pair(
            pts in prop::collection::vec((0.0f64..0.02, 0.0f64..0.02, 0.0f64..0.02, 0.0005f64..0.001), 1..200),
            owned_frac in 0.0f64..1.0,
            skin in 0.0f64..0.0005,
        ) {
            let x: Vec<DVec3> = pts.iter().map(|p| DVec3::new(p.0, p.1, p.2)).collect();
            let r: Vec<f64> = pts.iter().map(|p| p.3).collect();
            // ids deliberately not in index order
            let id: Vec<u64> = (0..x.len() as u64).map(|i| (i * 7919) % 100_003).collect();
            let n_owned = ((x.len() as f64) * owned_frac) as usize;
            let list = PairList::build(&x, &r, &id, n_owned, 0.001, skin, 0);
            let mut got: Vec<(u32, u32)> = list.ab.clone();
            for &(a, b) in &got {
                prop_assert!(id[a as usize] < id[b as usize]);
            }
            got.sort_unstable();
            let before = got.len();
            got.dedup();
            prop_assert_eq!(before, got.len(), "duplicate pairs");
            let want = brute::pairs_within(&x, &r, &id, n_owned, skin);
            for p in &want {
                prop_assert!(got.binary_search(p).is_ok(), "missing pair {:?}", p);
            }
        }
    }

    #[test]
    fn each_particle_meets_its_partners_in_ascending_id_order() {
        let x: Vec<DVec3> = (0..60)
            .map(|i| DVec3::new((i % 4) as f64, ((i / 4) % 4) as f64, (i / 16) as f64) * 0.9e-3)
            .collect();
        let r = vec![0.5e-3; x.len()];
        let id: Vec<u64> = (0..x.len() as u64).map(|i| (i * 37) % 61).collect();
        let list = PairList::build(&x, &r, &id, 40, 0.5e-3, 0.1e-3, 0);
        for i in 0..x.len() {
            let partners: Vec<u64> = list
                .ab
                .iter()
                .filter_map(|&(a, b)| {
                    if a as usize == i {
                        Some(id[b as usize])
                    } else if b as usize == i {
                        Some(id[a as usize])
                    } else {
                        None
                    }
                })
                .collect();
            assert!(
                partners.windows(2).all(|w| w[0] < w[1]),
                "particle {i}: {partners:?}"
            );
            if i < 40 {
                assert!(!partners.is_empty());
            }
        }
    }
}

//! Verlet pair lists over a block's owned particles and ghosts, and the gather index that
//! sums each particle's contributions in a fixed order.
//!
//! A pair is stored once, oriented canonically: `a` is the particle with the lower global id.
//! Owned–owned and owned–ghost pairs are listed; ghost–ghost pairs are not (their owner
//! computes them). Because every pair force is a function of the ordered pair only, the two
//! blocks that see an owned–ghost pair compute exactly opposite forces.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::CellGrid;

/// Verlet list: candidate pairs `(a[k], b[k])` (local indices, `id[a] < id[b]`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PairList {
    /// Local index of the lower-id particle of each pair.
    pub a: Vec<u32>,
    /// Local index of the higher-id particle of each pair.
    pub b: Vec<u32>,
}

impl PairList {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// Whether the list is empty.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Builds the list of pairs with `|x_i − x_j| < r_i + r_j + skin` and at least one owned
    /// particle (`i < n_owned`). `max_radius` bounds every radius.
    pub fn build(
        x: &[DVec3],
        radius: &[f64],
        id: &[u64],
        n_owned: usize,
        max_radius: f64,
        skin: f64,
    ) -> PairList {
        let grid = CellGrid::build(x, 2.0 * max_radius + skin, 8 * x.len() + 64);
        let mut list = PairList {
            a: Vec::with_capacity(4 * n_owned),
            b: Vec::with_capacity(4 * n_owned),
        };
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
                        list.a.push(a as u32);
                        list.b.push(b as u32);
                    }
                }
            });
        }
        list.a.shrink_to_fit();
        list.b.shrink_to_fit();
        list
    }
}

/// For each owned particle, its pairs sorted by ascending partner id, as entries
/// `pair << 1 | side` (`side` = 1 when the particle is the pair's `b`).
///
/// Summing in this order makes a particle's total force independent of list order, block
/// layout and rebuild timing: it is always the same sequence of additions.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GatherIndex {
    /// `offsets[i]..offsets[i+1]` indexes `entries` for owned particle `i`.
    pub offsets: Vec<u32>,
    /// Encoded pair references.
    pub entries: Vec<u32>,
}

impl GatherIndex {
    /// Builds the index of `pairs` for the first `n_owned` particles.
    pub fn build(pairs: &PairList, id: &[u64], n_owned: usize) -> GatherIndex {
        let mut counts = vec![0u32; n_owned + 1];
        for k in 0..pairs.len() {
            let (a, b) = (pairs.a[k] as usize, pairs.b[k] as usize);
            if a < n_owned {
                counts[a + 1] += 1;
            }
            if b < n_owned {
                counts[b + 1] += 1;
            }
        }
        for i in 0..n_owned {
            counts[i + 1] += counts[i];
        }
        let total = counts[n_owned] as usize;
        let mut entries = vec![0u32; total];
        let mut fill = counts.clone();
        for k in 0..pairs.len() {
            let (a, b) = (pairs.a[k] as usize, pairs.b[k] as usize);
            if a < n_owned {
                entries[fill[a] as usize] = (k as u32) << 1;
                fill[a] += 1;
            }
            if b < n_owned {
                entries[fill[b] as usize] = ((k as u32) << 1) | 1;
                fill[b] += 1;
            }
        }
        for i in 0..n_owned {
            let seg = &mut entries[counts[i] as usize..counts[i + 1] as usize];
            seg.sort_unstable_by_key(|&e| {
                let k = (e >> 1) as usize;
                let partner = if e & 1 == 0 { pairs.b[k] } else { pairs.a[k] };
                id[partner as usize]
            });
        }
        GatherIndex {
            offsets: counts,
            entries,
        }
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
            let list = PairList::build(&x, &r, &id, n_owned, 0.001, skin);
            let mut got: Vec<(u32, u32)> = list.a.iter().zip(&list.b).map(|(&a, &b)| (a, b)).collect();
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
    fn gather_index_is_sorted_by_partner_id() {
        let x: Vec<DVec3> = (0..60)
            .map(|i| DVec3::new((i % 4) as f64, ((i / 4) % 4) as f64, (i / 16) as f64) * 0.9e-3)
            .collect();
        let r = vec![0.5e-3; x.len()];
        let id: Vec<u64> = (0..x.len() as u64).rev().collect();
        let list = PairList::build(&x, &r, &id, 40, 0.5e-3, 0.1e-3);
        let g = GatherIndex::build(&list, &id, 40);
        for i in 0..40 {
            let seg = &g.entries[g.offsets[i] as usize..g.offsets[i + 1] as usize];
            let partners: Vec<u64> = seg
                .iter()
                .map(|&e| {
                    let k = (e >> 1) as usize;
                    let (a, b) = (list.a[k] as usize, list.b[k] as usize);
                    assert!(a == i || b == i);
                    if e & 1 == 0 {
                        id[b]
                    } else {
                        id[a]
                    }
                })
                .collect();
            assert!(partners.windows(2).all(|w| w[0] < w[1]));
            assert!(!partners.is_empty());
        }
    }
}

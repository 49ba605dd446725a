//! The block grid as load balancing sees it: ids, neighbours, and tiling a recorded grid into
//! a larger one.
//!
//! Blocks of a `Bx×By×Bz` grid have ids `ix + Bx·(iy + By·iz)` (x fastest) and exchange halos
//! with their face, edge and corner neighbours (up to 26, no periodicity). To simulate far
//! more blocks than were recorded, the recorded grid is repeated `sx×sy×sz` times: tiled block
//! `(ix, iy, iz)` behaves as recorded block `(ix mod Bx, iy mod By, iz mod Bz)`, and its
//! neighbours are those of the tiled grid.

use crate::actor::ActorId;

/// Number of blocks of a grid (saturating at `usize::MAX`).
pub fn block_count(dims: [u32; 3]) -> usize {
    dims.iter()
        .fold(1usize, |n, &d| n.saturating_mul(d as usize))
}

/// Grid coordinates of block `id`.
pub fn coords(dims: [u32; 3], id: ActorId) -> [u32; 3] {
    let (x, y) = (dims[0].max(1), dims[1].max(1));
    [id % x, (id / x) % y, id / (x * y)]
}

/// Id of the block at `c`.
pub fn block_id(dims: [u32; 3], c: [u32; 3]) -> ActorId {
    c[0] + dims[0] * (c[1] + dims[1] * c[2])
}

/// The neighbours of every block of the grid (face, edge and corner), ascending, by block id.
pub fn grid_neighbours(dims: [u32; 3]) -> Vec<Vec<ActorId>> {
    let n = block_count(dims);
    (0..n as ActorId)
        .map(|id| {
            let c = coords(dims, id);
            let mut v = Vec::with_capacity(26);
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        if (dx, dy, dz) == (0, 0, 0) {
                            continue;
                        }
                        let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                        if q.iter().zip(dims).all(|(&x, d)| x >= 0 && x < i64::from(d)) {
                            v.push(block_id(dims, [q[0] as u32, q[1] as u32, q[2] as u32]));
                        }
                    }
                }
            }
            v
        })
        .collect()
}

/// Every block id once, in a serpentine order: x rows alternately forwards and backwards,
/// planes of rows alternately upwards and downwards, so that consecutive blocks are always
/// face neighbours. Less compact than a Hilbert curve; for tests and as a fallback.
pub fn snake_order(dims: [u32; 3]) -> Vec<ActorId> {
    let mut order = Vec::with_capacity(block_count(dims));
    let mut row = 0u32;
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            let y = if z % 2 == 1 { dims[1] - 1 - y } else { y };
            for x in 0..dims[0] {
                let x = if row % 2 == 1 { dims[0] - 1 - x } else { x };
                order.push(block_id(dims, [x, y, z]));
            }
            row += 1;
        }
    }
    order
}

/// The grid of `dims` repeated `scale` times along each axis: its dimensions, and for every
/// tiled block id the recorded block it replays.
///
/// Panics if a scale is 0 or the tiled grid has more than `u32::MAX` blocks.
pub fn tile(dims: [u32; 3], scale: [u32; 3]) -> ([u32; 3], Vec<ActorId>) {
    assert!(
        scale.iter().all(|&s| s > 0),
        "tiling scale {scale:?} has a 0"
    );
    let tiled = [0, 1, 2].map(|i| {
        dims[i]
            .checked_mul(scale[i])
            .expect("tiled grid dimension fits in u32")
    });
    let n = block_count(tiled);
    assert!(n <= u32::MAX as usize, "{tiled:?}: too many blocks");
    let source = (0..n as ActorId)
        .map(|id| {
            let c = coords(tiled, id);
            block_id(dims, [c[0] % dims[0], c[1] % dims[1], c[2] % dims[2]])
        })
        .collect();
    (tiled, source)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balance_grid_neighbours_and_tiling() {
        let nb = grid_neighbours([3, 3, 3]);
        assert_eq!(nb[13].len(), 26);
        assert_eq!(nb[0], vec![1, 3, 4, 9, 10, 12, 13]);
        let (dims, src) = tile([2, 1, 1], [2, 2, 1]);
        assert_eq!(dims, [4, 2, 1]);
        assert_eq!(src, vec![0, 1, 0, 1, 0, 1, 0, 1]);
        assert_eq!(coords([4, 2, 3], 23), [3, 1, 2]);
        let dims = [3, 2, 3];
        let order = snake_order(dims);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..18).collect::<Vec<_>>());
        let nb = grid_neighbours(dims);
        for pair in order.windows(2) {
            let (a, b) = (coords(dims, pair[0]), coords(dims, pair[1]));
            let d: u32 = (0..3).map(|i| a[i].abs_diff(b[i])).sum();
            assert_eq!(d, 1, "{pair:?} are not face neighbours");
            assert!(nb[pair[0] as usize].contains(&pair[1]));
        }
    }
}

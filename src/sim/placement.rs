//! Placement of blocks on worker processes for distributed runs.
//!
//! Every block of the `Bx×By×Bz` grid (id `ix + Bx·(iy + By·iz)`, x fastest) is held by one
//! worker. Blocks exchange halos with their face, edge and corner neighbours every step, and
//! an exchange between two workers costs far more than one inside a worker. The blocks are
//! therefore ordered along a 3-D Hilbert curve, whose consecutive cells are (mostly) face
//! neighbours, and the order is cut into contiguous runs of equal estimated load: each
//! worker gets a compact chunk of the domain, so most neighbours are co-located and few
//! halos cross workers. A placement can also be given by hand in a file
//! ([`read_placement_file`]).

use std::io::BufRead;
use std::path::{Path, PathBuf};

/// Skilling's transpose algorithm ("Programming the Hilbert curve", 2004): the Hilbert index
/// of cell `x` in a cube of `2^bits` cells per side (`x[0]` gives the most significant bit of
/// each level).
fn hilbert_index(mut x: [u32; 3], bits: u32) -> u128 {
    // Inverse undo of the excess work.
    for q in (1..bits).rev().map(|j| 1u32 << j) {
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= q - 1;
            } else {
                let t = (x[0] ^ x[i]) & (q - 1);
                x[0] ^= t;
                x[i] ^= t;
            }
        }
    }
    // Gray encode.
    x[1] ^= x[0];
    x[2] ^= x[1];
    let t = (1..bits)
        .map(|j| 1u32 << j)
        .filter(|&q| x[2] & q != 0)
        .fold(0, |t, q| t ^ (q - 1));
    // Interleave the transposed index, most significant level first.
    let mut h = 0u128;
    for j in (0..bits).rev() {
        for v in x {
            h = (h << 1) | u128::from(((v ^ t) >> j) & 1);
        }
    }
    h
}

/// All block ids of a `dims` grid, ordered along a 3-D Hilbert curve (that of the smallest
/// power-of-two cube covering `dims`, cells outside `dims` skipped). Consecutive blocks are
/// always face neighbours for power-of-two cubes, and mostly so otherwise.
///
/// Panics if the grid has more than `u32::MAX` blocks.
pub fn hilbert_order(dims: [u32; 3]) -> Vec<u32> {
    let n = dims.iter().map(|&d| u64::from(d)).product::<u64>();
    assert!(n <= u64::from(u32::MAX), "{dims:?}: too many blocks");
    let side = dims.iter().copied().max().unwrap_or(0);
    let bits = 32 - side.saturating_sub(1).leading_zeros();
    let mut keyed: Vec<(u128, u32)> = (0..n as u32)
        .map(|id| (hilbert_index(coords(dims, id), bits), id))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, id)| id).collect()
}

/// The `[ix, iy, iz]` of block `id`.
fn coords(dims: [u32; 3], id: u32) -> [u32; 3] {
    let [bx, by, _] = dims;
    [id % bx, id / bx % by, id / (bx * by)]
}

/// The loads used for balancing: negative, NaN and infinite ones count as 0, and all-zero
/// loads as equal.
fn effective_loads(loads: &[f64]) -> Vec<f64> {
    let mut loads: Vec<f64> = loads
        .iter()
        .map(|&l| if l > 0.0 && l.is_finite() { l } else { 0.0 })
        .collect();
    if loads.iter().all(|&l| l == 0.0) {
        loads.fill(1.0);
    }
    loads
}

/// Among the cut positions whose prefix load is `v`, the one nearest to `ideal` blocks.
fn nearest_with_prefix(prefix: &[f64], v: f64, ideal: f64) -> usize {
    let lo = prefix.partition_point(|&p| p < v);
    let hi = prefix.partition_point(|&p| p <= v).max(lo + 1) - 1;
    (ideal.round().max(0.0) as usize).clamp(lo, hi)
}

/// Cut points `c[0] = 0 ≤ c[1] ≤ … ≤ c[m] = n` of the loads `w` (in order) into `m` runs:
/// the largest run load is minimal (the bottleneck `cap` is found by bisection with a greedy
/// test), and within that bound each cut is where the cumulative load crosses `k·total/m`.
/// Every run is non-empty when `n ≥ m`.
fn cuts(w: &[f64], m: usize) -> Vec<usize> {
    let n = w.len();
    let mut prefix = vec![0.0; n + 1];
    for (i, &l) in w.iter().enumerate() {
        prefix[i + 1] = prefix[i] + l;
    }
    let total = prefix[n];
    // The furthest end of a run of load ≤ cap starting at `from`.
    let reach = |from: usize, cap: f64| prefix.partition_point(|&p| p - prefix[from] <= cap) - 1;
    let feasible = |cap: f64| (0..m).fold(0, |at, _| reach(at, cap)) == n;
    let (mut lo, mut hi) = (w.iter().fold(total / m as f64, |a, &l| a.max(l)), total);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        *(if feasible(mid) { &mut hi } else { &mut lo }) = mid;
    }
    let cap = if feasible(lo) { lo } else { hi };
    // earliest[j]: the earliest start from which j runs of load ≤ cap reach the end.
    let mut earliest = vec![n; m + 1];
    for j in 1..=m {
        let end = prefix[earliest[j - 1]];
        earliest[j] = prefix.partition_point(|&p| end - p > cap);
    }
    let mut c = vec![0; m + 1];
    c[m] = n;
    for k in 1..m {
        // Where the cumulative load crosses k·total/m, on the nearer side; within a stretch
        // of zero loads, nearest to k·n/m blocks.
        let target = total * k as f64 / m as f64;
        let ideal = n as f64 * k as f64 / m as f64;
        let i = prefix.partition_point(|&p| p < target).min(n);
        let below = i > 0 && target - prefix[i - 1] <= prefix[i] - target;
        let v = prefix[if below { i - 1 } else { i }];
        // Keep this run ≤ cap, the rest coverable by the remaining runs, all non-empty.
        let lo = earliest[m - k].max(c[k - 1] + 1).min(n);
        let hi = reach(c[k - 1], cap).min(n.saturating_sub(m - k)).max(lo);
        c[k] = nearest_with_prefix(&prefix, v, ideal).clamp(lo, hi);
    }
    c
}

/// The worker (`0..workers`) of each block id: the blocks in [`hilbert_order`] cut into
/// `workers` contiguous runs whose largest total load is the smallest possible for contiguous
/// cuts, each cut otherwise where the cumulative load crosses `k·total/workers` (within a
/// stretch of zero loads, where the block count does). `loads[b]` is block `b`'s estimated
/// cost (negative, NaN and infinite loads count as 0; all-zero loads as equal). Every worker
/// gets at least one block when there are at least as many blocks as workers. Deterministic.
///
/// Panics if `workers` is 0 or `loads` does not have one entry per block.
pub fn hilbert_placement(dims: [u32; 3], loads: &[f64], workers: u32) -> Vec<u32> {
    assert!(workers > 0, "placement on 0 workers");
    let order = hilbert_order(dims);
    assert_eq!(loads.len(), order.len(), "one load per block of {dims:?}");
    let loads = effective_loads(loads);
    let along: Vec<f64> = order.iter().map(|&b| loads[b as usize]).collect();
    let c = cuts(&along, workers as usize);
    let mut placement = vec![0; order.len()];
    for (worker, run) in c.windows(2).enumerate() {
        for &b in &order[run[0]..run[1]] {
            placement[b as usize] = worker as u32;
        }
    }
    placement
}

/// Max worker load over mean worker load of `placement` (1 is perfect balance); loads are
/// taken as in [`hilbert_placement`].
///
/// Panics if the lengths differ or a worker is not in `0..workers`.
pub fn imbalance(loads: &[f64], placement: &[u32], workers: u32) -> f64 {
    assert_eq!(loads.len(), placement.len(), "one load per block");
    let mut per = vec![0.0; workers as usize];
    for (l, &w) in effective_loads(loads).into_iter().zip(placement) {
        assert!(w < workers, "worker {w} not in 0..{workers}");
        per[w as usize] += l;
    }
    let total: f64 = per.iter().sum();
    if total == 0.0 {
        return 1.0;
    }
    per.iter().copied().fold(0.0, f64::max) / (total / f64::from(workers))
}

/// For each worker of `placement`, the share of its estimated load in blocks none of whose
/// neighbours (`neighbours[b]`) is on another worker (loads taken as in [`imbalance`]; 0 for
/// a worker without load).
///
/// Such "interior" blocks are what a worker computes while the halos from other workers
/// travel: blocks with remote neighbours run first within a step, so a worker whose share
/// is 0 waits for the network every step unless the other workers' halos leave early
/// enough. The cubic 2×2×4 grid of the 128k block settle, cut 7 / 9 along the curve, leaves
/// worker 0 a share of 0; 1×2×8 leaves both workers most of their load.
///
/// Panics if the lengths differ or a worker or a neighbour is out of range.
pub fn interior_shares<N: AsRef<[u32]>>(
    loads: &[f64],
    placement: &[u32],
    workers: u32,
    neighbours: &[N],
) -> Vec<f64> {
    assert_eq!(loads.len(), placement.len(), "one load per block");
    assert_eq!(
        neighbours.len(),
        placement.len(),
        "neighbours of every block"
    );
    let mut total = vec![0.0; workers as usize];
    let mut interior = vec![0.0; workers as usize];
    for (b, l) in effective_loads(loads).into_iter().enumerate() {
        let w = placement[b];
        total[w as usize] += l;
        if neighbours[b]
            .as_ref()
            .iter()
            .all(|&n| placement[n as usize] == w)
        {
            interior[w as usize] += l;
        }
    }
    interior
        .iter()
        .zip(&total)
        .map(|(&i, &t)| if t > 0.0 { i / t } else { 0.0 })
        .collect()
}

/// Why a placement file cannot be used. Every message starts with the file and (but for `Io`)
/// the line number; for the last two, found at the end of the file, its number of lines.
#[derive(Debug, thiserror::Error)]
pub enum PlacementError {
    /// (file, I/O error): the file cannot be read.
    #[error("{0}: cannot read the placement file: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// (file, line, text): the line is not two non-negative integers.
    #[error("{0}:{1}: expected `block worker` (two non-negative integers), got `{2}`")]
    Malformed(PathBuf, usize, String),
    /// (file, line, block, blocks): the block id is not in `0..blocks`.
    #[error("{0}:{1}: block {2} does not exist: the run has {3} blocks (0..{3})")]
    BlockOutOfRange(PathBuf, usize, u64, usize),
    /// (file, line, worker, workers): the worker is not in `0..workers`.
    #[error("{0}:{1}: worker {2} does not exist: the run has {3} workers (0..{3})")]
    WorkerOutOfRange(PathBuf, usize, u64, u32),
    /// (file, line, block, first line): the block is placed twice.
    #[error("{0}:{1}: block {2} is placed twice (first on line {3})")]
    Duplicate(PathBuf, usize, u64, usize),
    /// (file, lines, blocks): these blocks are not placed.
    #[error("{0}:{1}: end of file, but {n} blocks are not placed: {ids}", n = .2.len(), ids = list(.2))]
    Missing(PathBuf, usize, Vec<u32>),
    /// (file, lines, workers): these workers have no block.
    #[error("{0}:{1}: end of file, but {n} workers have no block: {ids}", n = .2.len(), ids = list(.2))]
    IdleWorker(PathBuf, usize, Vec<u32>),
}

/// The first few of `ids`, then "and n more".
fn list(ids: &[u32]) -> String {
    const SHOWN: usize = 5;
    let shown: Vec<String> = ids.iter().take(SHOWN).map(u32::to_string).collect();
    match ids.len().saturating_sub(SHOWN) {
        0 => shown.join(", "),
        more => format!("{} and {more} more", shown.join(", ")),
    }
}

/// Reads a placement file: one `block worker` pair of integers per line, `#` starting a
/// comment, blank lines ignored. Every block in `0..blocks` must be placed exactly once on a
/// worker in `0..workers`, and every worker must get a block. Returns the worker of each
/// block id.
pub fn read_placement_file(
    path: &Path,
    blocks: usize,
    workers: u32,
) -> Result<Vec<u32>, PlacementError> {
    use PlacementError as E;
    let file = || path.to_path_buf();
    let bytes = std::fs::read(path).map_err(|e| E::Io(file(), e))?;
    let mut given: Vec<Option<(usize, u32)>> = vec![None; blocks];
    let mut lines = 0;
    for (i, text) in bytes.as_slice().lines().enumerate() {
        let line = i + 1;
        lines = line;
        let text = text.unwrap_or_else(|_| "<not UTF-8 text>".into());
        let data = text.split('#').next().unwrap_or("").trim();
        if data.is_empty() {
            continue;
        }
        let mut fields = data.split_whitespace().map(str::parse::<u64>);
        let (block, worker) = match (fields.next(), fields.next(), fields.next()) {
            (Some(Ok(b)), Some(Ok(w)), None) => (b, w),
            _ => return Err(E::Malformed(file(), line, data.into())),
        };
        if block >= blocks as u64 {
            return Err(E::BlockOutOfRange(file(), line, block, blocks));
        }
        if worker >= u64::from(workers) {
            return Err(E::WorkerOutOfRange(file(), line, worker, workers));
        }
        if let Some((first, _)) = given[block as usize] {
            return Err(E::Duplicate(file(), line, block, first));
        }
        given[block as usize] = Some((line, worker as u32));
    }
    let missing: Vec<u32> = (0..blocks as u32)
        .filter(|&b| given[b as usize].is_none())
        .collect();
    if !missing.is_empty() {
        return Err(E::Missing(file(), lines, missing));
    }
    let placement: Vec<u32> = given.into_iter().flatten().map(|(_, w)| w).collect();
    let mut used = vec![false; workers as usize];
    placement.iter().for_each(|&w| used[w as usize] = true);
    let idle: Vec<u32> = (0..workers).filter(|&w| !used[w as usize]).collect();
    if !idle.is_empty() {
        return Err(E::IdleWorker(file(), lines, idle));
    }
    Ok(placement)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn adjacent_fraction(dims: [u32; 3]) -> f64 {
        let order = hilbert_order(dims);
        let adjacent = order
            .windows(2)
            .filter(|w| {
                let (a, b) = (coords(dims, w[0]), coords(dims, w[1]));
                (0..3).map(|i| a[i].abs_diff(b[i])).sum::<u32>() == 1
            })
            .count();
        adjacent as f64 / (order.len() - 1) as f64
    }

    /// Minimal max run load over all cuts into `m` non-empty contiguous runs (dynamic
    /// programming).
    fn optimal_max_run(w: &[f64], m: usize) -> f64 {
        let n = w.len();
        let prefix: Vec<f64> = (0..=n).map(|j| w[..j].iter().sum()).collect();
        let mut best = prefix.clone(); // one run
        for _ in 1..m {
            let mut next = vec![f64::INFINITY; n + 1];
            for j in 1..=n {
                for i in 1..j {
                    next[j] = next[j].min(best[i].max(prefix[j] - prefix[i]));
                }
            }
            best = next;
        }
        best[n]
    }

    #[test]
    fn hilbert_order_is_a_permutation() {
        for dims in [[1, 1, 1], [2, 2, 4], [3, 2, 4], [5, 3, 7], [8, 8, 8]] {
            let mut order = hilbert_order(dims);
            order.sort_unstable();
            let n = dims.iter().product::<u32>();
            assert_eq!(order, (0..n).collect::<Vec<_>>(), "{dims:?}");
        }
        assert!(hilbert_order([0, 3, 3]).is_empty());
        assert!(hilbert_placement([0, 3, 3], &[], 4).is_empty());
    }

    #[test]
    fn hilbert_order_of_the_unit_cube_follows_skilling() {
        // Skilling's curve on 2×2×2, as (x, y, z): 000 001 011 010 110 111 101 100.
        assert_eq!(hilbert_order([2, 2, 2]), [0, 4, 6, 2, 3, 7, 5, 1]);
    }

    #[test]
    fn hilbert_order_of_power_of_two_cubes_steps_to_face_neighbours() {
        for dims in [[2, 2, 2], [4, 4, 4], [8, 8, 8], [16, 16, 16]] {
            assert_eq!(adjacent_fraction(dims), 1.0, "{dims:?}");
        }
    }

    #[test]
    fn hilbert_order_of_other_grids_mostly_steps_to_face_neighbours() {
        for dims in [[3, 2, 4], [5, 3, 7], [6, 6, 6], [10, 10, 3], [20, 1, 1]] {
            let f = adjacent_fraction(dims);
            assert!(f >= 0.7, "{dims:?}: {f}");
        }
    }

    #[test]
    fn equal_loads_give_counts_differing_by_at_most_one() {
        for load in [1.0, 0.0, 3.5] {
            for workers in (1..=16).chain([104, 105]) {
                let p = hilbert_placement([5, 3, 7], &[load; 105], workers);
                let mut counts = vec![0; workers as usize];
                p.iter().for_each(|&w| counts[w as usize] += 1);
                let (lo, hi) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
                assert!(*lo >= 1 && hi - lo <= 1, "{workers} workers: {counts:?}");
            }
        }
    }

    #[test]
    fn workers_hold_contiguous_runs_of_the_hilbert_order() {
        let loads: Vec<f64> = (0..105).map(|b| ((b * 37) % 11) as f64).collect();
        let p = hilbert_placement([5, 3, 7], &loads, 6);
        let along: Vec<u32> = hilbert_order([5, 3, 7])
            .iter()
            .map(|&b| p[b as usize])
            .collect();
        assert_eq!((along[0], along[104]), (0, 5));
        assert!(along.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1));
    }

    #[test]
    fn skewed_loads_are_balanced_as_well_as_possible() {
        // All or most of the load in the bottom layer (ids 0..16), and a pseudo-random load.
        let order = hilbert_order([4, 4, 4]);
        for case in 0..3 {
            let loads: Vec<f64> = (0..64u32)
                .map(|b| match case {
                    0 | 1 if b < 16 => 100.0,
                    0 => 0.0,
                    1 => 1.0,
                    _ => f64::from((b * 7919 + 13) % 101),
                })
                .collect();
            let along: Vec<f64> = order.iter().map(|&b| loads[b as usize]).collect();
            let total: f64 = loads.iter().sum();
            for workers in 2..=12 {
                let p = hilbert_placement([4, 4, 4], &loads, workers);
                let best = optimal_max_run(&along, workers as usize) * f64::from(workers) / total;
                let got = imbalance(&loads, &p, workers);
                assert!(
                    got <= best * (1.0 + 1e-12),
                    "{case}, {workers}: {got} > {best}"
                );
            }
        }
    }

    #[test]
    fn cuts_are_on_the_nearer_side_of_the_load_targets() {
        assert_eq!(cuts(&[1.0; 7], 3), [0, 2, 5, 7]);
        // A stretch of zero loads is split by block count.
        assert_eq!(cuts(&[1.0, 0.0, 0.0, 0.0, 0.0, 1.0], 2), [0, 3, 6]);
    }

    #[test]
    fn every_worker_gets_a_block() {
        let mut loads = vec![0.0; 24];
        loads[hilbert_order([3, 2, 4])[5] as usize] = 1.0; // one block carries all the load
        for workers in 1..=24 {
            let p = hilbert_placement([3, 2, 4], &loads, workers);
            let mut used = vec![false; workers as usize];
            p.iter().for_each(|&w| used[w as usize] = true);
            assert!(used.iter().all(|&u| u), "{workers}: {p:?}");
        }
        // More workers than blocks: one block each.
        let mut p = hilbert_placement([3, 2, 4], &loads, 30);
        p.sort_unstable();
        assert_eq!(p, (0..24).collect::<Vec<_>>());
    }

    /// The 26-neighbourhoods of a `dims` grid, by block id.
    fn grid_neighbours(dims: [u32; 3]) -> Vec<Vec<u32>> {
        let grid = crate::block::BlockGrid::new(glam::DVec3::ZERO, glam::DVec3::ONE, dims);
        (0..grid.len() as u32).map(|b| grid.neighbours(b)).collect()
    }

    #[test]
    fn interior_shares_count_blocks_without_remote_neighbours() {
        // 1×1×4 slabs, 2 per worker: only the slabs at the cut have a remote neighbour.
        let n = grid_neighbours([1, 1, 4]);
        let shares = interior_shares(&[1.0, 3.0, 1.0, 1.0], &[0, 0, 1, 1], 2, &n);
        assert_eq!(shares, [0.25, 0.5]);
        assert_eq!(interior_shares(&[1.0; 4], &[0; 4], 2, &n), [1.0, 0.0]);
        // The layouts of the 128k bench, cut by load along the Hilbert curve (the top
        // layer, partly empty, lighter): on the cubic grid worker 0 has no interior block,
        // the taller grid gives both workers some.
        let layer_loads = |dims: [u32; 3]| -> Vec<f64> {
            let per_layer = (dims[0] * dims[1]) as usize;
            (0..dims[2] as usize)
                .flat_map(|z| {
                    std::iter::repeat_n(
                        if z + 1 == dims[2] as usize { 0.6 } else { 1.0 },
                        per_layer,
                    )
                })
                .collect()
        };
        for (dims, worker0_interior) in [([2, 2, 4], false), ([1, 2, 8], true)] {
            let loads = layer_loads(dims);
            let p = hilbert_placement(dims, &loads, 2);
            let shares = interior_shares(&loads, &p, 2, &grid_neighbours(dims));
            assert_eq!(shares[0] > 0.0, worker0_interior, "{dims:?}: {shares:?}");
            assert!(shares.iter().all(|s| (0.0..=1.0).contains(s)));
        }
    }

    #[test]
    fn imbalance_is_max_over_mean() {
        assert_eq!(imbalance(&[1.0, 2.0, 3.0, 6.0], &[0, 0, 1, 1], 2), 1.5);
        assert_eq!(imbalance(&[0.0; 4], &[0, 0, 0, 1], 2), 1.5);
        assert_eq!(imbalance(&[2.0, 2.0], &[1, 0], 2), 1.0);
    }

    /// Reads `text` as a placement file of `blocks` blocks on 2 workers; also the path.
    fn read(text: &[u8], blocks: usize) -> (Result<Vec<u32>, PlacementError>, String) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("placement.txt");
        std::fs::write(&path, text).unwrap();
        let shown = path.display().to_string();
        (read_placement_file(&path, blocks, 2), shown)
    }

    #[test]
    fn reads_a_valid_placement_file() {
        let text = b"# block worker\n\n0 1\n  3\t0  # comment\r\n2 1\n1 0\n# end";
        assert_eq!(read(text, 4).0.unwrap(), [1, 0, 1, 0]);
    }

    #[test]
    fn placement_file_errors_name_the_file_and_line() {
        let bad = ":2: expected `block worker`";
        let cases: [(&[u8], usize, &str); 13] = [
            (b"0 0\n1\n", 2, bad),
            (b"0 0\n1 0 1\n", 2, bad),
            (b"0 0\n1 x\n", 2, bad),
            (b"0 0\n-1 0\n", 2, bad),
            (b"0 0\n1 1.5\n", 2, bad),
            (b"0 0\n\xff 1\n", 2, bad),
            (b"0 0\n\n3 1\n", 3, ":3: block 3 does not exist"),
            (b"0 0\n1 2\n", 2, ":2: worker 2 does not exist"),
            (b"0 0\n1 1\n#\n0 1\n", 2, ":4: block 0 is placed twice"),
            (b"0 0\n2 1\n", 3, ":2: end of file, but 1 blocks"),
            (b"0 0\n9 1\n", 10, ": 1, 2, 3, 4, 5 and 3 more"),
            (b"0 1\n1 1\n", 2, ":2: end of file, but 1 workers"),
            (b"", 0, ":0: end of file, but 2 workers have no block: 0, 1"),
        ];
        for (text, blocks, want) in cases {
            let (result, path) = read(text, blocks);
            let msg = result.unwrap_err().to_string();
            assert!(msg.starts_with(&path) && msg.contains(want), "{msg}");
        }
        let err = read_placement_file(Path::new("/nonexistent/p.txt"), 1, 1).unwrap_err();
        assert!(matches!(err, PlacementError::Io(..)), "{err}");
        assert!(err
            .to_string()
            .starts_with("/nonexistent/p.txt: cannot read"));
    }
}

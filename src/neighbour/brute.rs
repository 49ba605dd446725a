//! Brute-force neighbour search: the O(n²) oracle that Verlet lists are checked against in
//! tests and in `neighbour.check = true` runs.

use glam::DVec3;

/// Every pair `(a, b)` of local indices, `id[a] < id[b]`, with at least one owned particle
/// and `|x_a − x_b| < r_a + r_b + skin`, sorted.
pub fn pairs_within(
    x: &[DVec3],
    radius: &[f64],
    id: &[u64],
    n_owned: usize,
    skin: f64,
) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..n_owned {
        for j in 0..x.len() {
            if j == i || (j < n_owned && j < i) {
                continue;
            }
            let d = x[i] - x[j];
            let cut = radius[i] + radius[j] + skin;
            if d.dot(d) < cut * cut {
                let (a, b) = if id[i] < id[j] { (i, j) } else { (j, i) };
                out.push((a as u32, b as u32));
            }
        }
    }
    out.sort_unstable();
    out
}

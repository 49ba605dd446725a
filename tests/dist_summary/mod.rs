//! Figures read back from what `grainflow run --workers` and `grainflow check --workers`
//! print, for `tests/distributed.rs`.

/// Blocks per worker, from the run summary's `worker K: N blocks` lines.
pub fn blocks_per_worker(summary: &str) -> Vec<usize> {
    summary
        .lines()
        .filter_map(|l| l.trim().strip_prefix("worker "))
        .filter_map(|l| l.split(": ").nth(1)?.split(' ').next()?.parse().ok())
        .collect()
}

/// Per worker (blocks, interior share as printed), and the placement imbalance as printed:
/// from a run summary's `worker K: N blocks (P % of their load …` and `placement imbalance`,
/// or from `grainflow check --workers`'s `worker K  N blocks, …, P % of it …` and
/// `estimated imbalance`.
pub fn placement_figures(text: &str) -> (Vec<(usize, String)>, String) {
    let workers = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("worker "))
        .filter_map(|l| {
            let words: Vec<&str> = l.split_whitespace().collect();
            let blocks = words.get(1)?.parse().ok()?;
            let at = (1..words.len().saturating_sub(2)).find(|&i| {
                words[i] == "%" && words[i + 1] == "of" && ["their", "it"].contains(&words[i + 2])
            })?;
            Some((blocks, words[at - 1].trim_start_matches('(').to_string()))
        })
        .collect();
    let imbalance = text
        .split(" imbalance ")
        .nth(1)
        .and_then(|t| t.split([' ', ',']).next())
        .unwrap_or_default()
        .to_string();
    (workers, imbalance)
}

/// The numbers in a summary line `segments: N block migrations over E …`.
pub fn migrations(summary: &str) -> Option<(u64, u64)> {
    let line = summary.lines().find(|l| l.starts_with("segments: "))?;
    let mut words = line.split_whitespace();
    let n = words.nth(1)?.parse().ok()?;
    let e = words.nth(3)?.parse().ok()?;
    Some((n, e))
}

/// Worker `k`'s share of its compute time spent off the CPU, from a run's summary line
/// `worker k: … compute C s (O s of it off the CPU), …`.
pub fn off_cpu_share(summary: &str, k: u32) -> Option<f64> {
    let line = summary
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("worker {k}:")))?;
    let after = line.split(", compute ").nth(1)?;
    let mut words = after.split_whitespace();
    let compute: f64 = words.next()?.parse().ok()?;
    let off: f64 = words.nth(1)?.trim_start_matches('(').parse().ok()?;
    (after.contains("s of it off the CPU)") && compute > 0.0).then_some(off / compute)
}

//! A one-line description of the machine a benchmark ran on (CPU model, CPUs, caches), so a
//! printed figure says where it was measured: the block-count and worker ratios depend on
//! the cache sizes and on what else shares the host.

use std::fs;

/// The CPU model, the number of CPUs this process may use, and the data caches of CPU 0
/// (size and how many CPUs share each), e.g. `AMD EPYC, 2 CPUs, L1d 32K, L2 1024K, L3 32768K
/// shared by 2`. Parts the system does not expose are left out.
pub(super) fn description() -> String {
    let mut parts = vec![cpu_model().unwrap_or_else(|| "unknown CPU".to_string())];
    if let Ok(n) = std::thread::available_parallelism() {
        parts.push(format!("{n} CPUs"));
    }
    parts.extend(caches());
    parts.join(", ")
}

/// The first `model name` of `/proc/cpuinfo`.
fn cpu_model() -> Option<String> {
    let info = fs::read_to_string("/proc/cpuinfo").ok()?;
    info.lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, model)| model.trim().to_string())
        .filter(|m| !m.is_empty())
}

/// CPU 0's data and unified caches from sysfs, lowest level first.
fn caches() -> Vec<String> {
    let mut found = Vec::new();
    for index in 0.. {
        let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{index}");
        let read = |name: &str| fs::read_to_string(format!("{dir}/{name}")).ok();
        let Some(level) = read("level") else { break };
        let kind = read("type").unwrap_or_default();
        let kind = kind.trim();
        if kind == "Instruction" {
            continue;
        }
        let Some(size) = read("size") else { continue };
        let mut text = format!(
            "L{}{} {}",
            level.trim(),
            if kind == "Data" { "d" } else { "" },
            size.trim()
        );
        if let Some(sharing) = read("shared_cpu_list").as_deref().map(cpu_count) {
            if sharing > 1 {
                text.push_str(&format!(" shared by {sharing}"));
            }
        }
        found.push(text);
    }
    found
}

/// The number of CPUs in a sysfs CPU list such as `0-3,8,10-11`.
fn cpu_count(list: &str) -> usize {
    list.trim()
        .split(',')
        .filter(|r| !r.is_empty())
        .map(|range| match range.split_once('-') {
            Some((a, b)) => match (a.parse::<usize>(), b.parse::<usize>()) {
                (Ok(a), Ok(b)) if b >= a => b - a + 1,
                _ => 1,
            },
            None => 1,
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_are_counted() {
        assert_eq!(cpu_count("0"), 1);
        assert_eq!(cpu_count("0-1\n"), 2);
        assert_eq!(cpu_count("0-3,8,10-11"), 7);
        assert_eq!(cpu_count(""), 0);
    }

    #[test]
    fn description_names_the_cpu_count() {
        let text = description();
        let n = std::thread::available_parallelism().map_or(0, |n| n.get());
        assert!(text.contains(&format!("{n} CPUs")), "{text}");
    }
}

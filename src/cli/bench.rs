//! `grainflow bench`: the engine's speed and memory figures, measured as ratios within one
//! run (the machines are shared and noisy, so absolute numbers mean little).
//!
//! Each configuration runs the block-settle scene with output off; memory is measured in child
//! processes (peak resident set size, `VmHWM`), so each figure comes from a fresh process.

use std::path::PathBuf;
use std::process::Command;

use anyhow::{bail, Context};

use grainflow::scene;
use grainflow::sim::{self, RunOptions};

/// Arguments of `grainflow bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// The scene to measure.
    #[arg(long, default_value = "examples/block_settle.toml")]
    scene: PathBuf,
    /// Steps per measured run.
    #[arg(long, default_value_t = 2000)]
    steps: u64,
    /// Rounds of timings (each configuration once per round, alternated; the best is kept).
    #[arg(long, default_value_t = 2)]
    repeat: usize,
    /// Skip the 128 000-particle runs.
    #[arg(long)]
    small: bool,
    /// Measure distributed runs instead: local worker processes against in-process runs
    /// (each a child process, alternated), with halo traffic and network time.
    #[arg(long)]
    distributed: bool,
    /// Override a scene key for every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

/// One configuration to time: its label, its scene overrides and its thread count.
struct Config {
    label: &'static str,
    sets: Vec<String>,
    threads: usize,
}

/// Particle-steps/s of each configuration in each round of [`timed`].
struct Rates {
    /// `rounds[r][c]`: configuration `c` in round `r`.
    rounds: Vec<Vec<f64>>,
}

impl Rates {
    /// The best rate of configuration `c`.
    fn best(&self, c: usize) -> f64 {
        self.rounds.iter().map(|r| r[c]).fold(0.0, f64::max)
    }

    /// The rate of configuration `a` over that of `b` (a speed ratio; with `a` the faster
    /// one, the time ratio of `b` to `a`): from the best of each, and the median of the
    /// rounds' own ratios (robust to a round disturbed by other load).
    fn ratio(&self, a: usize, b: usize) -> (f64, f64) {
        self.ratio_of_fastest(&[a], &[b])
    }

    /// As [`Rates::ratio`], each side being the fastest of its configurations `a` and `b`
    /// (in each round for the median).
    fn ratio_of_fastest(&self, a: &[usize], b: &[usize]) -> (f64, f64) {
        let fastest = |r: &[f64], of: &[usize]| of.iter().map(|&c| r[c]).fold(0.0, f64::max);
        let mut per_round: Vec<f64> = self
            .rounds
            .iter()
            .map(|r| fastest(r, a) / fastest(r, b))
            .collect();
        per_round.sort_by(f64::total_cmp);
        let median = per_round[per_round.len() / 2];
        let best = |of: &[usize]| of.iter().map(|&c| self.best(c)).fold(0.0, f64::max);
        (best(a) / best(b), median)
    }
}

/// A ratio from [`Rates::ratio`] as printed: best, then median of rounds.
fn ratio_text((best, median): (f64, f64)) -> String {
    format!("{best:.3} (median of rounds {median:.3})")
}

/// Times `configs` in alternation, `args.repeat` rounds of one run each: a ratio of two of
/// them then compares runs taken side by side, not minutes apart on a machine whose load
/// drifts.
fn timed(args: &BenchArgs, configs: &[Config]) -> anyhow::Result<Rates> {
    let mut scenes = Vec::with_capacity(configs.len());
    for c in configs {
        let mut sets = args.overrides.clone();
        sets.push(format!("time.steps={}", args.steps));
        sets.extend_from_slice(&c.sets);
        scenes.push(scene::load(&args.scene, &sets)?);
    }
    let mut rounds = Vec::new();
    for _ in 0..args.repeat.max(1) {
        let mut round = Vec::with_capacity(configs.len());
        for (c, scene) in configs.iter().zip(&scenes) {
            let s = sim::run(
                scene,
                &RunOptions {
                    threads: Some(c.threads),
                    ..RunOptions::default()
                },
            )
            .with_context(|| format!("{}: {}", c.label, args.scene.display()))?;
            eprintln!(
                "  {:<44} {:>8.3} s  {:>10.3e} particle-steps/s",
                c.label,
                s.wall.as_secs_f64(),
                s.particle_steps_per_second
            );
            round.push(s.particle_steps_per_second);
        }
        rounds.push(round);
    }
    Ok(Rates { rounds })
}

/// Peak RSS (bytes) of a child `grainflow run` with the given overrides.
fn peak_rss(args: &BenchArgs, extra: &[String]) -> anyhow::Result<u64> {
    let exe = std::env::current_exe().context("cannot find the grainflow executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("run").arg(&args.scene).args([
        "--quiet",
        "--no-output",
        "--threads",
        "1",
        "--report-peak-rss",
    ]);
    for s in args.overrides.iter().chain(extra) {
        cmd.arg("--set").arg(s);
    }
    cmd.arg("--set").arg("time.steps=200");
    let out = cmd.output().context("cannot run the child process")?;
    if !out.status.success() {
        bail!(
            "child run failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .find_map(|l| l.strip_prefix("peak_rss_bytes "))
        .and_then(|v| v.trim().parse().ok())
        .context("child did not report its peak RSS")
}

fn lattice(nx: u32, ny: u32, nz: u32) -> Vec<String> {
    // The block-settle lattice scaled in x and y; the domain and box follow.
    let (lx, ly, lz) = (nx as f64 * 1e-3, ny as f64 * 1e-3, nz as f64 * 1e-3 + 10e-3);
    vec![
        format!("particles.0.count=[{nx},{ny},{nz}]"),
        format!("domain.max=[{lx},{ly},{lz}]"),
        format!("walls.0.max=[{lx},{ly},{lz}]"),
    ]
}

/// What a child `grainflow run` printed: particle-steps/s, the share of its compute time
/// its compute threads spent off the CPU (%), and for a distributed run the halo bytes,
/// network microseconds and network threads' CPU microseconds per step.
struct ChildRun {
    rate: f64,
    off_cpu_percent: Option<f64>,
    halo_bytes: Option<f64>,
    network_us: Option<f64>,
    network_thread_us: Option<f64>,
}

/// The number after `before` and up to the next space in `line`.
fn number_after(line: &str, before: &str) -> Option<f64> {
    line.split(before)
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The number just before `after` in `line` (from the previous space or parenthesis).
fn number_before(line: &str, after: &str) -> Option<f64> {
    let head = line.split(after).next().filter(|h| h.len() < line.len())?;
    head.rsplit([' ', '(']).next()?.parse().ok()
}

/// Runs `grainflow run` in a child process with `extra` arguments and reads its summary.
fn child_run(args: &BenchArgs, sets: &[String], extra: &[&str]) -> anyhow::Result<ChildRun> {
    let mut argv: Vec<String> = vec!["run".into(), args.scene.display().to_string()];
    argv.extend(["--quiet", "--no-output"].map(String::from));
    argv.extend(extra.iter().map(|s| s.to_string()));
    for s in args.overrides.iter().chain(sets) {
        argv.extend(["--set".to_string(), s.clone()]);
    }
    argv.extend(["--set".to_string(), format!("time.steps={}", args.steps)]);
    let text = run_child(&argv)?;
    let workers = text.lines().find(|l| l.starts_with("workers: "));
    let wall = text.lines().find(|l| l.starts_with("wall "));
    Ok(ChildRun {
        rate: rate_of(&text).context("child did not report its rate")?,
        off_cpu_percent: wall.and_then(|l| number_before(l, " % of compute off the CPU")),
        halo_bytes: workers.and_then(|l| number_after(l, "halo ")),
        network_us: workers.and_then(|l| number_after(l, "network ")),
        network_thread_us: workers.and_then(|l| number_after(l, "network threads' CPU ")),
    })
}

/// Runs this executable with `argv` in a child process; returns what it printed, or an
/// error with what it said on failure.
pub(super) fn run_child(argv: &[String]) -> anyhow::Result<String> {
    let exe = std::env::current_exe().context("cannot find the grainflow executable")?;
    let out = Command::new(exe)
        .args(argv)
        .output()
        .context("cannot run the child process")?;
    if !out.status.success() {
        bail!(
            "child run {argv:?} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The particle-steps/s a `grainflow run` summary reports.
pub(super) fn rate_of(summary: &str) -> Option<f64> {
    summary
        .lines()
        .filter(|l| l.starts_with("wall "))
        .find_map(|l| l.split(", ").nth(1)?.split(' ').next()?.parse().ok())
}

/// The block layouts `bench --distributed` compares on: the engine's cubic 2×2×4, whose
/// load-balanced Hilbert cut (7 blocks / 9) leaves worker 0 no block without a remote
/// neighbour, and 1×2×8, whose cut runs across the tall axis, so each worker has blocks with
/// no remote neighbour to compute while the halo travels (and 28 % fewer halo bytes).
/// In-process, both cost the same.
const DISTRIBUTED_LAYOUTS: [&str; 2] = ["[2,2,4]", "[1,2,8]"];

/// `bench --distributed`: worker processes against in-process runs on the same blocks.
fn bench_distributed(args: &BenchArgs) -> anyhow::Result<()> {
    let scene_sets = if args.small {
        Vec::new()
    } else {
        lattice(40, 40, 80)
    };
    let [cubic, tall] = DISTRIBUTED_LAYOUTS;
    let one = ["--threads", "1"].as_slice();
    let two = ["--threads", "2"].as_slice();
    let workers1 = ["--workers", "1", "--threads", "1"].as_slice();
    let workers2 = ["--workers", "2", "--threads", "1"].as_slice();
    // (label, blocks, arguments); the ratios below index this table.
    let configs: [(&str, &str, &[&str]); 6] = [
        ("in-process, 1 thread", cubic, one),
        ("--workers 1 (1 thread)", cubic, workers1),
        ("in-process, 2 threads", cubic, two),
        ("--workers 2 (1 thread each)", cubic, workers2),
        ("in-process, 2 threads", tall, two),
        ("--workers 2 (1 thread each)", tall, workers2),
    ];
    // The fastest run of each configuration, for the `--workers 2` traffic figures.
    let mut fastest: Vec<Option<ChildRun>> = (0..configs.len()).map(|_| None).collect();
    let mut rounds = Vec::new();
    eprintln!(
        "distributed timings ({} particles' scene, {} steps, 16 blocks, best of {}):",
        if args.small { "32k" } else { "128k" },
        args.steps,
        args.repeat
    );
    for _ in 0..args.repeat.max(1) {
        let mut round = Vec::with_capacity(configs.len());
        for (k, (label, blocks, extra)) in configs.iter().enumerate() {
            let mut sets = scene_sets.clone();
            sets.push(format!("run.blocks={blocks}"));
            let r = child_run(args, &sets, extra)?;
            let off = r.off_cpu_percent.map_or(String::new(), |p| {
                format!(", compute {p:4.1} % off the CPU")
            });
            eprintln!(
                "  {label:<30} {blocks:<8} {:>10.3e} particle-steps/s{off}",
                r.rate
            );
            round.push(r.rate);
            if fastest[k].as_ref().is_none_or(|b| r.rate > b.rate) {
                fastest[k] = Some(r);
            }
        }
        rounds.push(round);
    }
    let rates = Rates { rounds };
    println!("grainflow bench --distributed: {}", args.scene.display());
    println!("  machine: {}", super::machine::description());
    // (what, configuration over configuration, what the ratio means)
    let ratios = [
        (
            format!("--workers 1 / in-process 1 thread, blocks {cubic}"),
            (1, 0),
            "speed ratio",
        ),
        (
            format!("--workers 2 / in-process 2 threads, blocks {cubic}"),
            (3, 2),
            "speed ratio; target >= 0.90",
        ),
        (
            format!("--workers 2 / in-process 2 threads, blocks {tall}"),
            (5, 4),
            "speed ratio; target >= 0.90",
        ),
        (
            format!("in-process 2 threads, blocks {tall} / {cubic}"),
            (4, 2),
            "speed ratio: the layouts' own cost",
        ),
    ];
    for (what, (a, b), meaning) in ratios {
        println!(
            "  {:<52} {} ({meaning})",
            format!("{what}:"),
            ratio_text(rates.ratio(a, b))
        );
    }
    // What a user compares: each way of running on its faster layout.
    println!(
        "  {:<52} {} (speed ratio; target >= 0.90)",
        "--workers 2 / in-process 2 threads, faster layouts:",
        ratio_text(rates.ratio_of_fastest(&[3, 5], &[2, 4]))
    );
    // The `--workers 2` configurations, and the in-process runs they are compared with.
    for (k, blocks) in [(3, cubic), (5, tall)] {
        if let (Some(r), Some(local)) = (&fastest[k], &fastest[k - 1]) {
            println!(
                "  --workers 2, blocks {blocks}: halo {:.0} bytes/step between workers, network {:.1} µs/step, network threads' CPU {:.1} µs/step (both workers); compute threads off the CPU {:.1} % of their compute time (in-process 2 threads: {:.1} %)",
                r.halo_bytes.unwrap_or(f64::NAN),
                r.network_us.unwrap_or(f64::NAN),
                r.network_thread_us.unwrap_or(f64::NAN),
                r.off_cpu_percent.unwrap_or(f64::NAN),
                local.off_cpu_percent.unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}

pub(super) fn bench(mut args: BenchArgs) -> anyhow::Result<()> {
    // Benchmarks run a fixed number of steps.
    if let Ok(scene) = scene::load(&args.scene, &args.overrides) {
        args.overrides
            .extend(grainflow::sweep::fixed_step_overrides(&scene));
    }
    if args.distributed {
        return bench_distributed(&args);
    }
    let blocks = |b: [u32; 3]| format!("run.blocks=[{},{},{}]", b[0], b[1], b[2]);
    let mut report = Vec::new();
    eprintln!(
        "timings ({} steps, best of {}, configurations alternated):",
        args.steps, args.repeat
    );

    let config = |label, sets: Vec<String>, threads| Config {
        label,
        sets,
        threads,
    };
    let small = timed(
        &args,
        &[
            config("32k, 1 block, 1 thread", vec![blocks([1, 1, 1])], 1),
            config("32k, 16 blocks, 1 thread", vec![blocks([2, 2, 4])], 1),
            config("32k, 64 blocks, 1 thread", vec![blocks([4, 4, 4])], 1),
            config("32k, 16 blocks, 2 threads", vec![blocks([2, 2, 4])], 2),
        ],
    )?;
    // Time ratio of configuration `slow` to `fast`.
    let cost = |rates: &Rates, slow, fast| ratio_text(rates.ratio(fast, slow));
    report.push(format!(
        "single thread, 1 block:            {:.3e} particle-steps/s",
        small.best(0)
    ));
    report.push(format!(
        "32k: 16 blocks / 1 block cost:     {} (time ratio)",
        cost(&small, 1, 0)
    ));
    report.push(format!(
        "32k: 64 blocks / 1 block cost:     {} (time ratio)",
        cost(&small, 2, 0)
    ));
    report.push(format!(
        "32k: 2 threads / 1 thread speed-up: {:.3} (16 blocks)",
        small.best(3) / small.best(1)
    ));
    if !args.small {
        let big = lattice(40, 40, 80);
        let with = |b: [u32; 3]| {
            let mut v = big.clone();
            v.push(blocks(b));
            v
        };
        let rates = timed(
            &args,
            &[
                config("128k, 1 block, 1 thread", with([1, 1, 1]), 1),
                config("128k, 16 blocks, 1 thread", with([2, 2, 4]), 1),
                config("128k, 16 blocks, 2 threads", with([2, 2, 4]), 2),
            ],
        )?;
        report.push(format!(
            "128k: 16 blocks / 1 block cost:    {} (time ratio; target <= 1.10)",
            cost(&rates, 1, 0)
        ));
        report.push(format!(
            "128k: 2 threads / 1 thread:        {:.3} (target >= 1.8)",
            rates.best(2) / rates.best(1)
        ));
        let small = lattice(20, 20, 20);
        let mut small_sets = small.clone();
        small_sets.push(blocks([1, 1, 1]));
        let mut big_sets = big.clone();
        big_sets.push(blocks([1, 1, 1]));
        let rss_small = peak_rss(&args, &small_sets)?;
        let rss_big = peak_rss(&args, &big_sets)?;
        let per = (rss_big as f64 - rss_small as f64) / 120_000.0;
        report.push(format!(
            "memory: (peak RSS 128k - peak RSS 8k) / 120000 = {per:.0} bytes/particle (target <= 400; {} and {} bytes)",
            rss_big, rss_small
        ));
    }
    println!("grainflow bench: {}", args.scene.display());
    println!("  machine: {}", super::machine::description());
    for line in report {
        println!("  {line}");
    }
    Ok(())
}

/// Peak resident set size of this process (bytes), from `/proc/self/status`.
pub(super) fn own_peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_share_off_the_cpu_from_a_summary_line() {
        let line = "wall 9.998 s, 1.280e7 particle-steps/s; compute 94.4 % (2.7 % of compute off the CPU), waiting 5.6 % of thread time; 16 list rebuilds";
        assert_eq!(number_before(line, " % of compute off the CPU"), Some(2.7));
        assert_eq!(number_after(line, "compute "), Some(94.4));
        let without =
            "wall 9.998 s, 1.280e7 particle-steps/s; compute 94.4 %, waiting 5.6 % of thread time";
        assert_eq!(number_before(without, " % of compute off the CPU"), None);
    }

    #[test]
    fn the_fastest_configurations_are_compared_round_by_round() {
        let rates = Rates {
            rounds: vec![
                vec![1.0, 4.0, 2.0, 3.0],
                vec![2.0, 1.0, 4.0, 1.0],
                vec![1.0, 3.0, 1.0, 2.0],
            ],
        };
        // Best of all rounds: max(4, 3) / max(2, 4); per round 4/2, 2/4, 3/1: median 2.
        assert_eq!(rates.ratio_of_fastest(&[1, 3], &[0, 2]), (1.0, 2.0));
        assert_eq!(rates.ratio(3, 2), (0.75, 1.5));
    }
}

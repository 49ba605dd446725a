//! `grainflow run`: run a scene — in this process, or on local worker processes with
//! `--workers N` — and print the end-of-run summary.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;

use super::cluster::{self, CoordinatorOptions};
use super::local_cluster::LocalCluster;
use super::recovery::Recovery;
use super::SceneArgs;
use grainflow::scene::{self, Scene};
use grainflow::sim::{self, Executor, RunOptions, RunSummary};

/// Output options shared by the commands that run a scene.
#[derive(Debug, Clone, clap::Args)]
pub struct OutputArgs {
    /// Output directory (default: the scene's `output.dir`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write no output files.
    #[arg(long)]
    no_output: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

impl OutputArgs {
    /// Whether the run writes output files (not `--no-output`).
    pub(super) fn writes_output(&self) -> bool {
        !self.no_output
    }
}

/// Arguments of `grainflow run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Compute threads (0 = all cores; default: the scene's `run.threads`). With
    /// `--workers`, threads of each worker (default: the cores shared out among them).
    #[arg(long)]
    threads: Option<usize>,
    /// Run on this many local worker processes talking QUIC over loopback, coordinated by
    /// this one (0: in this process).
    #[arg(long, default_value_t = 0)]
    workers: usize,
    #[command(flatten)]
    coordinator: CoordinatorOptions,
    /// With --workers: make local worker process K's compute F times slower (repeatable),
    /// e.g. `--worker-slowdown 1:2`. Processes get their worker ids in the order they
    /// join; the summary shows the slowed one by its compute off the CPU.
    #[arg(long, value_name = "K:F")]
    worker_slowdown: Vec<String>,
    #[command(flatten)]
    output: OutputArgs,
    #[command(flatten)]
    resume: ResumeArg,
    /// With --workers and checkpoints (`output.checkpoint_every`): when a worker process is
    /// lost, start new ones and resume from the last checkpoint, at most this many times
    /// (0: stop at the first loss, with an error naming the worker).
    #[arg(long, default_value_t = 3, value_name = "N")]
    max_recoveries: u32,
    /// Print the process's peak resident set size at the end (for `grainflow bench`).
    #[arg(long, hide = true)]
    report_peak_rss: bool,
}

/// `--resume[=FILE]`, of `run` and `coordinator`.
#[derive(Debug, Clone, clap::Args)]
pub struct ResumeArg {
    /// Continue an interrupted run from its last checkpoint (`output.checkpoint_every`):
    /// the output directory's `checkpoint.gfc`, or `--resume=FILE`. Give the same scene
    /// and `--set` overrides as the run that wrote it; the threads, the workers and
    /// in-process or not may differ, and so may `time.steps` (or `time.end`): a finished
    /// run keeps its last checkpoint, and `--resume --set time.steps=N` extends it to N.
    #[arg(long, value_name = "FILE", require_equals = true)]
    #[allow(clippy::option_option)]
    resume: Option<Option<PathBuf>>,
}

impl ResumeArg {
    /// The checkpoint to resume `scene` from, if asked.
    pub(super) fn path(&self, scene: &Scene) -> Option<PathBuf> {
        self.resume.as_ref().map(|file| match file {
            Some(file) => file.clone(),
            None => scene.output.dir.join(sim::checkpoint::FILE_NAME),
        })
    }
}

/// Loads the scene of `args`, with the output directory of `output`.
pub(super) fn load_scene(args: &SceneArgs, output: &OutputArgs) -> anyhow::Result<Scene> {
    let mut scene = scene::load(&args.scene, &args.overrides)?;
    if let Some(out) = &output.out {
        scene.output.dir = out.clone();
    }
    Ok(scene)
}

pub(super) fn run(args: RunArgs, log_level: &str, log_json: bool) -> anyhow::Result<()> {
    let scene = load_scene(&args.scene, &args.output)?;
    let resume = args.resume.path(&scene);
    if args.workers == 0 {
        run_and_report(
            &args.scene,
            scene,
            &args.output,
            Executor::Local,
            args.threads,
            resume,
        )?;
    } else {
        run_on_local_workers(&args, scene, resume, log_level, log_json)?;
    }
    if args.report_peak_rss {
        if let Some(rss) = super::bench::own_peak_rss() {
            println!("peak_rss_bytes {rss}");
        }
    }
    Ok(())
}

/// Runs the scene of `args` on `args.workers` local worker processes and prints the
/// summary. A run that writes checkpoints and loses a worker process starts new ones and
/// resumes from its last checkpoint (`--max-recoveries` times at most): the determinism
/// contract makes the result that of a run that lost nothing.
fn run_on_local_workers(
    args: &RunArgs,
    scene: Scene,
    resume: Option<PathBuf>,
    log_level: &str,
    log_json: bool,
) -> anyhow::Result<()> {
    let (per_worker, threads) = local_worker_threads(args.workers, args.threads)?;
    let slowdowns = parse_slowdowns(&args.worker_slowdown, args.workers)?;
    let text = cluster::read_scene_text(&args.scene.scene)?;
    let hash = sim::distributed::scene_hash(&text, &args.scene.overrides);
    let recovery = Recovery::new(
        &args.scene,
        &args.output,
        &scene,
        args.max_recoveries,
        "new worker processes resume",
    );
    let mut local = recovery.run(scene, resume, |scene, resume| {
        // Fresh credentials and processes each time; dropping `local` kills those left.
        let (mut local, credential, ca) = LocalCluster::new()?;
        // The workers start once the coordinator listens; their handles come back here.
        let (started_tx, started_rx) = std::sync::mpsc::channel();
        let workers = args.workers;
        let level = log_level.to_string();
        let mut spawner = Some(local.spawner());
        let slowdowns = slowdowns.clone();
        let on_listening: sim::distributed::OnListening = Box::new(move |addr| {
            if let Some(spawner) = spawner.take() {
                let spawned =
                    spawner.spawn(addr, workers, per_worker, &level, log_json, &slowdowns);
                let _ = started_tx.send(spawned);
            }
        });
        let listen = SocketAddr::from((Ipv4Addr::LOCALHOST, 0));
        let setup = cluster::dist_setup(
            &args.coordinator,
            listen,
            args.workers,
            credential,
            ca,
            hash,
            Some(on_listening),
        )?;
        let result = run_scene(
            scene,
            &args.output,
            Executor::Distributed(Box::new(setup)),
            Some(threads),
            resume,
        );
        if let Ok(spawned) = started_rx.try_recv() {
            local.adopt(spawned?);
        }
        // On an error the run's message names the worker; the processes die with `local`.
        Ok((result, local))
    })?;
    // Workers finish right after the coordinator; a failed one is worth knowing.
    local.wait(Duration::from_secs(10))
}

/// The compute threads of each of `workers` local worker processes and in all, for
/// `--threads` (threads of each worker; 0 or absent: the cores shared out among them, at
/// least one each). `grainflow check --workers` plans with the same figures.
pub(super) fn local_worker_threads(
    workers: usize,
    threads: Option<usize>,
) -> anyhow::Result<(usize, usize)> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_worker = match threads {
        Some(0) | None => cores.checked_div(workers).unwrap_or(1).max(1),
        Some(t) => t,
    };
    let total = per_worker.checked_mul(workers).with_context(|| {
        format!("--workers {workers} --threads {per_worker}: too many threads in all")
    })?;
    Ok((per_worker, total))
}

/// Parses `--worker-slowdown K:F` options for `workers` local workers.
fn parse_slowdowns(options: &[String], workers: usize) -> anyhow::Result<Vec<(usize, f64)>> {
    options
        .iter()
        .map(|o| {
            let bad = || {
                anyhow::anyhow!(
                    "--worker-slowdown {o}: expected K:F with K a worker process in 0..{workers} and F in [1, 1000]"
                )
            };
            let (k, f) = o.split_once(':').ok_or_else(bad)?;
            let k: usize = k.trim().parse().map_err(|_| bad())?;
            let f: f64 = f.trim().parse().map_err(|_| bad())?;
            if k >= workers || !(f.is_finite() && (1.0..=1000.0).contains(&f)) {
                return Err(bad());
            }
            Ok((k, f))
        })
        .collect()
}

/// Runs `scene` on `executor` (planning for `threads` compute threads in all; from the
/// checkpoint `resume` if given) and prints the summary.
pub(super) fn run_and_report(
    args: &SceneArgs,
    scene: Scene,
    output: &OutputArgs,
    executor: Executor,
    threads: Option<usize>,
    resume: Option<PathBuf>,
) -> anyhow::Result<()> {
    let s = run_scene(scene, output, executor, threads, resume)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.scene.display()))?;
    print_summary(args, &s);
    Ok(())
}

/// Runs `scene` on `executor` with the options of `output`.
pub(super) fn run_scene(
    scene: Scene,
    output: &OutputArgs,
    executor: Executor,
    threads: Option<usize>,
    resume: Option<PathBuf>,
) -> Result<RunSummary, sim::SimError> {
    let opts = RunOptions {
        threads,
        progress: !output.quiet,
        write_output: !output.no_output,
        resume,
    };
    sim::run_on(scene, &opts, executor)
}

pub(super) fn print_summary(args: &SceneArgs, s: &RunSummary) {
    let wall = s.wall.as_secs_f64();
    let place = match &s.distributed {
        Some(d) => format!("{} worker(s)", d.workers.len()),
        // The pool never has more threads than blocks.
        None => format!(
            "{} thread(s)",
            s.plan
                .threads
                .min(s.plan.blocks.iter().product::<u32>() as usize)
        ),
    };
    let steps = match (&s.plan.adaptive, s.plan.end) {
        (Some(_), Some(end)) => format!(
            "{} adaptive steps of {:.4e} s on average ({} at the fixed-fraction step {:.4e} s)",
            s.steps,
            end / s.steps.max(1) as f64,
            s.plan.steps,
            s.plan.dt
        ),
        _ => format!("{} steps of {:.4e} s", s.steps, s.plan.dt),
    };
    let removed = match (s.inserted, s.removed) {
        (0, 0) => String::new(),
        (i, 0) => format!(" ({i} added by the inlets)"),
        (0, r) => format!(" ({r} removed by the sinks)"),
        (i, r) => format!(" ({i} added by the inlets, {r} removed by the sinks)"),
    };
    println!(
        "{}: {} particles{removed}, {steps} ({}), blocks {:?} on {place}",
        args.scene.display(),
        s.particles,
        s.model,
        s.plan.blocks,
    );
    let busy = s.compute.as_secs_f64();
    let idle = s.idle.as_secs_f64();
    // Below a second of compute, thread start-up and hand-offs around almost no work
    // dominate the time off the CPU (a two-sphere run showed 50 %, a one-sphere run on 16
    // blocks 179 %): the figure says nothing there.
    let off = s
        .off_cpu
        .filter(|_| busy >= 1.0)
        .map_or(String::new(), |t| {
            format!(
                " ({:.1} % of compute off the CPU)",
                100.0 * t.as_secs_f64() / busy.max(1e-12)
            )
        });
    println!(
        "wall {wall:.3} s, {:.3e} particle-steps/s; compute {:.1} %{off}, waiting {:.1} % of thread time; {} list rebuilds",
        s.particle_steps_per_second,
        100.0 * busy / (busy + idle).max(1e-12),
        100.0 * idle / (busy + idle).max(1e-12),
        s.rebuilds
    );
    if let Some(d) = &s.distributed {
        println!(
            "workers: halo {:.0} bytes/step between workers, network {:.1} µs/step{} (all workers), placement imbalance {:.3}, wall with setup {:.3} s",
            d.halo_bytes_per_step,
            d.network_per_step.as_secs_f64() * 1e6,
            d.network_thread_per_step.map_or(String::new(), |t| format!(
                ", network threads' CPU {:.1} µs/step",
                t.as_secs_f64() * 1e6
            )),
            d.imbalance,
            d.wall_with_setup.as_secs_f64()
        );
        let loads: Vec<f64> = d.workers.iter().map(|w| w.compute.as_secs_f64()).collect();
        let mean = loads.iter().sum::<f64>() / loads.len().max(1) as f64;
        if mean > 0.0 {
            let max = loads.iter().copied().fold(0.0, f64::max);
            println!(
                "measured imbalance: {:.3} (max / mean compute time of the workers)",
                max / mean
            );
        }
        if d.epochs > 0 {
            // Boundaries of load-balancing windows and of checkpoints alike.
            println!(
                "segments: {} block migrations over {} segment boundaries",
                d.migrations, d.epochs
            );
        }
        for w in &d.workers {
            let (c, i) = (w.compute.as_secs_f64(), w.idle.as_secs_f64());
            // Interior shares are those of the initial placement (migrations change them).
            let interior = match d.interior.get(w.worker as usize) {
                Some(share) if d.epochs == 0 => {
                    format!(
                        " ({:.0} % of their load without a remote neighbour)",
                        100.0 * share
                    )
                }
                _ => String::new(),
            };
            let thread = w.network_thread.map_or(String::new(), |t| {
                format!(" (network thread's CPU {:.3} s)", t.as_secs_f64())
            });
            let off = w.off_cpu.map_or(String::new(), |t| {
                format!(" ({:.3} s of it off the CPU)", t.as_secs_f64())
            });
            println!(
                "  worker {}: {} blocks{interior} on {} thread(s), compute {c:.3} s{off}, waiting {i:.3} s, network {:.3} s{thread}",
                w.worker,
                w.actors,
                w.threads,
                w.network.as_secs_f64()
            );
        }
    }
    if let Some(r) = &s.last_stats {
        println!(
            "final: kinetic energy {:.6e} J, potential {:.6e} J, {} contacts, {} wall contacts, max overlap {:.3} % of radius",
            r.kinetic(),
            r.totals.potential,
            r.totals.contacts,
            r.totals.wall_contacts,
            100.0 * r.totals.max_overlap_ratio
        );
    }
    let c = &s.checkpoints;
    if let Some(step) = c.resumed_from {
        println!("resumed from the checkpoint of step {step}");
    }
    if let (Some(step), Some(path)) = (c.last_step, &c.path) {
        let kept = if c.kept {
            "; kept: --resume --set time.steps=N continues this run to step N"
        } else {
            ""
        };
        println!(
            "checkpoints: {} written in {:.3} s, the last at step {step} ({:.1} MB, {}){kept}",
            c.written,
            c.writing.as_secs_f64(),
            c.bytes as f64 / 1e6,
            path.display()
        );
    }
    if let Some(failed) = &c.failed {
        println!("checkpoint failed {failed} (the previous one stays in place)");
    }
    if let Some(dir) = &s.output_dir {
        println!("output in {}", dir.display());
    }
}

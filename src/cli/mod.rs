//! The command-line interface: glue between arguments and the library, nothing more.
//!
//! Raw flags are parsed by clap into [`Cli`]; each subcommand lives in its own module and
//! returns `anyhow::Result`, so `main` prints one message with its causes and exits 2.

mod bench;
mod check;
mod cluster;
mod lb;
mod local_cluster;
mod machine;
mod plot;
mod recovery;
mod run;
mod scaling;
mod stability;
mod sweep;

use clap::{Parser, Subcommand};

/// grainflow: a DEM simulator of granular flows.
#[derive(Debug, Parser)]
#[command(name = "grainflow", version, about, long_about = None)]
pub struct Cli {
    /// Log level (error, warn, info, debug, trace), or a filter such as
    /// `warn,grainflow_runtime=debug`.
    #[arg(long, global = true, default_value = "warn")]
    pub log_level: String,
    /// Log as JSON lines (for clusters' log collectors) instead of text.
    #[arg(long, global = true)]
    pub log_json: bool,
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Scene file and overrides shared by the commands that read a scene.
#[derive(Debug, clap::Args)]
pub struct SceneArgs {
    /// The scene file (TOML).
    pub scene: std::path::PathBuf,
    /// Override a scene key, e.g. `--set time.dt_fraction=0.1` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene: in this process, or on local worker processes with --workers N.
    Run(run::RunArgs),
    /// Coordinate a run on workers that join over the network.
    Coordinator(cluster::CoordinatorArgs),
    /// Join a coordinator and run its share of the blocks.
    Worker(cluster::WorkerArgs),
    /// Create the cluster's certificate authority and node credentials.
    Certs(cluster::CertsArgs),
    /// Run a scene over combinations of keys: wall time against error, and the front.
    Sweep(sweep::SweepArgs),
    /// Find the largest stable time step for each integrator and contact law.
    Stability(stability::StabilityArgs),
    /// Validate a scene and print what would be run, without running it.
    Check(check::CheckArgs),
    /// Measure the engine's speed and memory (ratios within one run).
    Bench(bench::BenchArgs),
    /// Speed-up against cores for one scene, in-process and on local workers (a table,
    /// scaling.csv and a chart), checking that every run ends in the same state.
    Scaling(scaling::ScalingArgs),
    /// Replay a load-balancing history offline with a strategy and a worker count.
    LbSim(lb::LbSimArgs),
    /// Draw a chart (`plot stats`: columns of a stats.csv over time; `plot lb`: load per
    /// worker over time).
    Plot(plot::PlotArgs),
}

/// Runs the parsed command line.
pub fn main(cli: Cli) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_new(&cli.log_level)
        .map_err(|e| anyhow::anyhow!("--log-level {}: {e}", cli.log_level))?;
    let logs = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    let _ = if cli.log_json {
        logs.json().try_init()
    } else {
        logs.try_init()
    };
    match cli.command {
        Command::Run(args) => run::run(args, &cli.log_level, cli.log_json),
        Command::Coordinator(args) => cluster::coordinator(args),
        Command::Worker(args) => cluster::worker(args),
        Command::Certs(args) => cluster::certs(args),
        Command::Sweep(args) => sweep::sweep(args),
        Command::Stability(args) => stability::stability(args),
        Command::Check(args) => check::check(args),
        Command::Bench(args) => bench::bench(args),
        Command::Scaling(args) => scaling::scaling(args),
        Command::LbSim(args) => lb::lb_sim(args),
        Command::Plot(args) => plot::plot(args),
    }
}

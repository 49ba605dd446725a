//! The command-line interface: glue between arguments and the library, nothing more.
//!
//! Raw flags are parsed by clap into [`Cli`]; each subcommand lives in its own module and
//! returns `anyhow::Result`, so `main` prints one message with its causes and exits 2.

mod bench;
mod check;
mod run;

use clap::{Parser, Subcommand};

/// grainflow: a DEM simulator of granular flows.
#[derive(Debug, Parser)]
#[command(name = "grainflow", version, about, long_about = None)]
pub struct Cli {
    /// Log level (error, warn, info, debug, trace).
    #[arg(long, global = true, default_value = "warn")]
    pub log_level: String,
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
    /// Run a scene in this process.
    Run(run::RunArgs),
    /// Validate a scene and print what would be run, without running it.
    Check(check::CheckArgs),
    /// Measure the engine's speed and memory (ratios within one run).
    Bench(bench::BenchArgs),
}

/// Runs the parsed command line.
pub fn main(cli: Cli) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_new(&cli.log_level)
        .map_err(|e| anyhow::anyhow!("--log-level {}: {e}", cli.log_level))?;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
    match cli.command {
        Command::Run(args) => run::run(args),
        Command::Check(args) => check::check(args),
        Command::Bench(args) => bench::bench(args),
    }
}

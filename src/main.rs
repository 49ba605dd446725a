//! The `grainflow` command-line program.
#![warn(missing_docs)]

mod cli;

use clap::Parser;

fn main() {
    let cli = cli::Cli::parse();
    if let Err(e) = cli::main(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

//! The `grainflow` command-line program.
#![warn(missing_docs)]

mod cli;

use clap::Parser;

fn main() {
    // A closed standard output (`grainflow check scene.toml | head -3`) ends the program
    // quietly, as it does other Unix tools, instead of panicking in the next `println!`
    // (Rust ignores SIGPIPE by default).
    // SAFETY: restoring a signal's default disposition at start-up, before any thread.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = cli::Cli::parse();
    if let Err(e) = cli::main(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

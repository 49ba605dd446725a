//! Loads scene files and prints a summary or the error, as the CLI will:
//! `cargo run --example check_scene -- examples/pour.toml [--set key=value]...`.

use std::path::Path;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut files = Vec::new();
    let mut sets = Vec::new();
    while let Some(a) = args.next() {
        if a == "--set" {
            sets.extend(args.next());
        } else {
            files.push(a);
        }
    }
    let mut failed = false;
    for f in &files {
        match grainflow::scene::load(Path::new(f), &sets) {
            Ok(s) => println!(
                "{f}: {} particles, {} materials, {} walls, {:?}, steps {:?}",
                s.particles.len(),
                s.materials.len(),
                s.walls.len(),
                s.model,
                s.time.steps
            ),
            Err(e) => {
                failed = true;
                println!("{e}");
            }
        }
    }
    if failed {
        std::process::exit(2);
    }
}

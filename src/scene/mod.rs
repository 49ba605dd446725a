//! Scenes: TOML files parsed, validated and turned into a [`Scene`].
//!
//! Reading a scene goes through three stages, as ripgrep's flags go from "low" to "high"
//! arguments: the TOML text becomes a raw tree that remembers lines (`raw.rs`), `--set`
//! overrides are applied to that tree (`overrides.rs`), and validation turns it into the
//! [`Scene`] the engine uses, checking every value and filling every default (`validate.rs`,
//! `settings.rs`, `sources/`). The engine never sees TOML; errors ([`SceneError`]) name the
//! file, the line, the key, the value and what would be accepted.
//!
//! The format reference below is also `examples/SCENE_FORMAT.md`.
//!
#![doc = include_str!("../../examples/SCENE_FORMAT.md")]

mod errors;
pub mod model;
mod overrides;
mod raw;
mod settings;
pub(crate) mod sources;
mod validate;

use std::path::Path;

pub use errors::{At, SceneError};
pub use model::*;
pub use settings::DEFAULT_MIN_PARTICLES_PER_BLOCK;
pub use sources::write_csv;

use raw::{Ctx, Tab};

/// Reads, overrides and validates the scene file at `path`.
///
/// `overrides` are `--set key=value` arguments (see [`parse_str`]).
pub fn load(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        file: path.display().to_string(),
        source,
    })?;
    parse_str(&text, path, overrides)
}

/// Parses and validates scene text; `source` is the file it came from, used in messages,
/// for the default output directory (`out/<stem>`) and to resolve CSV paths (relative to
/// its directory).
///
/// `overrides` are `key=value` strings applied to the document before validation, in order:
/// dotted keys (`materials.glass.friction=0`), array-of-table entries by index
/// (`walls.0.material=steel` or `walls[0].material=steel`); the value is parsed as a TOML
/// value and taken as a string when it does not parse (`contact.normal=hertz`). Setting
/// `time.dt` removes `time.dt_fraction` (and the reverse), setting `time.steps` removes
/// `time.end` (and the reverse). A path through a value that is not a table, or to an
/// array index that does not exist, is an error; a key the format does not know is
/// reported as an unknown key "from --set".
pub fn parse_str(text: &str, source: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
    let file = source.display().to_string();
    let mut root = raw::parse_document(text, &file)?;
    overrides::apply(&mut root, overrides, &file)?;
    let ctx = Ctx { file };
    let top = Tab::root(&ctx, &root)?;
    top.check_keys(validate::SECTIONS)?;

    let (domain_min, domain_max, gravity) = validate::domain(&top)?;
    let materials = validate::materials(&top)?;
    let model = validate::contact(&top, &materials)?;
    let dir = source.parent().unwrap_or_else(|| Path::new(""));
    let (walls, faces) = validate::walls(&top, &materials, dir)?;
    let time = settings::time(&top)?;
    let run = settings::run(&top)?;
    let env = sources::Env {
        domain: (domain_min, domain_max),
        walls: &walls,
        faces: &faces,
        mats: &materials,
        seed: run.seed,
        dir,
    };
    // A scene may start empty when inlets fill it.
    let particles = if top.get("particles").is_none() && top.get("inlets").is_some() {
        InitialParticles::default()
    } else {
        sources::particles(&top, &env)?
    };
    let output = settings::output(&top, source, time.steps, (domain_min, domain_max))?;
    let sinks = settings::sinks(&top, &output.regions)?;
    let taken = sources::inlet::taken_columns(&output.regions, &sinks);
    let inlets = sources::inlet::inlets(&top, &materials, (domain_min, domain_max), &taken)?;
    if let (Some(_), TimeStepSpec::Adaptive { .. }) = (inlets.first(), time.dt) {
        return Err(top.req("inlets", "")?.invalid(
            "need a fixed time step (time.dt or time.dt_fraction): a batch enters at the step its time falls in, which adaptive steps do not know in advance",
        ));
    }
    let r_max = model::max_radius(&particles, &inlets);
    let neighbour = settings::neighbour(&top, r_max)?;
    settings::check_blocks(&top, &run, (domain_min, domain_max), r_max, neighbour.skin)?;
    settings::check_adaptive_window(&top, &run, &time)?;
    let divergence = settings::divergence(&top)?;
    let touching = model::touching_material_pairs(materials.len(), &particles, &inlets, &walls);
    validate::check_cohesion(
        &top,
        &model,
        &materials,
        &touching,
        divergence.max_overlap_ratio,
    )?;

    Ok(Scene {
        source: source.to_path_buf(),
        domain_min,
        domain_max,
        gravity,
        materials,
        model,
        walls,
        sinks,
        inlets,
        particles,
        time,
        neighbour,
        output,
        run,
        divergence,
    })
}

//! Every malformed scene in `tests/bad_scenes/` must be rejected, without panicking, with a
//! message that names the file and contains the substring in its sidecar `NAME.expect`.

use std::path::{Path, PathBuf};

use grainflow::scene;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes")
}

#[test]
fn every_bad_scene_fails_with_its_expected_message() {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir())
        .expect("tests/bad_scenes exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    entries.sort();
    assert!(entries.len() >= 20, "only {} bad scenes", entries.len());
    let mut failures = Vec::new();
    for path in &entries {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("?")
            .to_string();
        let expect_path = path.with_extension("expect");
        let expect = std::fs::read_to_string(&expect_path)
            .unwrap_or_else(|_| panic!("{name} has no sidecar {}", expect_path.display()));
        let expect = expect.trim_end_matches(['\n', '\r']);
        let result = std::panic::catch_unwind(|| scene::load(path, &[]));
        match result {
            Err(_) => failures.push(format!("{name}: panicked")),
            Ok(Ok(_)) => failures.push(format!("{name}: loaded without error")),
            Ok(Err(e)) => {
                let msg = e.to_string();
                if !msg.contains(&name) {
                    failures.push(format!("{name}: message does not name the file: {msg}"));
                }
                if !msg.contains(expect) {
                    failures.push(format!("{name}: expected {expect:?} in\n    {msg}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_expect_file_has_its_scene() {
    for e in std::fs::read_dir(dir())
        .expect("tests/bad_scenes exists")
        .flatten()
    {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "expect") {
            assert!(
                p.with_extension("toml").exists(),
                "{} has no scene",
                p.display()
            );
        }
    }
}

#[test]
fn bad_override_names_the_argument() {
    let good = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/block_settle.toml");
    for (arg, want) in [
        (
            "materials.glass.restitution=1.3",
            "materials.glass.restitution = 1.3: must be in (0, 1]",
        ),
        (
            "time.stpes=10",
            "unknown key time.stpes; did you mean time.steps?",
        ),
        (
            "walls.2.material=glass",
            "--set walls.2.material=glass: walls has 1 entry, so index 2 does not exist",
        ),
        ("run", "--set run: expected key=value"),
    ] {
        let e = scene::load(&good, &[arg.to_string()])
            .expect_err(arg)
            .to_string();
        assert!(e.contains("block_settle.toml"), "{e}");
        assert!(e.contains(want), "--set {arg}: {e}");
    }
}

#[test]
fn missing_scene_file_is_a_read_error() {
    let e =
        scene::load(Path::new("tests/bad_scenes/does_not_exist.toml"), &[]).expect_err("missing");
    let msg = e.to_string();
    assert!(
        msg.contains("does_not_exist.toml: cannot read the scene file"),
        "{msg}"
    );
}

//! The scene decoder never panics: not on arbitrary text, not on arbitrary mutations of a
//! valid scene, not on arbitrary `--set` arguments. Every outcome is `Ok` or a `SceneError`
//! with a non-empty message naming the file.

use std::path::Path;

use grainflow::scene;
use proptest::prelude::*;

const VALID: &str = r#"[domain]
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.02]
gravity = [0.0, 0.0, -9.81]

[materials.glass]
density = 2500.0
restitution = 0.9
friction = 0.5
[materials.steel]
density = 7800.0
young = 2e11

[contact]
normal = "hertz"
tangential = "auto"

[[walls]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.02]
material = "steel"

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"
velocity = [0.0, 0.0, 0.1]

[[particles]]
type = "lattice"
material = "glass"
radius = 0.0005
min = [0.0, 0.0, 0.0]
count = [3, 3, 3]
jitter = 0.5
spacing = 0.0012

[[particles]]
type = "random_box"
material = "glass"
radius = { distribution = "uniform", min = 0.0003, max = 0.0005 }
min = [0.0, 0.0, 0.005]
max = [0.01, 0.01, 0.02]
count = 20

[[particles]]
type = "random_cylinder"
material = "steel"
radius = { distribution = "discrete", values = [0.0004, 0.0005], weights = [1, 2] }
base = [0.005, 0.005, 0.01]
axis = "z"
radius_cyl = 0.004
height = 0.008
count = 10

[time]
dt_fraction = 0.2
steps = 100

[neighbour]
skin = 0.0002

[output]
vtk_every = 10

[run]
blocks = [2, 2, 4]
seed = 3

[divergence]
max_overlap_ratio = 0.2
"#;

fn check(text: &str, sets: &[String]) {
    match scene::parse_str(text, Path::new("fuzz.toml"), sets) {
        Ok(s) => assert!(!s.particles.is_empty()),
        Err(e) => {
            let m = e.to_string();
            assert!(m.starts_with("fuzz.toml"), "{m}");
        }
    }
}

fn boundary(s: &str, i: usize) -> usize {
    let mut i = i % (s.len() + 1);
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize, usize),
    Insert(usize, String),
    Number(usize, String),
    SwapLines(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0usize..40).prop_map(|(a, n)| Mutation::Delete(a, n)),
        (any::<usize>(), "\\PC{0,4}|[\\[\\]{}=\",.#\n]{1,3}")
            .prop_map(|(a, s)| Mutation::Insert(a, s)),
        (
            any::<usize>(),
            "-?[0-9]{1,2}(\\.[0-9]{1,3})?(e-[0-9])?|nan|inf|true|\"x\""
        )
            .prop_map(|(a, s)| Mutation::Number(a, s)),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
    ]
}

fn apply(text: &mut String, m: &Mutation) {
    match m {
        Mutation::Delete(a, n) => {
            let a = boundary(text, *a);
            let b = boundary(text, a + n);
            if b > a {
                text.replace_range(a..b, "");
            }
        }
        Mutation::Insert(a, s) => {
            let a = boundary(text, *a);
            text.insert_str(a, s);
        }
        Mutation::Number(a, s) => {
            // Replace the number that starts at or after position a.
            let a = boundary(text, *a);
            let Some(start) = text[a..].find(|c: char| c.is_ascii_digit()).map(|i| a + i) else {
                return;
            };
            let end = text[start..]
                .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                .map_or(text.len(), |i| start + i);
            text.replace_range(start..end, s);
        }
        Mutation::SwapLines(a, b) => {
            let mut lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let n = lines.len();
                lines.swap(a % n, b % n);
                *text = lines.join("\n");
            }
        }
    }
}

#[test]
fn the_base_scene_is_valid() {
    if let Err(e) = scene::parse_str(VALID, Path::new("fuzz.toml"), &[]) {
        panic!("{e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        check(&text, &[]);
    }

    #[test]
    fn toml_like_text_never_panics(text in "([a-z_\\[\\]{}=\",.0-9 \n-]{0,20}){0,12}") {
        check(&text, &[]);
    }

    #[test]
    fn mutated_scenes_never_panic(muts in prop::collection::vec(mutation(), 1..5)) {
        let mut text = VALID.to_string();
        for m in &muts {
            apply(&mut text, m);
        }
        check(&text, &[]);
    }

    #[test]
    fn arbitrary_overrides_never_panic(
        sets in prop::collection::vec(
            "(domain|materials|materials\\.glass|walls|walls\\.[0-3]|particles\\.[0-3]|time|run|output|contact|x)(\\.[a-z_]{1,12}|\\[[0-9]\\])?(\\.[a-z_]{1,8})?=\\PC{0,12}",
            0..4,
        )
    ) {
        check(VALID, &sets);
    }
}

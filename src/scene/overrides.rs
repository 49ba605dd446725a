//! `--set key=value` overrides, applied to the parsed document before validation, so an
//! overridden value is checked exactly like one written in the file (and its errors say
//! `from --set`).
//!
//! Keys are dotted paths (`materials.glass.friction`); entries of arrays of tables are
//! addressed by index, as `walls.0.material` or `walls[0].material`. The value is parsed as a
//! TOML value (`0.1`, `[2,2,2]`, `true`, `{ distribution = "uniform", min = 1e-3, max = 2e-3 }`)
//! and taken as a string when it does not parse, so `contact.normal=hertz` works.
//!
//! Setting one of two mutually exclusive keys removes the other (`time.dt` replaces
//! `time.dt_fraction`, `time.steps` replaces `time.end` and vice versa): an override changes
//! the choice rather than creating a conflict with the file.

use toml_edit::{Key, Value};

use super::errors::{At, SceneError};
use super::raw::{short, LineIndex, Node, Val};

/// Pairs of keys of which a scene gives at most one.
const EXCLUSIVE: &[(&str, &str, &str)] = &[
    ("time", "dt", "dt_fraction"),
    ("time", "steps", "end"),
    ("", "velocity", "rotate"),
];

/// Applies every override in order.
pub(crate) fn apply(root: &mut Node, overrides: &[String], file: &str) -> Result<(), SceneError> {
    for arg in overrides {
        apply_one(root, arg).map_err(|reason| SceneError::Override {
            file: file.to_string(),
            arg: arg.clone(),
            reason,
        })?;
    }
    Ok(())
}

fn apply_one(root: &mut Node, arg: &str) -> Result<(), String> {
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| "expected key=value, e.g. time.dt_fraction=0.1".to_string())?;
    let key = key.trim();
    if key.is_empty() {
        return Err("empty key: expected key=value, e.g. time.dt_fraction=0.1".into());
    }
    let dotted = key.replace('[', ".").replace(']', "");
    let segs: Vec<String> = Key::parse(&dotted)
        .map_err(|_| {
            format!("{key} is not a valid key path (expected e.g. materials.glass.friction)")
        })?
        .iter()
        .map(|k| k.get().to_string())
        .collect();
    if segs.is_empty() {
        return Err("empty key".into());
    }
    let node = value_node(value.trim());
    set(root, &segs, node, "")
}

/// A TOML value, or a string when the text is not one.
fn value_node(text: &str) -> Node {
    match text.parse::<Value>() {
        Ok(v) => {
            let mut n = Node::from_value(&v, At::Override, text, &LineIndex::new(text));
            n.repr = short(text);
            n
        }
        Err(_) => Node {
            val: Val::Str(text.to_string()),
            at: At::Override,
            repr: format!("\"{}\"", short(text)),
        },
    }
}

fn set(node: &mut Node, segs: &[String], value: Node, done: &str) -> Result<(), String> {
    let (head, rest) = match segs.split_first() {
        Some(x) => x,
        None => return Err("empty key".into()),
    };
    let path = if done.is_empty() {
        head.clone()
    } else {
        format!("{done}.{head}")
    };
    let kind = node.kind();
    match &mut node.val {
        Val::Table(entries) => {
            let pos = entries.iter().position(|(k, _)| k == head);
            if rest.is_empty() {
                if let Some((_, a, b)) = EXCLUSIVE.iter().find(|(sec, a, b)| {
                    (sec.is_empty() || done == *sec) && (head == a || head == b)
                }) {
                    let other = if head == a { b } else { a };
                    // `dt = "adaptive"` takes `dt_fraction` as its safety fraction.
                    let adaptive = |v: &Node| matches!(&v.val, Val::Str(s) if s == "adaptive");
                    let keeps = *other == "dt_fraction" && adaptive(&value)
                        || *other == "dt" && entries.iter().any(|(k, v)| k == "dt" && adaptive(v));
                    if !keeps {
                        entries.retain(|(k, _)| k != other);
                    }
                }
                let pos = entries.iter().position(|(k, _)| k == head);
                match pos {
                    Some(i) => entries[i].1 = value,
                    None => entries.push((head.clone(), value)),
                }
                return Ok(());
            }
            let i = match pos {
                Some(i) => i,
                None => {
                    entries.push((head.clone(), Node::table(At::Override)));
                    entries.len() - 1
                }
            };
            set(&mut entries[i].1, rest, value, &path)
        }
        Val::Array(items) => {
            let len = items.len();
            let idx: usize = head.parse().map_err(|_| {
                format!("{done} is an array: address its entries by index, e.g. {done}.0")
            })?;
            let all_tables = items.iter().all(|n| matches!(n.val, Val::Table(_)));
            if idx < len {
                if rest.is_empty() {
                    items[idx] = value;
                    return Ok(());
                }
                return set(&mut items[idx], rest, value, &path);
            }
            if idx == len && (rest.is_empty() || all_tables) {
                if rest.is_empty() {
                    items.push(value);
                    return Ok(());
                }
                items.push(Node::table(At::Override));
                return set(&mut items[idx], rest, value, &path);
            }
            let valid = match len {
                0 => "it is empty".to_string(),
                1 => "the only index is 0".to_string(),
                n => format!("indices are 0..={}", n - 1),
            };
            let entries = if len == 1 { "entry" } else { "entries" };
            Err(format!(
                "{done} has {len} {entries}, so index {idx} does not exist ({valid}; {len} appends a new entry)"
            ))
        }
        _ => Err(format!(
            "{done} is {kind}, not a table: {path} cannot exist"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(text: &str) -> Node {
        super::super::raw::parse_document(text, "t.toml").expect("valid toml")
    }

    fn lookup<'a>(n: &'a Node, path: &[&str]) -> Option<&'a Node> {
        let mut cur = n;
        for p in path {
            cur = match &cur.val {
                Val::Table(e) => &e.iter().find(|(k, _)| k == p)?.1,
                Val::Array(a) => a.get(p.parse::<usize>().ok()?)?,
                _ => return None,
            };
        }
        Some(cur)
    }

    #[test]
    fn values_parse_as_toml_or_fall_back_to_strings() {
        let mut d = doc("[contact]\nnormal = \"hooke\"\n[[walls]]\ntype = \"plane\"\n");
        let sets = [
            "contact.normal=hertz",
            "run.blocks=[2,2,2]",
            "walls[0].material=steel",
            "time.dt=1e-5",
        ]
        .map(String::from);
        apply(&mut d, &sets, "t.toml").expect("applies");
        assert!(
            matches!(&lookup(&d, &["contact", "normal"]).map(|n| &n.val), Some(Val::Str(s)) if s == "hertz")
        );
        assert!(
            matches!(lookup(&d, &["run", "blocks"]).map(|n| &n.val), Some(Val::Array(a)) if a.len() == 3)
        );
        assert!(
            matches!(&lookup(&d, &["walls", "0", "material"]).map(|n| &n.val), Some(Val::Str(s)) if s == "steel")
        );
        assert!(matches!(
            lookup(&d, &["time", "dt"]).map(|n| &n.val),
            Some(Val::Float(_))
        ));
    }

    #[test]
    fn exclusive_keys_replace_each_other() {
        let mut d = doc("[time]\ndt_fraction = 0.2\nsteps = 10\n");
        apply(
            &mut d,
            &["time.dt=1e-6".into(), "time.end=0.1".into()],
            "t.toml",
        )
        .expect("applies");
        assert!(lookup(&d, &["time", "dt_fraction"]).is_none());
        assert!(lookup(&d, &["time", "steps"]).is_none());
    }

    #[test]
    fn impossible_paths_fail() {
        let mut d = doc("[time]\ndt = 1e-6\n[[walls]]\ntype = \"plane\"\n");
        for bad in [
            "time.dt.x=1",
            "walls.5.material=a",
            "walls.x=1",
            "noequals",
            "=3",
        ] {
            let e = apply(&mut d, &[bad.to_string()], "t.toml").expect_err(bad);
            assert!(e.to_string().contains(bad), "{e}");
        }
    }
}

//! The scene file as read: TOML turned into a small tree of [`Node`]s that remembers where
//! each value came from (a line of the file, or `--set`) and how it was written, plus typed
//! readers ([`Tab`], [`Field`]) whose errors name the file, line, key path and value.
//!
//! This is the "low args" half of the ripgrep split: nothing here knows what a scene means;
//! [`super::validate`] and [`super::sources`] turn this tree into a [`super::Scene`].

use glam::DVec3;
use toml_edit::{ImDocument, Item, Value};

use super::errors::{closest, At, SceneError};

/// A TOML value with its origin.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    /// The value.
    pub(crate) val: Val,
    /// Where it was written.
    pub(crate) at: At,
    /// How it was written (collapsed to one line, shortened), for messages.
    pub(crate) repr: String,
}

/// The value of a [`Node`].
#[derive(Debug, Clone)]
pub(crate) enum Val {
    /// A table (standard, inline or an element of an array of tables), in file order.
    Table(Vec<(String, Node)>),
    /// An array (inline or of tables).
    Array(Vec<Node>),
    /// A string.
    Str(String),
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A date-time (never valid in a scene, kept to report it).
    Datetime,
}

impl Node {
    /// An empty table from `at`.
    pub(crate) fn table(at: At) -> Node {
        Node {
            val: Val::Table(Vec::new()),
            at,
            repr: "{…}".into(),
        }
    }

    /// "a string", "an integer"… for type errors.
    pub(crate) fn kind(&self) -> &'static str {
        match self.val {
            Val::Table(_) => "a table",
            Val::Array(_) => "an array",
            Val::Str(_) => "a string",
            Val::Int(_) => "an integer",
            Val::Float(_) => "a float",
            Val::Bool(_) => "a boolean",
            Val::Datetime => "a date-time",
        }
    }

    /// Converts a parsed TOML value (e.g. from `--set`) whose text is `repr`.
    pub(crate) fn from_value(v: &Value, at: At, raw: &str, lines: &LineIndex) -> Node {
        let here = match (&at, v.span()) {
            (At::Override, _) => At::Override,
            (_, Some(s)) => lines.at(s.start),
            (a, None) => a.clone(),
        };
        let repr = v
            .span()
            .and_then(|s| raw.get(s))
            .map(short)
            .unwrap_or_else(|| short(raw));
        let val = match v {
            Value::String(s) => Val::Str(s.value().clone()),
            Value::Integer(i) => Val::Int(*i.value()),
            Value::Float(f) => Val::Float(*f.value()),
            Value::Boolean(b) => Val::Bool(*b.value()),
            Value::Datetime(_) => Val::Datetime,
            Value::Array(a) => Val::Array(
                a.iter()
                    .map(|e| Node::from_value(e, here.clone(), raw, lines))
                    .collect(),
            ),
            Value::InlineTable(t) => Val::Table(
                t.iter()
                    .map(|(k, e)| (k.to_string(), Node::from_value(e, here.clone(), raw, lines)))
                    .collect(),
            ),
        };
        Node {
            val,
            at: here,
            repr,
        }
    }

    fn from_item(item: &Item, key_at: At, raw: &str, lines: &LineIndex) -> Option<Node> {
        match item {
            Item::None => None,
            Item::Value(v) => Some(Node::from_value(v, key_at, raw, lines)),
            Item::Table(t) => {
                let at = t.span().map(|s| lines.at(s.start)).unwrap_or(key_at);
                let entries = t
                    .iter()
                    .filter_map(|(k, it)| {
                        let kat = t
                            .key(k)
                            .and_then(|k| k.span())
                            .map(|s| lines.at(s.start))
                            .unwrap_or_else(|| at.clone());
                        Node::from_item(it, kat, raw, lines).map(|n| (k.to_string(), n))
                    })
                    .collect();
                Some(Node {
                    val: Val::Table(entries),
                    at,
                    repr: "{…}".into(),
                })
            }
            Item::ArrayOfTables(a) => {
                let at = a.span().map(|s| lines.at(s.start)).unwrap_or(key_at);
                let elems = a
                    .iter()
                    .filter_map(|t| {
                        Node::from_item(&Item::Table(t.clone()), at.clone(), raw, lines)
                    })
                    .collect();
                Some(Node {
                    val: Val::Array(elems),
                    at,
                    repr: "[[…]]".into(),
                })
            }
        }
    }
}

/// Collapses whitespace and shortens a value's text for a message.
pub(crate) fn short(s: &str) -> String {
    let one: String = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if one.chars().count() > 60 {
        let mut t: String = one.chars().take(57).collect();
        t.push('…');
        t
    } else {
        one
    }
}

/// Byte offset → 1-based line.
pub(crate) struct LineIndex(Vec<usize>);

impl LineIndex {
    /// Indexes the line starts of `text`.
    pub(crate) fn new(text: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex(starts)
    }
    /// The line holding byte `offset`.
    pub(crate) fn at(&self, offset: usize) -> At {
        At::Line(self.0.partition_point(|&s| s <= offset).max(1))
    }
}

/// Parses TOML text into a root table node.
pub(crate) fn parse_document(text: &str, file: &str) -> Result<Node, SceneError> {
    let lines = LineIndex::new(text);
    let doc = ImDocument::parse(text).map_err(|e| SceneError::Syntax {
        file: file.to_string(),
        at: e.span().map(|s| lines.at(s.start)).unwrap_or(At::File),
        message: first_line(e.message()),
    })?;
    let mut root =
        Node::from_item(doc.as_item(), At::File, text, &lines).unwrap_or(Node::table(At::File));
    // "missing required key domain" is about the whole file, not its first line.
    root.at = At::File;
    if matches!(&root.val, Val::Table(e) if e.is_empty()) {
        return Err(SceneError::Empty {
            file: file.to_string(),
        });
    }
    Ok(root)
}

fn first_line(m: &str) -> String {
    let t = m.trim();
    let s = t.lines().next().unwrap_or(t);
    let mut s = s.to_string();
    if let Some(c) = s.get(..1) {
        s = c.to_lowercase() + &s[1..];
    }
    s
}

/// The keys of `[time]`.
pub(crate) const TIME_KEYS: &[&str] = &[
    "dt",
    "dt_fraction",
    "steps",
    "end",
    "force",
    "integrator",
    "adapt_every",
];

/// Keys of the fixed sections, to say "`dt` belongs in [time]" when a key is misplaced.
const SECTION_KEYS: &[(&str, &[&str])] = &[
    ("domain", &["min", "max", "gravity"]),
    ("contact", &["normal", "tangential", "rolling", "cohesion"]),
    ("time", TIME_KEYS),
    ("neighbour", &["skin", "check"]),
    (
        "output",
        &[
            "dir",
            "vtk_every",
            "stats_every",
            "final_state",
            "checkpoint_every",
            "regions",
        ],
    ),
    (
        "run",
        &["blocks", "threads", "seed", "min_particles_per_block"],
    ),
    ("divergence", &["max_overlap_ratio", "energy_growth"]),
];

/// Shared reading context.
pub(crate) struct Ctx {
    /// The scene file as shown in messages.
    pub(crate) file: String,
}

/// Joins a key path.
pub(crate) fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A table being read.
#[derive(Clone)]
pub(crate) struct Tab<'a> {
    pub(crate) ctx: &'a Ctx,
    /// Key path of the table (empty for the root).
    pub(crate) path: String,
    pub(crate) node: &'a Node,
    entries: &'a [(String, Node)],
}

/// A value being read.
#[derive(Clone)]
pub(crate) struct Field<'a> {
    pub(crate) ctx: &'a Ctx,
    /// Full key path.
    pub(crate) path: String,
    pub(crate) node: &'a Node,
}

impl<'a> Tab<'a> {
    /// The root table.
    pub(crate) fn root(ctx: &'a Ctx, node: &'a Node) -> Result<Tab<'a>, SceneError> {
        Field {
            ctx,
            path: String::new(),
            node,
        }
        .table()
    }

    /// Where the table is.
    pub(crate) fn at(&self) -> At {
        self.node.at.clone()
    }

    /// Entries in file order.
    pub(crate) fn fields(&self) -> impl Iterator<Item = (&'a str, Field<'a>)> + '_ {
        self.entries.iter().map(move |(k, n)| {
            (
                k.as_str(),
                Field {
                    ctx: self.ctx,
                    path: join(&self.path, k),
                    node: n,
                },
            )
        })
    }

    /// Errors on the first key not in `allowed`, suggesting the closest allowed one.
    pub(crate) fn check_keys(&self, allowed: &[&str]) -> Result<(), SceneError> {
        for (k, n) in self.entries {
            if allowed.contains(&k.as_str()) {
                continue;
            }
            let hint = if let Some(s) = closest(k, allowed.iter().copied()) {
                format!("; did you mean {}?", join(&self.path, s))
            } else if let Some((sec, _)) = SECTION_KEYS
                .iter()
                .find(|(sec, keys)| *sec != self.path && keys.contains(&k.as_str()))
            {
                format!("; {k} belongs in [{sec}]")
            } else {
                format!("; allowed here: {}", allowed.join(", "))
            };
            return Err(SceneError::UnknownKey {
                file: self.ctx.file.clone(),
                at: n.at.clone(),
                key: join(&self.path, k),
                hint,
            });
        }
        Ok(())
    }

    /// The value of `key`, if present.
    pub(crate) fn get(&self, key: &str) -> Option<Field<'a>> {
        self.entries
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, n)| Field {
                ctx: self.ctx,
                path: join(&self.path, key),
                node: n,
            })
    }

    /// The value of `key`, or a "missing required key" error (with `hint`, e.g. `: density
    /// in kg/m³`).
    pub(crate) fn req(&self, key: &str, hint: &str) -> Result<Field<'a>, SceneError> {
        self.get(key).ok_or_else(|| self.missing(key, hint))
    }

    /// A "missing required key" error.
    pub(crate) fn missing(&self, key: &str, hint: &str) -> SceneError {
        SceneError::Missing {
            file: self.ctx.file.clone(),
            at: self.at(),
            key: join(&self.path, key),
            hint: hint.to_string(),
        }
    }

    /// A rule error about this table.
    pub(crate) fn rule(&self, reason: impl Into<String>) -> SceneError {
        SceneError::Rule {
            file: self.ctx.file.clone(),
            at: self.at(),
            key: if self.path.is_empty() {
                "scene".into()
            } else {
                self.path.clone()
            },
            reason: reason.into(),
        }
    }

    /// A number: `default` when absent (`None` = required), then checked by `ok` whose
    /// rule text (e.g. `must be > 0`) is shown when it fails.
    pub(crate) fn num(
        &self,
        key: &str,
        default: Option<f64>,
        ok: impl Fn(f64) -> bool,
        rule: &str,
    ) -> Result<f64, SceneError> {
        match self.get(key) {
            Some(f) => f.f64_where(ok, rule),
            None => default.ok_or_else(|| self.missing(key, "")),
        }
    }

    /// A boolean with a default.
    pub(crate) fn bool_or(&self, key: &str, default: bool) -> Result<bool, SceneError> {
        self.get(key).map_or(Ok(default), |f| f.bool())
    }
}

impl<'a> Field<'a> {
    /// Where the value is.
    pub(crate) fn at(&self) -> At {
        self.node.at.clone()
    }

    /// An "invalid value" error.
    pub(crate) fn invalid(&self, reason: impl Into<String>) -> SceneError {
        SceneError::Invalid {
            file: self.ctx.file.clone(),
            at: self.at(),
            key: self.path.clone(),
            value: self.node.repr.clone(),
            reason: reason.into(),
        }
    }

    /// A type error.
    pub(crate) fn expected(&self, what: &str) -> SceneError {
        self.invalid(format!("expected {what}, found {}", self.node.kind()))
    }

    /// A table.
    pub(crate) fn table(&self) -> Result<Tab<'a>, SceneError> {
        match &self.node.val {
            Val::Table(entries) => Ok(Tab {
                ctx: self.ctx,
                path: self.path.clone(),
                node: self.node,
                entries,
            }),
            _ => Err(self.expected("a table")),
        }
    }

    /// Whether the value is a table.
    pub(crate) fn is_table(&self) -> bool {
        matches!(self.node.val, Val::Table(_))
    }

    /// The elements of an array, with paths `key[i]`.
    pub(crate) fn array(&self) -> Result<Vec<Field<'a>>, SceneError> {
        match &self.node.val {
            Val::Array(items) => Ok(items
                .iter()
                .enumerate()
                .map(|(i, n)| Field {
                    ctx: self.ctx,
                    path: format!("{}[{i}]", self.path),
                    node: n,
                })
                .collect()),
            _ => Err(self.expected("an array")),
        }
    }

    /// A finite number (integers are accepted).
    pub(crate) fn f64(&self) -> Result<f64, SceneError> {
        let v = match self.node.val {
            Val::Float(f) => f,
            Val::Int(i) => i as f64,
            _ => return Err(self.expected("a number")),
        };
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid("must be a finite number"))
        }
    }

    /// A number checked by `ok`; `rule` says what is allowed.
    pub(crate) fn f64_where(
        &self,
        ok: impl Fn(f64) -> bool,
        rule: &str,
    ) -> Result<f64, SceneError> {
        let v = self.f64()?;
        if ok(v) {
            Ok(v)
        } else {
            Err(self.invalid(rule))
        }
    }

    /// A non-negative integer (a float with an exact integer value is accepted: `1e6`).
    pub(crate) fn u64(&self) -> Result<u64, SceneError> {
        match self.node.val {
            Val::Int(i) if i >= 0 => Ok(i as u64),
            Val::Float(f) if f >= 0.0 && f.fract() == 0.0 && f < 9.0e15 => Ok(f as u64),
            Val::Int(_) | Val::Float(_) => Err(self.invalid("must be a whole number ≥ 0")),
            _ => Err(self.expected("an integer")),
        }
    }

    /// A boolean.
    pub(crate) fn bool(&self) -> Result<bool, SceneError> {
        match self.node.val {
            Val::Bool(b) => Ok(b),
            _ => Err(self.expected("true or false")),
        }
    }

    /// A string.
    pub(crate) fn str(&self) -> Result<&'a str, SceneError> {
        match &self.node.val {
            Val::Str(s) => Ok(s),
            _ => Err(self.expected("a string")),
        }
    }

    /// One of `allowed` (strings); the error lists them and suggests the closest.
    pub(crate) fn choice(&self, allowed: &[&str]) -> Result<&'a str, SceneError> {
        let s = self.str()?;
        if allowed.contains(&s) {
            return Ok(s);
        }
        let list = allowed
            .iter()
            .map(|a| format!("\"{a}\""))
            .collect::<Vec<_>>()
            .join(", ");
        let hint = closest(s, allowed.iter().copied())
            .map(|c| format!(" (did you mean \"{c}\"?)"))
            .unwrap_or_default();
        Err(self.invalid(format!("unknown name; allowed: {list}{hint}")))
    }

    /// Three numbers `[x, y, z]`.
    pub(crate) fn vec3(&self) -> Result<DVec3, SceneError> {
        match &self.node.val {
            Val::Array(items) if items.len() == 3 => {}
            Val::Array(items) => {
                return Err(self.invalid(format!(
                    "expected 3 numbers [x, y, z], found {}",
                    items.len()
                )))
            }
            _ => return Err(self.expected("an array of 3 numbers [x, y, z]")),
        }
        let mut out = [0.0; 3];
        for (o, f) in out.iter_mut().zip(self.array()?) {
            *o = match f.node.val {
                Val::Int(_) | Val::Float(_) => f.f64()?,
                _ => return Err(self.expected_elems("numbers", &f)),
            };
        }
        Ok(DVec3::from_array(out))
    }

    /// Three non-negative integers `[nx, ny, nz]`.
    pub(crate) fn u64x3(&self) -> Result<[u64; 3], SceneError> {
        let items = self.array()?;
        if items.len() != 3 {
            return Err(self.invalid(format!(
                "expected 3 integers [nx, ny, nz], found {}",
                items.len()
            )));
        }
        let mut out = [0; 3];
        for (o, f) in out.iter_mut().zip(items) {
            *o = f.u64()?;
        }
        Ok(out)
    }

    fn expected_elems(&self, what: &str, bad: &Field<'_>) -> SceneError {
        self.invalid(format!(
            "expected an array of {what}, found {} at {}",
            bad.node.kind(),
            bad.path
        ))
    }
}

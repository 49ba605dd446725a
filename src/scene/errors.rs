//! Scene errors: every message names the scene file, where in it (a line, or `--set`), the
//! key path, the offending value and what would be accepted, in lower case, e.g.
//! `examples/drum.toml: line 12: materials.glass.restitution = 1.3: must be in (0, 1]`.
//!
//! Unknown keys come with a "did you mean" suggestion, because typos are the most common
//! mistake in hand-written scenes and a silently ignored typo is worse than an error.

use std::fmt;

/// Where in the scene a problem was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum At {
    /// A 1-based line of the scene file.
    Line(usize),
    /// A value given on the command line with `--set`.
    Override,
    /// Nowhere more precise than the file (e.g. a table that is only implied).
    File,
}

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            At::Line(n) => write!(f, ": line {n}"),
            At::Override => write!(f, ": from --set"),
            At::File => Ok(()),
        }
    }
}

/// Everything that can be wrong with a scene, from an unreadable file to overlapping
/// particles. The `Display` form is the message for the user.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("{file}: cannot read the scene file: {}", io_reason(.source))]
    Read {
        /// The scene file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The scene file holds nothing but whitespace and comments.
    #[error(
        "{file}: the scene file is empty: a scene needs at least [domain], [materials.NAME], \
         [[particles]] and [time]"
    )]
    Empty {
        /// The scene file.
        file: String,
    },
    /// The file is not valid TOML.
    #[error("{file}{at}: not valid toml: {message}")]
    Syntax {
        /// The scene file.
        file: String,
        /// Where the parser stopped.
        at: At,
        /// The parser's explanation.
        message: String,
    },
    /// A key the scene format does not know (probably a typo).
    #[error("{file}{at}: unknown key {key}{hint}")]
    UnknownKey {
        /// The scene file.
        file: String,
        /// Where the key is.
        at: At,
        /// Full key path, e.g. `materials.glass.restitutoin`.
        key: String,
        /// A suggestion and/or the allowed keys, starting with `; ` (or empty).
        hint: String,
    },
    /// A required key is absent.
    #[error("{file}{at}: missing required key {key}{hint}")]
    Missing {
        /// The scene file.
        file: String,
        /// The table that should hold it.
        at: At,
        /// Full key path.
        key: String,
        /// What it means or how to give it, starting with `: ` (or empty).
        hint: String,
    },
    /// A value of the wrong type or out of its allowed range.
    #[error("{file}{at}: {key} = {value}: {reason}")]
    Invalid {
        /// The scene file.
        file: String,
        /// Where the value is.
        at: At,
        /// Full key path.
        key: String,
        /// The value as written.
        value: String,
        /// What is wrong and what would be accepted.
        reason: String,
    },
    /// A rule involving several keys or several particles is broken (conflicting keys,
    /// overlapping particles, a random fill that does not fit…).
    #[error("{file}{at}: {key}: {reason}")]
    Rule {
        /// The scene file.
        file: String,
        /// Where the rule applies.
        at: At,
        /// The key path or section concerned.
        key: String,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A `--set key=value` argument that cannot be applied.
    #[error("{file}: --set {arg}: {reason}")]
    Override {
        /// The scene file.
        file: String,
        /// The argument as given.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// A problem in a CSV particle file.
    #[error("{file}: {key}: {csv}{line}: {reason}")]
    Csv {
        /// The scene file.
        file: String,
        /// The particle source (`particles[2]`).
        key: String,
        /// The CSV file as resolved.
        csv: String,
        /// Where in the CSV file (formatted as `: line N`).
        line: At,
        /// What is wrong.
        reason: String,
    },
}

/// An I/O error in lower case ("no such file or directory").
pub(crate) fn io_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    let s = s.split(" (os error").next().unwrap_or(&s).to_string();
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_lowercase().chain(c).collect(),
        None => s,
    }
}

/// Picks the known name closest to `unknown`, if it is close enough to be a plausible typo.
pub(crate) fn closest<'a>(
    unknown: &str,
    known: impl IntoIterator<Item = &'a str>,
) -> Option<&'a str> {
    let lower = unknown.to_ascii_lowercase();
    let mut best: Option<(usize, &str)> = None;
    for k in known {
        let d = strsim::damerau_levenshtein(&lower, k);
        // One edit per three characters: "dtt" → "dt", but never "w" → "x".
        let limit = k.chars().count().max(lower.chars().count()) / 3;
        let prefix =
            k.len() >= 3 && lower.len() >= 3 && (k.starts_with(&lower) || lower.starts_with(k));
        if (d <= limit || prefix) && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, k));
        }
    }
    best.map(|(_, k)| k)
}

/// Formats a length in SI with a convenient unit (`0.8 mm`, `1.25 m`, `40 µm`).
pub(crate) fn fmt_len(m: f64) -> String {
    let a = m.abs();
    let (v, unit) = if a >= 1.0 || a == 0.0 {
        (m, "m")
    } else if a >= 1e-4 {
        (m * 1e3, "mm")
    } else {
        (m * 1e6, "µm")
    };
    format!("{} {unit}", fmt_num(v))
}

/// Formats a number with at most 4 significant digits, without trailing zeros.
pub(crate) fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        let s = format!("{v:.3e}");
        return match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        };
    }
    let digits = if v == 0.0 {
        0
    } else {
        (3 - v.abs().log10().floor() as i32).clamp(0, 9) as usize
    };
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_catch_typos_but_not_noise() {
        let known = ["restitution", "friction", "density", "kn", "kt"];
        assert_eq!(closest("restitutoin", known), Some("restitution"));
        assert_eq!(closest("densty", known), Some("density"));
        assert_eq!(closest("Friction", known), Some("friction"));
        assert_eq!(closest("colour", known), None);
        assert_eq!(closest("w", ["x", "y", "z"]), None);
        assert_eq!(closest("dtt", ["dt", "end"]), Some("dt"));
    }

    #[test]
    fn lengths_are_readable() {
        assert_eq!(fmt_len(0.0008), "0.8 mm");
        assert_eq!(fmt_len(0.0012), "1.2 mm");
        assert_eq!(fmt_len(1.25), "1.25 m");
        assert_eq!(fmt_len(4e-5), "40 µm");
        assert_eq!(fmt_len(0.0002), "0.2 mm");
        assert_eq!(fmt_num(2000.0), "2000");
        assert_eq!(fmt_num(0.0005), "0.0005");
        assert_eq!(fmt_num(2.5e-5), "2.5e-5");
        assert_eq!(fmt_num(1e7), "1e7");
    }
}

//! What a sweep varies: `--vary KEY=v1,v2,…` options and the combinations they make.

/// One varied scene key and its values (each a TOML value, as `--set` takes it).
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// Dotted scene key, e.g. `time.dt_fraction`.
    pub key: String,
    /// Values, in the order given.
    pub values: Vec<String>,
}

/// Why a `--vary` option cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VaryError {
    /// No `=` between key and values.
    #[error("--vary {0}: expected KEY=v1,v2,… (e.g. time.dt_fraction=0.4,0.2,0.1)")]
    NoEquals(String),
    /// Empty key or no value.
    #[error("--vary {0}: the key and at least one value must be given")]
    Empty(String),
    /// Brackets or quotes do not balance.
    #[error("--vary {0}: unbalanced brackets or quotes")]
    Unbalanced(String),
    /// The same key twice.
    #[error("--vary {0} is given twice")]
    Duplicate(String),
}

/// Parses `KEY=v1,v2,…`. Commas inside brackets, braces or quotes belong to the value
/// (`run.blocks=[1,1,1],[2,2,4]` has two values).
pub fn parse_vary(text: &str) -> Result<Vary, VaryError> {
    let Some((key, rest)) = text.split_once('=') else {
        return Err(VaryError::NoEquals(text.into()));
    };
    let key = key.trim();
    let mut values = Vec::new();
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    let mut current = String::new();
    for c in rest.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                values.push(std::mem::take(&mut current).trim().to_string());
                continue;
            }
            _ => {}
        }
        if depth < 0 {
            return Err(VaryError::Unbalanced(text.into()));
        }
        current.push(c);
    }
    if depth != 0 || quote.is_some() {
        return Err(VaryError::Unbalanced(text.into()));
    }
    values.push(current.trim().to_string());
    if key.is_empty() || values.iter().any(String::is_empty) {
        return Err(VaryError::Empty(text.into()));
    }
    Ok(Vary {
        key: key.into(),
        values,
    })
}

/// Checks that no key is varied twice.
pub fn check_distinct(vary: &[Vary]) -> Result<(), VaryError> {
    for (k, v) in vary.iter().enumerate() {
        if vary[..k].iter().any(|w| w.key == v.key) {
            return Err(VaryError::Duplicate(v.key.clone()));
        }
    }
    Ok(())
}

/// Every combination of the varied values, the first key varying slowest; each is a list
/// of `(key, value)`.
pub fn combinations(vary: &[Vary]) -> Vec<Vec<(String, String)>> {
    let mut out: Vec<Vec<(String, String)>> = vec![Vec::new()];
    for v in vary {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                v.values.iter().map(move |value| {
                    let mut c = prefix.clone();
                    c.push((v.key.clone(), value.clone()));
                    c
                })
            })
            .collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_split_at_top_level_commas_only() {
        let v = parse_vary("run.blocks=[1,1,1],[2,2,4]").unwrap();
        assert_eq!(v.key, "run.blocks");
        assert_eq!(v.values, vec!["[1,1,1]", "[2,2,4]"]);
        let v = parse_vary("contact.normal=\"hooke\",'hertz'").unwrap();
        assert_eq!(v.values, vec!["\"hooke\"", "'hertz'"]);
        let v = parse_vary("time.dt_fraction = 0.4, 0.2,0.1").unwrap();
        assert_eq!(v.values, vec!["0.4", "0.2", "0.1"]);
    }

    #[test]
    fn malformed_options_are_refused() {
        assert!(matches!(parse_vary("time.dt"), Err(VaryError::NoEquals(_))));
        assert!(matches!(parse_vary("=1,2"), Err(VaryError::Empty(_))));
        assert!(matches!(parse_vary("a=1,,2"), Err(VaryError::Empty(_))));
        assert!(matches!(
            parse_vary("a=[1,2"),
            Err(VaryError::Unbalanced(_))
        ));
        assert!(matches!(parse_vary("a=1]"), Err(VaryError::Unbalanced(_))));
        let twice = [parse_vary("a=1").unwrap(), parse_vary("a=2").unwrap()];
        assert!(matches!(
            check_distinct(&twice),
            Err(VaryError::Duplicate(_))
        ));
    }

    #[test]
    fn combinations_are_the_cartesian_product_first_key_slowest() {
        let v = [parse_vary("a=1,2").unwrap(), parse_vary("b=x,y,z").unwrap()];
        let c = combinations(&v);
        assert_eq!(c.len(), 6);
        assert_eq!(
            c[0],
            vec![("a".into(), "1".into()), ("b".into(), "x".into())]
        );
        assert_eq!(
            c[5],
            vec![("a".into(), "2".into()), ("b".into(), "z".into())]
        );
        assert_eq!(combinations(&[]), vec![Vec::new()]);
    }
}

//! `${name}` and `${name:-default}` expansion for launch files, and the word splitting used by
//! `--replace` / `--set`: small enough to own, and owning it keeps the error messages ours.

use std::collections::BTreeMap;

/// What can go wrong while expanding a string.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VarError {
    /// `${name}` with no value and no default.
    #[error(
        "unknown variable `{0}` (define it under [vars], give a default with `${{{0}:-...}}`, or pass --var {0}=...)"
    )]
    Unknown(String),
    /// `${` without a closing `}`.
    #[error("unclosed `${{` in `{0}`")]
    Unclosed(String),
    /// A variable name with characters other than letters, digits, `_`, `-` and `.`.
    #[error("bad variable name `{0}`")]
    BadName(String),
    /// Variables that refer to each other in a circle.
    #[error("variable `{0}` refers to itself (through {1})")]
    Cycle(String, String),
}

/// A set of variables; values may themselves contain `${...}` and are expanded when used.
#[derive(Debug, Clone, Default)]
pub struct Vars {
    values: BTreeMap<String, String>,
}

/// Whether `name` can be a variable name.
pub fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
}

impl Vars {
    /// Sets (or replaces) a variable.
    pub fn set(&mut self, name: &str, value: &str) {
        self.values.insert(name.to_string(), value.to_string());
    }

    /// The raw (unexpanded) value of a variable.
    pub fn raw(&self, name: &str) -> Option<&str> {
        self.values.get(name).map(String::as_str)
    }

    /// Every variable with its raw value, sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &str)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v.as_str()))
    }

    /// Expands every `${name}` / `${name:-default}` in `text`; `$$` is a literal `$`.
    pub fn expand(&self, text: &str) -> Result<String, VarError> {
        self.expand_inner(text, &mut Vec::new())
    }

    fn expand_inner(&self, text: &str, stack: &mut Vec<String>) -> Result<String, VarError> {
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(pos) = rest.find('$') {
            out.push_str(&rest[..pos]);
            let after = &rest[pos + 1..];
            if let Some(tail) = after.strip_prefix('$') {
                out.push('$');
                rest = tail;
            } else if let Some(body_start) = after.strip_prefix('{') {
                let end = matching_brace(body_start)
                    .ok_or_else(|| VarError::Unclosed(text.to_string()))?;
                let body = &body_start[..end];
                let (name, default) = match body.split_once(":-") {
                    Some((n, d)) => (n, Some(d)),
                    None => (body, None),
                };
                if !valid_name(name) {
                    return Err(VarError::BadName(name.to_string()));
                }
                out.push_str(&self.lookup(name, default, stack)?);
                rest = &body_start[end + 1..];
            } else {
                // A lone `$` (e.g. in a shell snippet) stays as it is.
                out.push('$');
                rest = after;
            }
        }
        out.push_str(rest);
        Ok(out)
    }

    fn lookup(
        &self,
        name: &str,
        default: Option<&str>,
        stack: &mut Vec<String>,
    ) -> Result<String, VarError> {
        if stack.iter().any(|s| s == name) {
            return Err(VarError::Cycle(name.to_string(), stack.join(" -> ")));
        }
        let raw = match (self.values.get(name), default) {
            (Some(v), _) => v.as_str(),
            (None, Some(d)) => d,
            (None, None) => return Err(VarError::Unknown(name.to_string())),
        };
        stack.push(name.to_string());
        let value = self.expand_inner(raw, stack);
        stack.pop();
        value
    }
}

/// The index of the `}` closing a `${` whose body starts at `s`, allowing nested `${...}` in
/// defaults.
fn matching_brace(s: &str) -> Option<usize> {
    let mut depth = 0usize;
    let bytes = s.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'$' if bytes.get(i + 1) == Some(&b'{') => {
                depth += 1;
                i += 1;
            }
            b'}' if depth == 0 => return Some(i),
            b'}' => depth -= 1,
            _ => {}
        }
        i += 1;
    }
    None
}

/// What can go wrong while splitting a command line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unclosed quote in `{0}`")]
pub struct SplitError(pub String);

/// Splits a command line into words: whitespace separates, `'...'` and `"..."` group, `\`
/// escapes the next character (outside single quotes). No other shell syntax.
pub fn split_words(line: &str) -> Result<Vec<String>, SplitError> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut in_word = false;
    let mut chars = line.chars();
    while let Some(c) = chars.next() {
        match c {
            '\'' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(c) => word.push(c),
                        None => return Err(SplitError(line.to_string())),
                    }
                }
            }
            '"' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => match chars.next() {
                            Some(c) => word.push(c),
                            None => return Err(SplitError(line.to_string())),
                        },
                        Some(c) => word.push(c),
                        None => return Err(SplitError(line.to_string())),
                    }
                }
            }
            '\\' => {
                in_word = true;
                if let Some(c) = chars.next() {
                    word.push(c);
                }
            }
            c if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut word));
                    in_word = false;
                }
            }
            c => {
                in_word = true;
                word.push(c);
            }
        }
    }
    if in_word {
        words.push(word);
    }
    Ok(words)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(pairs: &[(&str, &str)]) -> Vars {
        let mut v = Vars::default();
        for (k, val) in pairs {
            v.set(k, val);
        }
        v
    }

    #[test]
    fn expands_nested_defaults_and_escapes() {
        let v = vars(&[("run_dir", "/tmp/r"), ("file", "${run_dir}/run.mcap")]);
        assert_eq!(v.expand("-o ${file}").unwrap(), "-o /tmp/r/run.mcap");
        assert_eq!(v.expand("${port:-/dev/ttyS1}").unwrap(), "/dev/ttyS1");
        assert_eq!(
            v.expand("${port:-${run_dir}/pty}").unwrap(),
            "/tmp/r/pty",
            "a default may use other variables"
        );
        assert_eq!(v.expand("cost $$5 and $HOME").unwrap(), "cost $5 and $HOME");
    }

    #[test]
    fn unknown_unclosed_and_cyclic_variables_are_errors() {
        let v = vars(&[("a", "${b}"), ("b", "${a}")]);
        assert_eq!(v.expand("${nope}"), Err(VarError::Unknown("nope".into())));
        assert!(matches!(v.expand("${a"), Err(VarError::Unclosed(_))));
        assert!(matches!(v.expand("${a}"), Err(VarError::Cycle(..))));
        assert!(matches!(v.expand("${a b}"), Err(VarError::BadName(_))));
    }

    #[test]
    fn splits_words_with_quotes() {
        assert_eq!(
            split_words(r#"prog  --name "two words" 'it''s' a\ b"#).unwrap(),
            vec!["prog", "--name", "two words", "its", "a b"]
        );
        assert_eq!(split_words("  ").unwrap(), Vec::<String>::new());
        assert_eq!(split_words("''").unwrap(), vec![""]);
        assert!(split_words("say \"hi").is_err());
    }
}

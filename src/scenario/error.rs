//! Errors that name the file, the key and, where known, the line and column.

use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with an input file.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub file: PathBuf,
    /// Dotted key path, e.g. `robot.mass` or `fault[1].start`.
    pub key: Option<String>,
    /// 1-based line and column.
    pub line: Option<usize>,
    pub col: Option<usize>,
    pub message: String,
    /// An input file that does not exist (as opposed to one that is malformed):
    /// lets the regression suite skip scenarios whose optional shared data is absent.
    pub missing: Option<Box<Path>>,
}

impl ConfigError {
    pub fn new(file: impl AsRef<Path>, key: Option<&str>, message: impl Into<String>) -> Self {
        Self {
            file: file.as_ref().to_path_buf(),
            key: key.map(str::to_owned),
            line: None,
            col: None,
            message: message.into(),
            missing: None,
        }
    }

    /// Mark the error as caused by the absent file `path`.
    pub fn missing_file(mut self, path: impl Into<PathBuf>) -> Self {
        self.missing = Some(path.into().into_boxed_path());
        self
    }

    /// Carry `cause`'s missing file over to this (wrapping) error.
    pub fn caused_by(mut self, cause: &ConfigError) -> Self {
        if self.missing.is_none() {
            self.missing.clone_from(&cause.missing);
        }
        self
    }

    /// Attach the line where `key` is written in `source`, if it can be found.
    pub fn located(mut self, source: &str) -> Self {
        if self.line.is_none()
            && let Some(key) = &self.key
            && let Some(line) = locate_key(source, key)
        {
            self.line = Some(line);
        }
        self
    }

    pub fn at(mut self, line: usize, col: usize) -> Self {
        self.line = Some(line);
        self.col = Some(col);
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.col {
                write!(f, ":{c}")?;
            }
        }
        write!(f, ": ")?;
        if let Some(k) = &self.key {
            write!(f, "key `{k}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for ConfigError {}

/// A parser message without Rust and serde internals: type names such as `f64`,
/// `Option<String>` or `untagged enum BoolOrInt` become words a user knows.
pub fn plain_message(msg: &str) -> String {
    let mut m = msg.to_string();
    // "…; use Option<String>" is advice to the programmer, not to the user.
    while let Some(i) = m.find("; use Option<") {
        let end = m[i..].find('>').map_or(m.len(), |j| i + j + 1);
        m.replace_range(i..end, "");
    }
    for (from, to) in [
        (
            "cannot deserialize null into string",
            "is empty (null), expected a string",
        ),
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
        ("expected u8", "expected a whole number ≥ 0"),
        ("expected u16", "expected a whole number ≥ 0"),
        (
            "expected u32",
            "expected a whole number ≥ 0 (at most 4294967295)",
        ),
        ("expected u64", "expected a whole number ≥ 0"),
        ("expected usize", "expected a whole number ≥ 0"),
        ("expected i64", "expected a whole number"),
        ("expected i32", "expected a whole number"),
        ("expected a sequence", "expected an array"),
        ("expected a borrowed string", "expected a string"),
    ] {
        m = m.replace(from, to);
    }
    // "expected struct Foo" / "untagged enum Foo": drop the Rust type name.
    for (pat, to) in [
        ("expected struct ", "expected a table"),
        (
            "data did not match any variant of untagged enum ",
            "has a value of the wrong type",
        ),
    ] {
        while let Some(i) = m.find(pat) {
            let rest = &m[i + pat.len()..];
            let name_len = rest
                .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            m.replace_range(i..i + pat.len() + name_len, to);
        }
    }
    m
}

/// 1-based (line, column) of a byte offset.
pub fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
    (line, col)
}

/// The canonical table path (`robot`, `fault[1]`, `floor.zone[0]`) of each line.
pub(crate) fn table_paths(source: &str) -> Vec<String> {
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    let mut current = String::new();
    source
        .lines()
        .map(|raw| {
            let line = raw.trim();
            if let Some(inner) = line.strip_prefix("[[").and_then(|l| l.split("]]").next()) {
                let name = inner.trim().to_string();
                let n = counts.entry(name.clone()).or_insert(0);
                current = format!("{name}[{n}]");
                *n += 1;
            } else if let Some(inner) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
                current = inner.trim().to_string();
            }
            current.clone()
        })
        .collect()
}

/// Find the 1-based line where `key` (dotted, with `[i]` indices) is written.
/// Falls back to the nearest enclosing key that can be found.
pub fn locate_key(source: &str, key: &str) -> Option<usize> {
    let paths = table_paths(source);
    let lines: Vec<&str> = source.lines().collect();
    let mut key = key.to_string();
    loop {
        // Whole table: its header line.
        if let Some(i) = (0..lines.len()).find(|&i| {
            paths[i] == key
                && lines[i].trim_start().starts_with('[')
                && (i == 0 || paths[i - 1] != key)
        }) {
            return Some(i + 1);
        }
        let (parent, leaf) = match key.rfind('.') {
            Some(p) => (key[..p].to_string(), key[p + 1..].to_string()),
            None => (String::new(), key.clone()),
        };
        let leaf_name = leaf.split('[').next().unwrap_or("").to_string();
        if let Some(i) = (0..lines.len()).find(|&i| {
            paths[i] == parent && {
                let t = lines[i].trim_start();
                t.strip_prefix(leaf_name.as_str())
                    .is_some_and(|rest| rest.trim_start().starts_with('='))
            }
        }) {
            return Some(i + 1);
        }
        // Indexed key such as `zones[1]` written as one array: the array's line.
        if leaf.contains('[') && leaf_name != leaf {
            key = if parent.is_empty() {
                leaf_name
            } else {
                format!("{parent}.{leaf_name}")
            };
            continue;
        }
        if parent.is_empty() {
            return None;
        }
        key = parent;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "name = \"x\"\n[robot]\nmass = -1\n[[fault]]\nkind = \"slip\"\n[[fault]]\nkind = \"encoder\"\nstart = 3\n";

    #[test]
    fn finds_keys_in_tables_and_arrays_of_tables() {
        assert_eq!(locate_key(SRC, "name"), Some(1));
        assert_eq!(locate_key(SRC, "robot.mass"), Some(3));
        assert_eq!(locate_key(SRC, "fault[1].start"), Some(8));
        assert_eq!(locate_key(SRC, "fault[1]"), Some(6));
        // Missing key falls back to its table.
        assert_eq!(locate_key(SRC, "robot.radius"), Some(2));
    }

    #[test]
    fn messages_lose_rust_internals() {
        assert_eq!(
            plain_message("cannot deserialize null into string; use Option<String>"),
            "is empty (null), expected a string"
        );
        assert_eq!(
            plain_message("data did not match any variant of untagged enum BoolOrInt"),
            "has a value of the wrong type"
        );
        assert_eq!(
            plain_message("invalid type: string \"x\", expected f64"),
            "invalid type: string \"x\", expected a number"
        );
        assert_eq!(
            plain_message("invalid type: integer, expected struct Incline"),
            "invalid type: integer, expected a table"
        );
    }

    #[test]
    fn line_and_column_of_offsets() {
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("", 10), (1, 1));
    }
}

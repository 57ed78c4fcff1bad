//! Scenario files: schema, loading and the embedded default.
//!
//! A scenario is TOML (see `schema` for every key and its default). Paths in
//! it are relative to the file. The default scenario and its map files are
//! embedded in the binary, so `slipwatch run` works with no files at all;
//! [`Source`] hides whether a file comes from disk or from the binary.

mod error;
pub mod schema;
pub mod starter;
pub mod validate;

pub use error::{ConfigError, line_col, locate_key, plain_message};
pub use schema::*;

use std::path::{Path, PathBuf};

/// Largest scenario, zone or YAML text file accepted, bytes.
pub const MAX_TEXT_BYTES: u64 = 4 << 20;

/// Where a scenario's relative paths are resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A folder on disk.
    Dir(PathBuf),
    /// The files compiled into the binary (see [`EMBEDDED`]).
    Embedded,
}

/// Files compiled into the binary: the default scenario and what it references.
pub const EMBEDDED: &[(&str, &[u8])] = &[
    ("default.toml", include_bytes!("../../maps/default.toml")),
    ("shelves.yaml", include_bytes!("../../maps/shelves.yaml")),
    ("shelves.pgm", include_bytes!("../../maps/shelves.pgm")),
    ("spill.toml", include_bytes!("../../maps/spill.toml")),
];

/// Name under which the embedded default scenario is reported.
pub const DEFAULT_NAME: &str = "<embedded>/default.toml";

impl Source {
    /// Resolve `rel` against this source.
    pub fn join(&self, rel: &Path) -> Source {
        match self {
            Source::Dir(d) => Source::Dir(
                d.join(rel)
                    .parent()
                    .map(Path::to_path_buf)
                    .unwrap_or_default(),
            ),
            Source::Embedded => Source::Embedded,
        }
    }

    /// Display path of `rel` (for error messages).
    pub fn display(&self, rel: &Path) -> PathBuf {
        match self {
            Source::Dir(d) => d.join(rel),
            Source::Embedded => Path::new("<embedded>").join(rel),
        }
    }

    /// Read `rel` whole, refusing files over `limit` bytes.
    pub fn read(&self, rel: &Path, limit: u64) -> Result<Vec<u8>, ConfigError> {
        let shown = self.display(rel);
        match self {
            Source::Dir(d) => {
                let path = d.join(rel);
                let meta = std::fs::metadata(&path).map_err(|e| {
                    let err = ConfigError::new(&shown, None, format!("cannot read file: {e}"));
                    if e.kind() == std::io::ErrorKind::NotFound {
                        err.missing_file(&path)
                    } else {
                        err
                    }
                })?;
                if !meta.is_file() {
                    return Err(ConfigError::new(
                        &shown,
                        None,
                        "not a regular file (a folder, FIFO or device); name a file",
                    ));
                }
                if meta.len() > limit {
                    return Err(ConfigError::new(
                        &shown,
                        None,
                        format!("file is {} bytes, over the limit of {limit}", meta.len()),
                    ));
                }
                let bytes = std::fs::read(&path).map_err(|e| {
                    ConfigError::new(&shown, None, format!("cannot read file: {e}"))
                })?;
                record_input(&path, &bytes);
                Ok(bytes)
            }
            Source::Embedded => {
                let name = rel.to_string_lossy();
                EMBEDDED
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, b)| b.to_vec())
                    .ok_or_else(|| ConfigError::new(&shown, None, "no such embedded file"))
            }
        }
    }

    /// Read `rel` as UTF-8 text.
    pub fn read_text(&self, rel: &Path) -> Result<String, ConfigError> {
        let bytes = self.read(rel, MAX_TEXT_BYTES)?;
        String::from_utf8(bytes)
            .map_err(|_| ConfigError::new(self.display(rel), None, "file is not valid UTF-8"))
    }
}

/// Every input file this process has read through [`Source::read`], with the FNV-1a
/// hash of its bytes: what a run never deletes.
static INPUTS: std::sync::Mutex<std::collections::BTreeMap<PathBuf, String>> =
    std::sync::Mutex::new(std::collections::BTreeMap::new());

thread_local! {
    /// The inputs read on this thread inside [`record_inputs`].
    static RECORDING: std::cell::RefCell<Option<std::collections::BTreeMap<PathBuf, String>>> =
        const { std::cell::RefCell::new(None) };
}

fn record_input(path: &Path, bytes: &[u8]) {
    let hash = crate::sweep::fnv_hex(bytes);
    RECORDING.with(|r| {
        if let Some(m) = r.borrow_mut().as_mut() {
            m.insert(path.to_path_buf(), hash.clone());
        }
    });
    if let Ok(mut m) = INPUTS.lock() {
        m.insert(path.to_path_buf(), hash);
    }
}

/// The input files read so far (as the scenario named them, joined to its folder) and
/// the hashes of their bytes.
pub fn inputs_read() -> std::collections::BTreeMap<PathBuf, String> {
    INPUTS.lock().map(|m| m.clone()).unwrap_or_default()
}

/// Run `f` and return, besides its result, the input files it read on this thread
/// (path → hash of the bytes).
pub fn record_inputs<T>(f: impl FnOnce() -> T) -> (T, std::collections::BTreeMap<PathBuf, String>) {
    let outer = RECORDING.with(|r| r.borrow_mut().replace(Default::default()));
    let out = f();
    let read = RECORDING.with(|r| std::mem::replace(&mut *r.borrow_mut(), outer));
    (out, read.unwrap_or_default())
}

/// A parsed scenario with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    pub scenario: Scenario,
    /// Shown in messages.
    pub file: PathBuf,
    /// Where its relative paths resolve.
    pub source: Source,
    /// The TOML text (for locating keys in errors).
    pub text: String,
}

/// Parse TOML text into `T`, turning errors into [`ConfigError`] with line and column.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    file: &Path,
    text: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| {
        let mut err = ConfigError::new(file, None, plain_message(e.message().trim()));
        if let Some(span) = e.span() {
            let (l, c) = line_col(text, span.start);
            err = err.at(l, c);
            // Name the key the parser stopped at, with its table.
            let key = error_key(text, span.start);
            err.key = key;
        }
        // `missing field `x``: name the missing key itself, in the table the error spans
        // (not after the key that happens to open it).
        if let Some(field) = err
            .message
            .strip_prefix("missing field `")
            .and_then(|m| m.split('`').next())
        {
            let table = e
                .span()
                .and_then(|span| {
                    error::table_paths(text)
                        .get(line_col(text, span.start).0.checked_sub(1)?)
                        .cloned()
                })
                .filter(|t| !t.is_empty());
            err.key = Some(match table {
                Some(t) => format!("{t}.{field}"),
                None => field.to_string(),
            });
        }
        // A value of the wrong type for a key with a fixed set of values: list them.
        if err.message.contains("wanted string or table")
            || err.message.contains("expected string or map")
        {
            let which = match err.key.as_deref() {
                Some(k) if k.starts_with("zone[") => schema::SchemaFor::Zones,
                _ => schema::SchemaFor::Scenario,
            };
            if let Some(vals) = err
                .key
                .as_deref()
                .and_then(|k| schema::allowed_values(which, k))
            {
                let list: Vec<String> = vals.iter().map(|v| format!("\"{v}\"")).collect();
                err.message = format!("expected one of {}", list.join(", "));
            }
        }
        err
    })
}

/// The dotted key written at byte `offset` of `text` (with `[i]` indices for
/// arrays of tables), or the table the offset is in.
fn error_key(text: &str, offset: usize) -> Option<String> {
    let (line, _) = line_col(text, offset);
    let table = error::table_paths(text).get(line.checked_sub(1)?)?.clone();
    let t = text.lines().nth(line - 1)?.trim();
    let key = t.split('=').next()?.trim().trim_matches('"');
    if key.is_empty() || t.starts_with('[') || !t.contains('=') {
        return (!table.is_empty()).then_some(table);
    }
    Some(if table.is_empty() {
        key.to_string()
    } else {
        format!("{table}.{key}")
    })
}

impl LoadedScenario {
    /// Parse a scenario file from disk (no validation beyond the schema).
    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let dir = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir
        };
        let source = Source::Dir(dir);
        let name = path.file_name().map(PathBuf::from).unwrap_or_default();
        let text = source.read_text(&name)?;
        Self::from_text(path.to_path_buf(), source, text)
    }

    /// The embedded default scenario.
    pub fn embedded_default() -> Self {
        let text = String::from_utf8(EMBEDDED[0].1.to_vec()).expect("embedded default is UTF-8");
        Self::from_text(PathBuf::from(DEFAULT_NAME), Source::Embedded, text)
            .expect("embedded default scenario parses")
    }

    pub fn from_text(file: PathBuf, source: Source, text: String) -> Result<Self, ConfigError> {
        let mut scenario: Scenario = parse_toml(&file, &text)?;
        if let Source::Dir(d) = &source {
            scenario.detector.dir = Some(d.clone());
        }
        Ok(Self {
            scenario,
            file,
            source,
            text,
        })
    }

    /// An error about `key` of this scenario, located in its text.
    pub fn error(&self, key: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::new(&self.file, Some(key), message).located(&self.text)
    }
}

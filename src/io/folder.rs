//! Who owns an output folder, and what a command may replace or delete in it.
//!
//! The contract, the same for `run`, `plan`, `sweep` and `sweep merge`:
//!
//! - A folder written by slipwatch holds a record of its outputs, `.slipwatch-outputs.json`:
//!   the command that made it, its *kind* (a run's folder, written by `run` and `plan`, or a
//!   sweep's, written by `sweep` and `sweep merge`) and the names of every file it may have
//!   written — exact names, or a sequence such as `frames/camera_#.png` (`#`: digits).
//! - A command writes into a folder that is new, empty, or holds the record of its own kind.
//!   A non-empty folder without a record is someone else's and is refused, as is a folder of
//!   the other kind (a run's and a sweep's outputs never lie side by side).
//! - It deletes or replaces only files its record names (and the temporary files of those
//!   names a killed writer left), never a file a user put beside them, and refuses to start
//!   when a file it is about to write is there but was not made by it.
//! - It never writes or deletes through a symbolic link inside the folder (`frames` linked
//!   elsewhere, a linked `summary.json`): such a folder is refused. The folder itself may be
//!   a link the user named.
//! - A file the scenario reads (a `[planner] avoid` file, a map) is kept even when an
//!   earlier run of this folder wrote it.
//! - It holds the folder's lock (see [`super::lock`]) from before it looks until it is done.

use super::lock::{DirLock, LOCK};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The record of a folder's outputs.
pub const MANIFEST: &str = ".slipwatch-outputs.json";

/// The two kinds of output folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One run's outputs (`run`, `plan`).
    Run,
    /// A sweep's outputs (`sweep`, `sweep merge`).
    Sweep,
}

impl Kind {
    fn as_str(self) -> &'static str {
        match self {
            Kind::Run => "run",
            Kind::Sweep => "sweep",
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct Manifest {
    kind: String,
    command: String,
    version: String,
    outputs: Vec<String>,
}

/// What a command claims in a folder.
#[derive(Debug, Clone, Copy)]
pub struct Claim<'a> {
    pub kind: Kind,
    /// The command, for the record and messages (`run`, `plan`, `sweep`, `merge`).
    pub command: &'a str,
    /// Everything it may write: file names relative to the folder, `dir/` for a
    /// subfolder it may create, `#` in a name for a run of digits.
    pub outputs: &'a [&'a str],
    /// Files it reads: never deleted, even when an earlier output.
    pub keep: &'a [PathBuf],
}

/// An output folder a command owns while this value lives (it holds the lock).
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    _lock: DirLock,
}

impl OutputDir {
    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

/// Whether `name` matches `pattern` (`#`: one or more ASCII digits).
fn matches(pattern: &str, name: &str) -> bool {
    match pattern.split_once('#') {
        None => pattern == name,
        Some((pre, post)) => name
            .strip_prefix(pre)
            .and_then(|r| r.strip_suffix(post))
            .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())),
    }
}

/// Whether `rel` is a temporary file of a name matching `pattern`: `.NAME.PID-N.tmp`
/// in the same folder (what [`super::temp_name`] makes).
fn temp_of(pattern: &str, rel: &str) -> bool {
    let (pdir, pname) = pattern.rsplit_once('/').unwrap_or(("", pattern));
    let (rdir, rname) = rel.rsplit_once('/').unwrap_or(("", rel));
    if pdir != rdir {
        return false;
    }
    let Some(inner) = rname.strip_prefix('.').and_then(|r| r.strip_suffix(".tmp")) else {
        return false;
    };
    let Some((base, tag)) = inner.rsplit_once('.') else {
        return false;
    };
    let tag_ok = tag.split_once('-').is_some_and(|(a, b)| {
        [a, b]
            .iter()
            .all(|s| !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit()))
    });
    tag_ok && matches(pname, base)
}

/// Whether the files `outputs` name cover `rel` (itself or its temporary files).
fn covered(outputs: &[String], rel: &str) -> bool {
    outputs
        .iter()
        .filter(|o| !o.ends_with('/'))
        .any(|o| matches(o, rel) || temp_of(o, rel))
}

fn read_manifest(dir: &Path) -> Result<Option<Manifest>, String> {
    let p = dir.join(MANIFEST);
    match std::fs::symlink_metadata(&p) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", p.display())),
        Ok(m) if !m.file_type().is_file() => {
            return Err(format!(
                "{} is not a regular file; slipwatch does not read its outputs record through a link",
                p.display()
            ));
        }
        Ok(_) => {}
    }
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&text).map(Some).map_err(|e| {
        format!(
            "{}: not a slipwatch outputs record ({e}); if this folder is yours, choose another output folder",
            p.display()
        )
    })
}

/// Names in `dir` besides the lock (sorted), at most `limit`.
fn entries(dir: &Path) -> Result<Vec<String>, String> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let e = e.map_err(|e| format!("{}: {e}", dir.display()))?;
        let n = e.file_name().to_string_lossy().into_owned();
        if n != LOCK {
            names.push(n);
        }
    }
    names.sort();
    Ok(names)
}

fn listed(names: &[String]) -> String {
    let mut s: Vec<String> = names.iter().take(4).map(|n| format!("`{n}`")).collect();
    if names.len() > 4 {
        s.push(format!("and {} more", names.len() - 4));
    }
    s.join(", ")
}

fn is_link(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink())
}

/// The subfolders `outputs` (and `old`) name, and the files expected in each ("" = top).
fn folders<'a>(lists: &[&'a [String]]) -> Vec<&'a str> {
    let mut f: Vec<&str> = vec![""];
    for l in lists {
        for o in l.iter() {
            if let Some((d, _)) = o.rsplit_once('/') {
                f.push(d);
            }
        }
    }
    f.sort();
    f.dedup();
    f
}

fn refused(dir: &Path, claim: &Claim, why: String) -> String {
    format!(
        "{}: {why}; `{}` leaves this folder as it is: choose a new or empty output folder",
        dir.display(),
        claim.command
    )
}

/// Take `dir` for a fresh start of `claim`: create it if needed, lock it, check that it
/// is ours (see the module doc), remove the files the earlier record names (except
/// inputs), and write the new record. Nothing is removed when any check fails.
pub fn take(dir: &Path, claim: &Claim) -> Result<OutputDir, String> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => {
            return Err(format!(
                "{}: is a file, not a folder; choose an output folder",
                dir.display()
            ));
        }
        Ok(_) => {}
        Err(_) => std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?,
    }
    let lock = DirLock::acquire(dir, claim.command)?;
    let new: Vec<String> = claim.outputs.iter().map(|s| s.to_string()).collect();
    let old = match read_manifest(dir)? {
        Some(m) => {
            if m.kind != claim.kind.as_str() {
                return Err(refused(
                    dir,
                    claim,
                    format!(
                        "holds the outputs of a {} (made by `slipwatch {}`), and a {}'s outputs are never mixed with them",
                        m.kind,
                        m.command,
                        claim.kind.as_str()
                    ),
                ));
            }
            m.outputs
        }
        None => {
            let names = entries(dir)?;
            if !names.is_empty() {
                return Err(refused(
                    dir,
                    claim,
                    format!(
                        "is not empty ({}) and holds no record of slipwatch outputs ({MANIFEST}), so its files are not slipwatch's to replace",
                        listed(&names)
                    ),
                ));
            }
            Vec::new()
        }
    };
    let keep: Vec<PathBuf> = claim
        .keep
        .iter()
        .filter_map(|p| std::fs::canonicalize(p).ok())
        .collect();
    // Look at everything first; change nothing until every check passed.
    let mut remove = Vec::new();
    let mut kept = Vec::new();
    for sub in folders(&[&new, &old]) {
        let d = if sub.is_empty() {
            dir.to_path_buf()
        } else {
            dir.join(sub)
        };
        if !sub.is_empty() {
            if is_link(&d) {
                return Err(refused(
                    dir,
                    claim,
                    format!(
                        "`{sub}` is a symbolic link, and slipwatch never writes or deletes through one"
                    ),
                ));
            }
            match std::fs::symlink_metadata(&d) {
                Err(_) => continue,
                Ok(m) if !m.is_dir() => {
                    return Err(refused(
                        dir,
                        claim,
                        format!("`{sub}` is a file where slipwatch writes a folder"),
                    ));
                }
                Ok(_) => {}
            }
        }
        for name in entries(&d)? {
            let rel = if sub.is_empty() {
                name.clone()
            } else {
                format!("{sub}/{name}")
            };
            if rel == MANIFEST {
                continue;
            }
            let ours_before = covered(&old, &rel);
            let ours_now = covered(&new, &rel);
            if !ours_before && !ours_now {
                continue;
            }
            let p = d.join(&name);
            let meta =
                std::fs::symlink_metadata(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            if meta.file_type().is_symlink() {
                return Err(refused(
                    dir,
                    claim,
                    format!(
                        "`{rel}` is a symbolic link, and slipwatch never writes or deletes through one"
                    ),
                ));
            }
            if !ours_before {
                return Err(refused(
                    dir,
                    claim,
                    format!("`{rel}` is in the way of an output, and slipwatch did not make it"),
                ));
            }
            if !meta.is_file() {
                continue;
            }
            let canon = std::fs::canonicalize(&p).ok();
            if canon.is_some_and(|c| keep.contains(&c)) {
                kept.push(rel);
            } else {
                remove.push(p);
            }
        }
    }
    for p in &remove {
        match std::fs::remove_file(p) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(format!("clearing earlier outputs: {}: {e}", p.display()));
            }
            _ => {}
        }
    }
    // Subfolders an earlier record made and that are now empty go too.
    for o in old.iter().filter(|o| o.ends_with('/')) {
        let _ = std::fs::remove_dir(dir.join(o.trim_end_matches('/')));
    }
    let mut outputs = new;
    for k in kept {
        if !covered(&outputs, &k) {
            outputs.push(k);
        }
    }
    let m = Manifest {
        kind: claim.kind.as_str().into(),
        command: claim.command.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        outputs,
    };
    let text = serde_json::to_string_pretty(&m).map_err(|e| e.to_string())? + "\n";
    let p = dir.join(MANIFEST);
    super::write_atomic(&p, text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(OutputDir {
        dir: dir.to_path_buf(),
        _lock: lock,
    })
}

impl OutputDir {
    /// The work is done: narrow the record to the outputs that exist (sequences and
    /// folders stay), so a file a user later puts under a name this command could have
    /// written but did not (a `grid.csv` beside a sweep without a grid) is not ours.
    pub fn settle(&self) -> Result<(), String> {
        let Some(mut m) = read_manifest(&self.dir)? else {
            return Ok(());
        };
        m.outputs.retain(|o| {
            o.contains('#')
                || o.ends_with('/')
                || std::fs::symlink_metadata(self.dir.join(o)).is_ok_and(|m| m.is_file())
        });
        let text = serde_json::to_string_pretty(&m).map_err(|e| e.to_string())? + "\n";
        let p = self.dir.join(MANIFEST);
        super::write_atomic(&p, text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))
    }
}

/// Reopen `dir` to continue the work of `kind` there (`sweep --resume`): the folder must
/// exist and hold a record of that kind; nothing is created or removed.
pub fn reopen(dir: &Path, kind: Kind, command: &str) -> Result<OutputDir, String> {
    if !dir.is_dir() {
        return Err(format!(
            "{}: no such folder, so there is nothing to resume; run without --resume to start",
            dir.display()
        ));
    }
    let lock = DirLock::acquire(dir, command)?;
    match read_manifest(dir)? {
        Some(m) if m.kind == kind.as_str() => Ok(OutputDir {
            dir: dir.to_path_buf(),
            _lock: lock,
        }),
        Some(m) => Err(format!(
            "{}: holds the outputs of a {} (made by `slipwatch {}`), not a {} to resume",
            dir.display(),
            m.kind,
            m.command,
            kind.as_str()
        )),
        None => Err(format!(
            "{}: holds no record of slipwatch outputs ({MANIFEST}), so there is no {} of ours to resume",
            dir.display(),
            kind.as_str()
        )),
    }
}

/// The kind of the slipwatch folder `dir` (`None`: no readable record).
pub fn kind_of(dir: &Path) -> Option<Kind> {
    match read_manifest(dir).ok()??.kind.as_str() {
        "run" => Some(Kind::Run),
        "sweep" => Some(Kind::Sweep),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OUTS: &[&str] = &["summary.json", "run.mcap", "frames/", "frames/camera_#.png"];

    fn claim(kind: Kind) -> Claim<'static> {
        Claim {
            kind,
            command: "run",
            outputs: OUTS,
            keep: &[],
        }
    }

    #[test]
    fn patterns_and_temporary_names() {
        assert!(matches("frames/camera_#.png", "frames/camera_00012.png"));
        assert!(!matches("frames/camera_#.png", "frames/camera_.png"));
        assert!(!matches("frames/camera_#.png", "frames/camera_1a.png"));
        assert!(temp_of("run.mcap", ".run.mcap.123-4.tmp"));
        assert!(temp_of(
            "frames/camera_#.png",
            "frames/.camera_00001.png.77-3.tmp"
        ));
        assert!(!temp_of("run.mcap", ".notes.txt.1-1.tmp"));
        assert!(!temp_of("run.mcap", "frames/.run.mcap.1-1.tmp"));
    }

    #[test]
    fn ours_is_replaced_foreign_is_refused_or_left_alone() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path().join("out");
        drop(take(&d, &claim(Kind::Run)).unwrap());
        std::fs::create_dir(d.join("frames")).unwrap();
        for f in [
            "summary.json",
            "frames/camera_00001.png",
            ".run.mcap.99-1.tmp",
            "notes.txt",
            "frames/keep.txt",
        ] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        drop(take(&d, &claim(Kind::Run)).unwrap());
        for gone in [
            "summary.json",
            "frames/camera_00001.png",
            ".run.mcap.99-1.tmp",
        ] {
            assert!(!d.join(gone).exists(), "{gone}");
        }
        assert!(d.join("notes.txt").exists() && d.join("frames/keep.txt").exists());
        // Settled after writing only summary.json: a run.mcap put there later is not ours.
        let owned = take(&d, &claim(Kind::Run)).unwrap();
        std::fs::write(d.join("summary.json"), "x").unwrap();
        owned.settle().unwrap();
        drop(owned);
        std::fs::write(d.join("run.mcap"), "mine").unwrap();
        let e = take(&d, &claim(Kind::Run)).unwrap_err();
        assert!(e.contains("`run.mcap` is in the way"), "{e}");
        std::fs::remove_file(d.join("run.mcap")).unwrap();
        // Another kind is refused, and so is a folder with no record.
        let e = take(&d, &claim(Kind::Sweep)).unwrap_err();
        assert!(e.contains("outputs of a run"), "{e}");
        let f = t.path().join("foreign");
        std::fs::create_dir(&f).unwrap();
        std::fs::write(f.join("summary.json"), "mine").unwrap();
        let e = take(&f, &claim(Kind::Run)).unwrap_err();
        assert!(e.contains("no record of slipwatch outputs"), "{e}");
        assert_eq!(
            std::fs::read_to_string(f.join("summary.json")).unwrap(),
            "mine"
        );
    }
}

//! Output folders: atomic files, folder ownership, and markers of unfinished work.
//!
//! *Atomic files*: write to a temporary name in the same folder, then rename, so a
//! reader never sees a half-written file and a failed write leaves the old one. The
//! temporary name holds the process id and a per-process counter, so two writers
//! (threads or processes) never share one. (No fsync: frames are written at hundreds
//! per second, and a crash mid-run loses the run anyway.)
//!
//! *Ownership*: a run or sweep holds [`DirLock`] on its folder while it works: the file
//! `.slipwatch.lock`, created with `create_new` and holding the owner's pid. A second
//! writer is refused. A lock whose pid no longer runs (checked in `/proc`) is stale —
//! left by a killed process — and is reclaimed: renamed aside under a unique name,
//! then created afresh, so two reclaimers cannot both win.
//!
//! *Unfinished work*: the marker file `INCOMPLETE` is written when work starts and
//! removed only after every output is whole, so a killed or interrupted run or sweep
//! says so. [`clear_outputs`] removes a writer's own earlier outputs — only the names
//! it lists, never other files.
//!
//! *Interruption*: [`handle_interrupts`] installs a SIGINT/SIGTERM handler. Work that
//! can stop cleanly (a sweep, between runs) polls [`interrupted`] and then flushes,
//! keeps its marker and drops its lock; otherwise (a single run), or on a second
//! signal, the handler removes the locks this process holds and exits with 130,
//! leaving the `INCOMPLETE` marker.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Name of the lock file in an output folder.
pub const LOCK: &str = ".slipwatch.lock";
/// Marker of a run or sweep that has not finished.
pub const INCOMPLETE: &str = "INCOMPLETE";

static COUNTER: AtomicU64 = AtomicU64::new(0);
static STOP: AtomicBool = AtomicBool::new(false);
static COOPERATIVE: AtomicBool = AtomicBool::new(false);
static HELD: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Install the interrupt handler (once per process). `cooperative`: the caller polls
/// [`interrupted`] and stops by itself; otherwise a signal ends the process at once.
pub fn handle_interrupts(cooperative: bool) {
    COOPERATIVE.store(cooperative, Ordering::SeqCst);
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            if COOPERATIVE.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
                eprintln!("\ninterrupted: finishing the runs under way (again to abort now)");
                return;
            }
            if let Ok(held) = HELD.lock() {
                for p in held.iter() {
                    let _ = std::fs::remove_file(p);
                }
            }
            eprintln!("\ninterrupted: outputs are incomplete");
            std::process::exit(130);
        });
    });
}

/// Whether an interrupt asked cooperative work to stop.
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// A temporary name beside `path`, unique in this process and across processes.
pub fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()))
}

/// Whether `name` is a temporary name made by [`temp_name`].
fn is_temp_name(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_name(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Encode `img` as PNG (fast compression) and write it atomically.
pub fn write_png(path: &Path, img: &image::RgbImage) -> std::io::Result<()> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let mut buf = Vec::with_capacity(img.len() / 4);
    PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Sub)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(std::io::Error::other)?;
    write_atomic(path, &buf)
}

/// Whether process `pid` is running. Without `/proc` (not Linux) every pid counts as
/// running, so a stale lock there must be removed by hand (the message says how).
fn pid_alive(pid: u32) -> bool {
    let proc_root = Path::new("/proc");
    !proc_root.join("self").exists() || proc_root.join(pid.to_string()).exists()
}

/// Ownership of an output folder while a run or sweep writes it; released on drop.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
}

impl DirLock {
    /// Take the lock on `dir` (created if needed), or say who holds it.
    pub fn acquire(dir: &Path) -> Result<DirLock, String> {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let path = dir.join(LOCK);
        let me = std::process::id();
        for _ in 0..3 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    f.write_all(format!("{me}\n").as_bytes())
                        .map_err(|e| format!("{}: {e}", path.display()))?;
                    if let Ok(mut held) = HELD.lock() {
                        held.push(path.clone());
                    }
                    return Ok(DirLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    match text.trim().parse::<u32>() {
                        Ok(pid) if !pid_alive(pid) => {
                            // Stale: move it aside (only one reclaimer's rename succeeds).
                            let aside = temp_name(&path);
                            if std::fs::rename(&path, &aside).is_ok() {
                                let _ = std::fs::remove_file(&aside);
                            }
                        }
                        Ok(pid) => {
                            return Err(format!(
                                "{} is in use by another slipwatch process (pid {pid}; lock file {}); \
                                 wait for it or choose another output folder",
                                dir.display(),
                                path.display()
                            ));
                        }
                        Err(_) => {
                            return Err(format!(
                                "{} is locked ({} exists but names no process); if no slipwatch \
                                 is writing there, delete that file",
                                dir.display(),
                                path.display()
                            ));
                        }
                    }
                }
                Err(e) => return Err(format!("{}: {e}", path.display())),
            }
        }
        Err(format!("{}: could not take the lock", path.display()))
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        if let Ok(mut held) = HELD.lock() {
            held.retain(|p| p != &self.path);
        }
        // Only remove a lock that is still ours.
        let mine = std::fs::read_to_string(&self.path)
            .is_ok_and(|t| t.trim() == std::process::id().to_string());
        if mine {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Write the `INCOMPLETE` marker into `dir` (with `note`, e.g. what the work is).
pub fn mark_incomplete(dir: &Path, note: &str) -> std::io::Result<()> {
    write_atomic(&dir.join(INCOMPLETE), note.as_bytes())
}

/// Remove the `INCOMPLETE` marker of `dir`: every output is whole.
pub fn mark_complete(dir: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(dir.join(INCOMPLETE)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// Whether `dir` holds the `INCOMPLETE` marker.
pub fn is_incomplete(dir: &Path) -> bool {
    dir.join(INCOMPLETE).exists()
}

/// Which files of a folder are a writer's own (by name).
pub type Owns = fn(&str) -> bool;

/// Remove earlier outputs from `dir`: the files named in `files`, and in each folder of
/// `folders` the files for which `ours(name)` holds (plus our temporary files), then
/// the folder itself if that left it empty. Other files are never touched.
pub fn clear_outputs(dir: &Path, files: &[&str], folders: &[(&str, Owns)]) -> std::io::Result<()> {
    let gone = |r: std::io::Result<()>| match r {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    };
    for f in files {
        gone(std::fs::remove_file(dir.join(f)))?;
    }
    for (sub, ours) in folders {
        let d = dir.join(sub);
        let entries = match std::fs::read_dir(&d) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(e),
        };
        for entry in entries {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if (ours(&name) || is_temp_name(&name)) && entry.file_type()?.is_file() {
                gone(std::fs::remove_file(entry.path()))?;
            }
        }
        // Fails (and is ignored) when other files remain.
        let _ = std::fs::remove_dir(&d);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert!(write_atomic(&dir.path().join("missing/x"), b"x").is_err());
    }

    #[test]
    fn temp_names_are_unique_per_write() {
        let p = Path::new("out/runs.csv");
        assert_ne!(temp_name(p), temp_name(p));
        assert!(is_temp_name(
            &temp_name(p).file_name().unwrap().to_string_lossy()
        ));
    }

    #[test]
    fn a_second_writer_is_refused_and_stale_locks_are_reclaimed() {
        let dir = tempfile::tempdir().unwrap();
        let lock = DirLock::acquire(dir.path()).unwrap();
        let e = DirLock::acquire(dir.path()).unwrap_err();
        assert!(e.contains("in use by another slipwatch process"), "{e}");
        drop(lock);
        assert!(!dir.path().join(LOCK).exists());
        // A lock left by a process that no longer runs (pid beyond pid_max).
        std::fs::write(dir.path().join(LOCK), "4294967295\n").unwrap();
        let lock = DirLock::acquire(dir.path()).unwrap();
        let held = std::fs::read_to_string(dir.path().join(LOCK)).unwrap();
        assert_eq!(held.trim(), std::process::id().to_string());
        drop(lock);
        // A lock naming no process is not guessed away.
        std::fs::write(dir.path().join(LOCK), "").unwrap();
        assert!(
            DirLock::acquire(dir.path())
                .unwrap_err()
                .contains("delete that file")
        );
    }

    #[test]
    fn clearing_removes_only_our_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("frames")).unwrap();
        for f in [
            "summary.json",
            "notes.txt",
            "frames/camera_00001.png",
            "frames/mine.png",
        ] {
            std::fs::write(d.join(f), "x").unwrap();
        }
        clear_outputs(
            d,
            &["summary.json", "trace.csv"],
            &[("frames", |n| n.starts_with("camera_"))],
        )
        .unwrap();
        assert!(!d.join("summary.json").exists());
        assert!(!d.join("frames/camera_00001.png").exists());
        assert!(d.join("notes.txt").exists() && d.join("frames/mine.png").exists());
        std::fs::remove_file(d.join("frames/mine.png")).unwrap();
        std::fs::write(d.join("frames/camera_00002.png"), "x").unwrap();
        clear_outputs(d, &[], &[("frames", |n| n.starts_with("camera_"))]).unwrap();
        assert!(!d.join("frames").exists());
    }
}

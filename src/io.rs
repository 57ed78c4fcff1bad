//! Output folders: atomic files, who owns a folder, and markers of unfinished work.
//!
//! *Atomic files*: write to a temporary name in the same folder, then rename, so a
//! reader never sees a half-written file and a failed write leaves the old one. The
//! temporary name holds the process id and a per-process counter, so two writers
//! (threads or processes) never share one. (No fsync: frames are written at hundreds
//! per second, and a crash mid-run loses the run anyway.)
//!
//! *Ownership*: [`folder`] is the one model of what a command may create, replace and
//! delete in an output folder (a record of its outputs kept in the folder), and
//! [`lock`] the lock it holds while it works.
//!
//! *Unfinished work*: the marker file `INCOMPLETE` is written when work starts and
//! removed only after every output is whole, so a killed or interrupted run or sweep
//! says so.
//!
//! *Interruption*: [`handle_interrupts`] installs a handler of SIGINT, SIGTERM and
//! SIGHUP. Work that can stop cleanly (a sweep, between runs) polls [`interrupted`] and
//! then flushes, keeps its marker and drops its lock; otherwise (a single run), or on a
//! second signal, the handler removes the locks this process holds and exits with 130,
//! leaving the `INCOMPLETE` marker.

pub mod folder;
pub mod lock;

pub use folder::{Claim, Kind, MANIFEST, OutputDir};
pub use lock::{DirLock, LOCK};

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Marker of a run or sweep that has not finished.
pub const INCOMPLETE: &str = "INCOMPLETE";

static COUNTER: AtomicU64 = AtomicU64::new(0);
static STOP: AtomicBool = AtomicBool::new(false);
static COOPERATIVE: AtomicBool = AtomicBool::new(false);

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
            lock::release_all();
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
#[cfg(test)]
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
}

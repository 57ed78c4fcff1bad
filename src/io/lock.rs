//! The output-folder lock: one writer at a time, and never a lock that outlives its holder.
//!
//! The lock is the file `.slipwatch.lock` held with an exclusive advisory lock of the
//! kernel (`flock`), not by its contents: the kernel drops it when its holder exits,
//! however it exits (SIGKILL, a crash, a container's pid 1 restarting), so there is no
//! stale lock to judge or take over, and a reused pid never blocks anybody. Taking a
//! free lock is one atomic step; the file's contents (pid, host, boot id, the command,
//! when it started) are only for the message a refused writer prints.
//!
//! A holder that finishes unlinks the file while still holding it. A second writer that
//! opened the old file just before may then lock that unlinked file; it checks that the
//! path still names the file it locked (device and inode) and otherwise starts over, so
//! two writers never both hold a lock for one folder.
//!
//! To break a lock, stop the process it names; a `.slipwatch.lock` left by a process
//! that is gone is ignored (and replaced). Deleting the file of a live holder lets a
//! second writer in beside it, which the folder's outputs may not survive.

use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Name of the lock file in an output folder.
pub const LOCK: &str = ".slipwatch.lock";

/// Lock files this process holds (removed by the interrupt handler before it exits).
pub(super) static HELD: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Who holds a lock: written into the lock file for the messages of refused writers.
#[derive(Debug, Serialize, Deserialize, Default)]
struct Holder {
    pid: u32,
    #[serde(default)]
    host: String,
    #[serde(default)]
    boot_id: String,
    #[serde(default)]
    command: String,
    /// Seconds since the Unix epoch when the lock was taken.
    #[serde(default)]
    since: u64,
}

fn first_line(p: &str) -> String {
    std::fs::read_to_string(p)
        .map(|t| t.lines().next().unwrap_or("").trim().to_string())
        .unwrap_or_default()
}

impl Holder {
    fn me(command: &str) -> Holder {
        Holder {
            pid: std::process::id(),
            host: first_line("/proc/sys/kernel/hostname"),
            boot_id: first_line("/proc/sys/kernel/random/boot_id"),
            command: command.to_string(),
            since: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        }
    }

    fn describe(text: &str) -> String {
        match serde_json::from_str::<Holder>(text) {
            Ok(h) => {
                let age = Holder::me("").since.saturating_sub(h.since);
                format!(
                    "slipwatch {} (pid {}{}, locked {age} s ago)",
                    if h.command.is_empty() {
                        "?"
                    } else {
                        &h.command
                    },
                    h.pid,
                    if h.host.is_empty() {
                        String::new()
                    } else {
                        format!(" on host {}", h.host)
                    }
                )
            }
            Err(_) => "another slipwatch process".into(),
        }
    }
}

/// Steps of [`DirLock::acquire`] at which the unit tests pause a taker.
#[cfg(test)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Step {
    /// The lock file is open, not yet locked.
    Opened,
    /// The file is locked, not yet checked to be the one at the path.
    Locked,
}

#[cfg(test)]
pub(crate) type Hook = Box<dyn Fn(Step) + Send + Sync>;

#[cfg(test)]
thread_local! {
    /// A pause between the steps of a take, per thread (tests only).
    pub(crate) static HOOK: std::cell::RefCell<Option<Hook>> = const { std::cell::RefCell::new(None) };
}

fn pause(_step: &str) {
    #[cfg(test)]
    HOOK.with(|h| {
        if let Some(f) = h.borrow().as_ref() {
            f(if _step == "opened" {
                Step::Opened
            } else {
                Step::Locked
            });
        }
    });
}

/// Whether `f` is the file now at `path` (same device and inode).
fn still_at(f: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (f.metadata(), std::fs::symlink_metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (f, path);
        true
    }
}

/// Exclusive ownership of an output folder while a command writes it; released on drop.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    file: File,
}

impl DirLock {
    /// Take the lock of the existing folder `dir` for `command`, or say who holds it.
    pub fn acquire(dir: &Path, command: &str) -> Result<DirLock, String> {
        let path = dir.join(LOCK);
        for _ in 0..100 {
            if std::fs::symlink_metadata(&path).is_ok_and(|m| !m.file_type().is_file()) {
                return Err(format!(
                    "{} is not a regular file (a symbolic link?); slipwatch does not lock through it: remove it",
                    path.display()
                ));
            }
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| format!("cannot create the lock {}: {e}", path.display()))?;
            pause("opened");
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    return Err(format!(
                        "{} is in use by {} (lock file {}); wait for it, stop it, or choose another output folder",
                        dir.display(),
                        Holder::describe(&text),
                        path.display()
                    ));
                }
                Err(std::fs::TryLockError::Error(e)) => {
                    return Err(format!(
                        "cannot lock {} ({e}); the file system may not support locks: choose a local output folder",
                        path.display()
                    ));
                }
            }
            pause("locked");
            if !still_at(&file, &path) {
                // Its holder released and unlinked it between our open and lock: again.
                continue;
            }
            let text = serde_json::to_string(&Holder::me(command)).map_err(|e| e.to_string())?;
            (|| {
                file.set_len(0)?;
                (&file).write_all(format!("{text}\n").as_bytes())
            })()
            .map_err(|e| format!("{}: {e}", path.display()))?;
            if let Ok(mut held) = HELD.lock() {
                held.push(path.clone());
            }
            return Ok(DirLock { path, file });
        }
        Err(format!("{}: could not take the lock", path.display()))
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        if let Ok(mut held) = HELD.lock() {
            held.retain(|p| p != &self.path);
        }
        // Unlink while still holding it (only if the path still names our file).
        if still_at(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
        let _ = self.file.unlock();
    }
}

/// Remove the lock files this process holds (the interrupt handler, before exiting).
pub(super) fn release_all() {
    if let Ok(held) = HELD.lock() {
        for p in held.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Barrier};

    #[test]
    fn a_second_writer_is_refused_and_told_who_holds_it() {
        let dir = tempfile::tempdir().unwrap();
        let lock = DirLock::acquire(dir.path(), "run").unwrap();
        let e = DirLock::acquire(dir.path(), "sweep").unwrap_err();
        assert!(e.contains("in use by slipwatch run"), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        drop(lock);
        assert!(!dir.path().join(LOCK).exists());
    }

    #[test]
    fn a_lock_file_without_a_live_holder_never_blocks() {
        let dir = tempfile::tempdir().unwrap();
        // Pid 1 is alive (init, or slipwatch itself in a container); pid 2³²−1 never
        // is; an empty or garbled file names nobody. None is held by the kernel.
        for text in [
            "1\n",
            "4294967295\n",
            "",
            "{\"pid\": 1, \"host\": \"elsewhere\"}",
        ] {
            std::fs::write(dir.path().join(LOCK), text).unwrap();
            let lock = DirLock::acquire(dir.path(), "run").unwrap();
            let held: Holder =
                serde_json::from_str(&std::fs::read_to_string(dir.path().join(LOCK)).unwrap())
                    .unwrap();
            assert_eq!(held.pid, std::process::id());
            assert_eq!(held.command, "run");
            drop(lock);
        }
    }

    /// Take the lock on another thread, pausing at `step` until `go` is passed.
    fn paused_taker(
        dir: PathBuf,
        step: Step,
        at: Arc<Barrier>,
        go: Arc<Barrier>,
    ) -> std::thread::JoinHandle<Result<DirLock, String>> {
        std::thread::spawn(move || {
            HOOK.with(|h| {
                let once = std::sync::atomic::AtomicBool::new(false);
                *h.borrow_mut() = Some(Box::new(move |s| {
                    if s == step && !once.swap(true, std::sync::atomic::Ordering::SeqCst) {
                        at.wait();
                        go.wait();
                    }
                }))
            });
            let r = DirLock::acquire(&dir, "paused");
            HOOK.with(|h| *h.borrow_mut() = None);
            r
        })
    }

    #[test]
    fn a_taker_that_opened_a_released_lock_starts_over() {
        // A opens the stale lock file and pauses; B takes it, and releases (unlinks)
        // it; C takes a new one; then A locks the unlinked file: it must notice and be
        // refused by C's lock, not hold a lock beside C.
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(LOCK), "12345\n").unwrap();
        let (at, go) = (Arc::new(Barrier::new(2)), Arc::new(Barrier::new(2)));
        let a = paused_taker(dir.path().into(), Step::Opened, at.clone(), go.clone());
        at.wait();
        let b = DirLock::acquire(dir.path(), "b").unwrap();
        drop(b);
        let c = DirLock::acquire(dir.path(), "c").unwrap();
        go.wait();
        let e = a.join().unwrap().unwrap_err();
        assert!(e.contains("in use by slipwatch c"), "{e}");
        drop(c);
    }

    #[test]
    fn a_taker_paused_after_locking_keeps_every_other_taker_out() {
        // A locks the stale file and pauses before checking it; B and C, taking it
        // meanwhile, are refused; A then holds it alone.
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(LOCK), "1\n").unwrap();
        let (at, go) = (Arc::new(Barrier::new(2)), Arc::new(Barrier::new(2)));
        let a = paused_taker(dir.path().into(), Step::Locked, at.clone(), go.clone());
        at.wait();
        for who in ["b", "c"] {
            let e = DirLock::acquire(dir.path(), who).unwrap_err();
            assert!(e.contains("in use by"), "{e}");
        }
        go.wait();
        let a = a.join().unwrap().unwrap();
        assert!(DirLock::acquire(dir.path(), "d").is_err());
        drop(a);
        assert!(DirLock::acquire(dir.path(), "d").is_ok());
    }

    #[test]
    fn a_symlinked_lock_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let victim = dir.path().join("victim");
        std::fs::write(&victim, "keep").unwrap();
        let out = dir.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::os::unix::fs::symlink(&victim, out.join(LOCK)).unwrap();
        let e = DirLock::acquire(&out, "run").unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    }
}

//! Writing frames off the simulation thread.
//!
//! PNG encoding of a noisy 640 × 480 frame costs milliseconds, longer than a
//! simulation step, so [`FrameWriter`] hands frames through a bounded channel
//! (back-pressure instead of unbounded memory) to two worker threads. Each
//! frame is encoded with fast deflate and the `Sub` filter, written to a
//! hidden temporary name in the same directory, then renamed into place, so a
//! reader never sees a half-written PNG. The first error is kept and returned
//! by [`FrameWriter::finish`]; later frames still get attempted. The writer
//! keeps the names it wrote, so [`write_index`] (called last, after `finish`)
//! lists only frames that exist.

use image::RgbImage;
use std::collections::BTreeSet;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Worker threads.
const WORKERS: usize = 2;
/// Frames that may wait in the channel.
const QUEUE: usize = 16;

type Job = (String, RgbImage);

/// Asynchronous, atomic PNG writer into one directory.
pub struct FrameWriter {
    dir: PathBuf,
    tx: Option<SyncSender<Job>>,
    workers: Vec<JoinHandle<()>>,
    written: Arc<Mutex<BTreeSet<String>>>,
    error: Arc<Mutex<Option<io::Error>>>,
}

impl FrameWriter {
    /// Create `dir` (and parents) and start the workers.
    pub fn new(dir: &Path) -> io::Result<FrameWriter> {
        std::fs::create_dir_all(dir)?;
        let (tx, rx) = sync_channel::<Job>(QUEUE);
        let rx = Arc::new(Mutex::new(rx));
        let written = Arc::new(Mutex::new(BTreeSet::new()));
        let error = Arc::new(Mutex::new(None));
        let mut workers = Vec::with_capacity(WORKERS);
        for k in 0..WORKERS {
            let (rx, written, error) = (rx.clone(), written.clone(), error.clone());
            let dir = dir.to_path_buf();
            let h = std::thread::Builder::new()
                .name(format!("frame-writer-{k}"))
                .spawn(move || worker(&dir, &rx, &written, &error))?;
            workers.push(h);
        }
        Ok(FrameWriter {
            dir: dir.to_path_buf(),
            tx: Some(tx),
            workers,
            written,
            error,
        })
    }

    /// The output directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Queue a frame to be written as `dir/file_name`; blocks while the queue is full.
    pub fn submit(&self, file_name: String, img: RgbImage) {
        let sent = self.tx.as_ref().map(|tx| tx.send((file_name, img)));
        if !matches!(sent, Some(Ok(()))) {
            record(
                &self.error,
                io::Error::other("frame writer workers have stopped"),
            );
        }
    }

    /// Wait for every queued frame; frames written, or the first error.
    pub fn finish(self) -> io::Result<usize> {
        self.finish_with_names().map(|n| n.len())
    }

    /// Wait for every queued frame; the file names written, or the first error.
    pub fn finish_with_names(mut self) -> io::Result<BTreeSet<String>> {
        self.tx = None;
        for h in self.workers.drain(..) {
            if h.join().is_err() {
                record(
                    &self.error,
                    io::Error::other("a frame writer thread panicked"),
                );
            }
        }
        match self.error.lock().map(|mut e| e.take()) {
            Ok(Some(e)) => Err(e),
            Ok(None) => Ok(self
                .written
                .lock()
                .map(|mut w| std::mem::take(&mut *w))
                .map_err(|_| io::Error::other("frame writer list lock poisoned"))?),
            Err(_) => Err(io::Error::other("frame writer error lock poisoned")),
        }
    }
}

impl Drop for FrameWriter {
    fn drop(&mut self) {
        self.tx = None;
        for h in self.workers.drain(..) {
            let _ = h.join();
        }
    }
}

fn record(slot: &Mutex<Option<io::Error>>, e: io::Error) {
    if let Ok(mut s) = slot.lock()
        && s.is_none()
    {
        *s = Some(e);
    }
}

fn worker(
    dir: &Path,
    rx: &Mutex<Receiver<Job>>,
    written: &Mutex<BTreeSet<String>>,
    error: &Mutex<Option<io::Error>>,
) {
    loop {
        let job = match rx.lock() {
            Ok(r) => r.recv(),
            Err(_) => return,
        };
        let Ok((name, img)) = job else { return };
        match write_png(dir, &name, &img) {
            Ok(()) => {
                if let Ok(mut w) = written.lock() {
                    w.insert(name);
                }
            }
            Err(e) => record(
                error,
                io::Error::new(e.kind(), format!("{}: {e}", dir.join(&name).display())),
            ),
        }
    }
}

/// Encode `img` to `dir/.name.tmp`, then rename to `dir/name`.
pub fn write_png(dir: &Path, name: &str, img: &RgbImage) -> io::Result<()> {
    if name.is_empty() || name.contains('/') || name.contains('\\') {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("frame file name {name:?} must be a plain file name"),
        ));
    }
    crate::io::write_png(&dir.join(name), img)
}

/// Whether `name` is a frame file this writer's users make (`camera_N.png`, `view_N.png`)
/// or the index: what a new run may clear from an old run's `frames/`.
pub fn is_frame_output(name: &str) -> bool {
    name == "index.csv"
        || ["camera_", "view_"].iter().any(|p| {
            name.strip_prefix(p)
                .and_then(|r| r.strip_suffix(".png"))
                .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
        })
}

/// Write `dir/index.csv` (`frame,step`) listing only the frames of `entries`
/// (frame index, step) of which a camera or view file is in `written`.
pub fn write_index(
    dir: &Path,
    entries: &[(usize, usize)],
    written: &BTreeSet<String>,
) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["frame", "step"])?;
    for &(frame, step) in entries {
        let on_disk = ["camera", "view"]
            .iter()
            .any(|p| written.contains(&format!("{p}_{frame:05}.png")));
        if on_disk {
            w.write_record([frame.to_string(), step.to_string()])?;
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| io::Error::other(e.to_string()))?;
    crate::io::write_atomic(&dir.join("index.csv"), &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_lists_only_frames_written() {
        let dir = tempfile::tempdir().unwrap();
        let w = FrameWriter::new(dir.path()).unwrap();
        w.submit("camera_00000.png".into(), RgbImage::new(4, 4));
        w.submit("camera_00001.png".into(), RgbImage::new(4, 4));
        let names = w.finish_with_names().unwrap();
        assert_eq!(names.len(), 2);
        write_index(dir.path(), &[(0, 1), (1, 2), (2, 3)], &names).unwrap();
        let text = std::fs::read_to_string(dir.path().join("index.csv")).unwrap();
        assert_eq!(text, "frame,step\n0,1\n1,2\n");
        assert!(is_frame_output("view_00012.png") && is_frame_output("index.csv"));
        assert!(!is_frame_output("view_.png") && !is_frame_output("camera_1.jpg"));
    }
}

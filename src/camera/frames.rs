//! Writing frames off the simulation thread.
//!
//! PNG encoding of a noisy 640 × 480 frame costs milliseconds, longer than a
//! simulation step, so [`FrameWriter`] hands frames through a bounded channel
//! (back-pressure instead of unbounded memory) to two worker threads. Each
//! frame is encoded with fast deflate and the `Sub` filter, written to a
//! hidden temporary name in the same directory, then renamed into place, so a
//! reader never sees a half-written PNG. The first error is kept and returned
//! by [`FrameWriter::finish`]; later frames still get attempted.

use image::RgbImage;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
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
    written: Arc<AtomicUsize>,
    error: Arc<Mutex<Option<io::Error>>>,
}

impl FrameWriter {
    /// Create `dir` (and parents) and start the workers.
    pub fn new(dir: &Path) -> io::Result<FrameWriter> {
        std::fs::create_dir_all(dir)?;
        let (tx, rx) = sync_channel::<Job>(QUEUE);
        let rx = Arc::new(Mutex::new(rx));
        let written = Arc::new(AtomicUsize::new(0));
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
    pub fn finish(mut self) -> io::Result<usize> {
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
            Ok(None) => Ok(self.written.load(Ordering::SeqCst)),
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
    written: &AtomicUsize,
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
                written.fetch_add(1, Ordering::SeqCst);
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

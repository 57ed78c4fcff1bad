//! The frame recorder: camera and view PNGs of a run, and `frames/index.csv`.
//!
//! The step loop hands it one [`FrameInput`] per step; it decides (from
//! `[output] frames` and `every`) what to write, draws the view overlay and
//! caption, queues the PNGs on the asynchronous [`FrameWriter`], and writes the
//! frame → step index last, listing only the frames that were written.

use crate::camera::{self, Camera, FrameWriter, ViewOverlay};
use crate::model::Pose;
use crate::scenario::FramesKind;
use image::RgbImage;
use std::path::{Path, PathBuf};

/// What one step contributes to the frames.
pub struct FrameInput<'a> {
    pub step: usize,
    pub t: f64,
    /// The camera frame (what perception saw); `None` when it was dropped.
    pub frame: Option<&'a RgbImage>,
    pub true_pose: Pose,
    pub measured: Option<Pose>,
    pub estimate: Pose,
    /// Filled only when [`FrameRecorder::wants_view`] said so (they are costly to copy).
    pub particles: &'a [Pose],
    pub path: &'a [[f64; 2]],
    pub fault_declared: bool,
    pub fault_active: bool,
    /// Caption lines under the title (status, scores).
    pub caption: &'a [String],
    /// The slip map as it stands ([`super::slipmap::SlipMap::risk_view`]), filled only
    /// for view frames, each cell `cell` m square.
    pub slip: &'a [([f64; 2], f64, bool)],
    pub cell: f64,
}

/// Writes a run's frames (see the module docs).
pub struct FrameRecorder {
    writer: FrameWriter,
    dir: PathBuf,
    raw: bool,
    view: bool,
    every: usize,
    title: String,
    next: usize,
    /// (frame number, step) of every frame queued.
    index: Vec<(usize, usize)>,
}

impl FrameRecorder {
    /// A recorder into `out/frames/`, or `None` when `kind` writes no frames.
    pub fn new(
        kind: FramesKind,
        out: &Path,
        every: usize,
        title: &str,
    ) -> Result<Option<FrameRecorder>, String> {
        if kind == FramesKind::None {
            return Ok(None);
        }
        let dir = out.join("frames");
        let writer = FrameWriter::new(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(Some(FrameRecorder {
            writer,
            dir,
            raw: matches!(kind, FramesKind::Camera | FramesKind::Both),
            view: matches!(kind, FramesKind::View | FramesKind::Both),
            every: every.max(1),
            title: title.to_string(),
            next: 0,
            index: Vec::new(),
        }))
    }

    /// Whether step `k` gets a view frame (the loop then copies out the particles).
    pub fn wants_view(&self, k: usize) -> bool {
        self.view && k.is_multiple_of(self.every)
    }

    /// Record step `f.step`.
    pub fn record(&mut self, cam: &Camera, f: &FrameInput) -> Result<(), String> {
        if !f.step.is_multiple_of(self.every) {
            return Ok(());
        }
        let n = self.next;
        if self.raw
            && let Some(frame) = f.frame
        {
            self.writer
                .submit(format!("camera_{n:05}.png"), frame.clone());
        }
        if self.view {
            let base = f
                .frame
                .cloned()
                .unwrap_or_else(|| cam.render_clean_at(f.true_pose, f.t));
            let mut base = base;
            tint_slip_map(&mut base, cam.model(), f.slip, f.cell);
            let overlay = ViewOverlay {
                true_pose: f.true_pose,
                measured: f.measured,
                estimate: Some(f.estimate),
                particles: f.particles,
                path: f.path,
                fault_declared: f.fault_declared,
                fault_active: f.fault_active,
            };
            let mut img = camera::annotate(&base, cam.model(), &overlay);
            let mut lines = vec![format!("{}  t = {:.1} s  step {}", self.title, f.t, f.step)];
            lines.extend(f.caption.iter().cloned());
            super::plots::caption(&mut img, &lines).map_err(|e| format!("view frame: {e}"))?;
            self.writer.submit(format!("view_{n:05}.png"), img);
        }
        if self.raw || self.view {
            self.index.push((n, f.step));
            self.next += 1;
        }
        Ok(())
    }

    /// Wait for every frame, then write `frames/index.csv` (last, and listing only the
    /// frames that are on disk). Frames written.
    pub fn finish(self) -> Result<usize, String> {
        let names = self
            .writer
            .finish_with_names()
            .map_err(|e| format!("writing frames: {e}"))?;
        crate::camera::frames::write_index(&self.dir, &self.index, &names)
            .map_err(|e| format!("{}: {e}", self.dir.join("index.csv").display()))?;
        Ok(names.len())
    }
}

/// Tint the slip map's cells on a view frame, red as deep as their risk (the map grows
/// frame by frame as the robot learns).
fn tint_slip_map(
    img: &mut RgbImage,
    model: &camera::CameraModel,
    cells: &[([f64; 2], f64, bool)],
    cell: f64,
) {
    let (w, h) = img.dimensions();
    for (c, risk, slippery) in cells {
        let a = model.world_to_pixel(c[0] - cell / 2.0, c[1] + cell / 2.0);
        let b = model.world_to_pixel(c[0] + cell / 2.0, c[1] - cell / 2.0);
        let alpha = if *slippery { 0.6 } else { 0.2 + 0.3 * risk };
        let (u0, v0) = (a[0].floor().max(0.0) as u32, a[1].floor().max(0.0) as u32);
        let (u1, v1) = (
            (b[0].ceil().max(0.0) as u32).min(w),
            (b[1].ceil().max(0.0) as u32).min(h),
        );
        for v in v0..v1 {
            for u in u0..u1 {
                let p = img.get_pixel_mut(u, v);
                for (ch, target) in p.0.iter_mut().zip([230.0, 30.0, 30.0]) {
                    *ch = (f64::from(*ch) * (1.0 - alpha) + target * alpha).round() as u8;
                }
            }
        }
    }
}

//! The MCAP writer: registers the Foxglove schemas and channels, takes one
//! [`StepView`] per control step and [`Event`]s as they happen, and writes
//! `run.mcap` atomically (a temporary name, renamed by [`McapLog::finish`];
//! dropped unfinished, the temporary file is removed).
//!
//! Messages are serialised on the caller's thread and handed, in order, to one
//! writer thread; camera frames go to [`ENCODERS`] PNG threads, and the writer
//! waits for each frame's bytes in its place in the order. The heavy part
//! (PNG, I/O) overlaps the simulation, and the file is still deterministic
//! (one writer, one order).

use super::msg::{self, Time, ns};
use super::scene::{self, CAMERA_FRAME, MAP_FRAME, ROBOT_FRAME};
use super::schemas::{self, SchemaDef};
use crate::camera::CameraModel;
use crate::model::Pose;
use crate::world::{OccupancyGrid, World};
use image::RgbImage;
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Every channel: topic and schema name. Message encoding `json`, schema
/// encoding `jsonschema` for all of them.
pub const TOPICS: [(&str, &str); 13] = [
    ("/camera/image", "foxglove.CompressedImage"),
    ("/camera/annotations", "foxglove.ImageAnnotations"),
    ("/robot/true_pose", "foxglove.PoseInFrame"),
    ("/robot/estimate", "foxglove.PoseInFrame"),
    ("/robot/measured", "foxglove.PoseInFrame"),
    ("/tf", "foxglove.FrameTransform"),
    ("/filter/particles", "foxglove.PointCloud"),
    ("/map", "foxglove.Grid"),
    ("/plan/path", "foxglove.SceneUpdate"),
    ("/floor/zones", "foxglove.SceneUpdate"),
    ("/detector", "slipwatch.Detector"),
    ("/events", "foxglove.Log"),
    ("/slip_map", "foxglove.Grid"),
];

/// Indices into [`TOPICS`].
#[derive(Clone, Copy)]
enum Topic {
    Image = 0,
    Annotations,
    TruePose,
    Estimate,
    Measured,
    Tf,
    Particles,
    Map,
    Path,
    Zones,
    Detector,
    Events,
    SlipMap,
}

/// What stays fixed for the run.
pub struct Scene<'a> {
    /// Scenario name and seed (file metadata).
    pub name: &'a str,
    pub seed: u64,
    pub world: &'a World,
    /// The planned path at the start.
    pub path: &'a [[f64; 2]],
    pub camera: &'a CameraModel,
    /// Log camera frames and particles every n-th step (`output.every`).
    pub every: usize,
    /// How frames are stored (`output.mcap_image`).
    pub image: FrameCodec,
}

/// The encoding of `/camera/image` frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameCodec {
    Png,
    Jpeg { quality: u8 },
}

impl FrameCodec {
    /// `foxglove.CompressedImage.format` (and `sensor_msgs/CompressedImage.format`).
    pub(crate) fn format(self) -> &'static str {
        match self {
            FrameCodec::Png => "png",
            FrameCodec::Jpeg { .. } => "jpeg",
        }
    }

    pub(crate) fn encode(self, img: &RgbImage, out: &mut Vec<u8>) -> image::ImageResult<()> {
        match self {
            FrameCodec::Png => encode_png(img, out),
            FrameCodec::Jpeg { quality } => {
                out.clear();
                let mut enc = jpeg_encoder::Encoder::new(&mut *out, quality.clamp(1, 100));
                // 4:2:0, as cameras and browsers do: half the bytes of 4:4:4.
                enc.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_0);
                let (w, h) = (img.width(), img.height());
                let too_big = |_| {
                    image::ImageError::Limits(image::error::LimitError::from_kind(
                        image::error::LimitErrorKind::DimensionError,
                    ))
                };
                let (w, h) = (
                    u16::try_from(w).map_err(too_big)?,
                    u16::try_from(h).map_err(too_big)?,
                );
                enc.encode(img.as_raw(), w, h, jpeg_encoder::ColorType::Rgb)
                    .map_err(|e| image::ImageError::IoError(std::io::Error::other(e.to_string())))
            }
        }
    }
}

/// One control step, as the step loop hands it over.
pub struct StepView<'a> {
    /// 1-based step; its time `t` = step · dt.
    pub step: usize,
    pub t: f64,
    /// Ground truth (for the viewer only).
    pub true_pose: Pose,
    /// Perception's pose from this step's frame, if any.
    pub measured: Option<Pose>,
    pub estimate: Pose,
    /// The particle cloud after this step (may be empty on steps that
    /// [`McapLog::logs_frame`] says are not logged).
    pub particles: &'a [Pose],
    /// The camera frame the filter saw (`None` = dropped).
    pub frame: Option<&'a RgbImage>,
    pub score: f64,
    pub threshold: f64,
    pub nis: Option<f64>,
    pub n_eff: f64,
    /// The detector's latched alarm.
    pub alarm: bool,
    /// A fault or slippery floor is acting (ground truth).
    pub fault_active: bool,
}

/// `foxglove.LogLevel`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info = 2,
    Warning = 3,
    Error = 4,
}

/// Something that happened: `kind` is a short name (`detected`, `diagnosed`,
/// `halted`, `relocked`, `replanned`, `gave_up`, `goal_reached` …) written as
/// the log's `name`, so Foxglove's Log panel can filter by it.
#[derive(Clone, Debug)]
pub struct Event<'a> {
    pub t: f64,
    pub kind: &'a str,
    pub level: Level,
    pub message: String,
}

/// A failure to write the log, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {msg}", path.display())]
pub struct LogError {
    pub path: PathBuf,
    pub msg: String,
}

/// What [`McapLog::finish`] reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct LogStats {
    pub messages: u64,
    pub camera_frames: u64,
    /// Bytes of the finished file.
    pub bytes: u64,
    /// Time spent PNG-encoding frames, summed over the encoder threads.
    pub png_time: Duration,
}

/// PNG encoder threads (a noisy frame takes ~10 ms, several simulation steps).
pub const ENCODERS: usize = 2;

/// An encoded `/camera/image` message and the time its PNG took.
type Encoded = Result<(Vec<u8>, Duration), String>;

enum Job {
    Json {
        topic: Topic,
        ns: u64,
        data: Vec<u8>,
    },
    /// A frame being encoded; its message arrives on the receiver.
    Png { ns: u64, encoded: Receiver<Encoded> },
}

type McapWriter = mcap::Writer<BufWriter<File>>;
type PngJob = (u64, RgbImage, SyncSender<Encoded>);

struct Worker {
    tx: SyncSender<Job>,
    handle: JoinHandle<Result<(McapWriter, LogStats), String>>,
    png_tx: SyncSender<PngJob>,
    encoders: Vec<JoinHandle<()>>,
}

impl Worker {
    /// Stop the encoders and the writer; the writer's result.
    fn close(self) -> Result<(McapWriter, LogStats), String> {
        drop(self.png_tx);
        drop(self.tx);
        for e in self.encoders {
            let _ = e.join();
        }
        self.handle
            .join()
            .map_err(|_| "the writer thread panicked".to_string())?
    }
}

/// The open log; see the module doc.
pub struct McapLog {
    path: PathBuf,
    tmp: PathBuf,
    worker: Option<Worker>,
    camera: CameraModel,
    plan: Vec<[f64; 2]>,
    every: usize,
    last_ns: u64,
    /// The temporary file became `path`.
    renamed: bool,
}

impl McapLog {
    /// Open `path` (written as a temporary file until [`McapLog::finish`]) and
    /// log the static scene at t = 0: the map, the slip zones and the plan.
    pub fn create(path: &Path, scene: &Scene) -> Result<McapLog, LogError> {
        let tmp = crate::io::temp_name(path);
        let err = |e: &dyn std::fmt::Display| LogError {
            path: path.to_path_buf(),
            msg: e.to_string(),
        };
        let file = File::create(&tmp).map_err(|e| err(&e))?;
        let opened = (|| -> mcap::McapResult<(McapWriter, [u16; TOPICS.len()])> {
            // One compression thread: the same bytes on every machine and run.
            let mut w = mcap::WriteOptions::new()
                .compression(Some(mcap::Compression::Zstd))
                .compression_threads(0)
                .create(BufWriter::new(file))?;
            let defs = [
                schemas::compressed_image(),
                schemas::image_annotations(),
                schemas::pose_in_frame(),
                schemas::frame_transform(),
                schemas::point_cloud(),
                schemas::grid(),
                schemas::scene_update(),
                schemas::detector(),
                schemas::log(),
            ];
            let mut channels = [0u16; TOPICS.len()];
            for (i, (topic, schema)) in TOPICS.iter().enumerate() {
                let def: &SchemaDef = defs
                    .iter()
                    .find(|d| d.name == *schema)
                    .expect("every topic's schema is defined");
                let text = serde_json::to_vec(&def.json).expect("a JSON value serialises");
                let sid = w.add_schema(def.name, "jsonschema", &text)?;
                channels[i] = w.add_channel(sid, topic, "json", &BTreeMap::new())?;
            }
            let meta = BTreeMap::from([
                ("scenario".to_string(), scene.name.to_string()),
                ("seed".to_string(), scene.seed.to_string()),
                ("frame".to_string(), MAP_FRAME.to_string()),
            ]);
            w.write_metadata(&Metadata {
                name: "slipwatch".into(),
                metadata: meta,
            })?;
            Ok((w, channels))
        })();
        let (writer, channels) = match opened {
            Ok(v) => v,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(err(&super::error_chain(&e)));
            }
        };
        // A few steps of slack: the loop runs ahead while frames are encoded.
        let (tx, rx) = sync_channel(64);
        let (png_tx, png_rx) = sync_channel::<PngJob>(ENCODERS);
        let png_rx = std::sync::Arc::new(std::sync::Mutex::new(png_rx));
        let spawned = (|| -> std::io::Result<_> {
            let mut encoders = Vec::with_capacity(ENCODERS);
            for k in 0..ENCODERS {
                let rx = png_rx.clone();
                let codec = scene.image;
                encoders.push(
                    std::thread::Builder::new()
                        .name(format!("mcap-png-{k}"))
                        .spawn(move || encode_loop(&rx, codec))?,
                );
            }
            let handle = std::thread::Builder::new()
                .name("mcap-writer".into())
                .spawn(move || write_loop(rx, writer, channels))?;
            Ok((encoders, handle))
        })();
        let (encoders, handle) = spawned.map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            err(&e)
        })?;
        let mut log = McapLog {
            path: path.to_path_buf(),
            tmp,
            worker: Some(Worker {
                tx,
                handle,
                png_tx,
                encoders,
            }),
            camera: scene.camera.clone(),
            plan: scene.path.to_vec(),
            every: scene.every.max(1),
            last_ns: 0,
            renamed: false,
        };
        let t0 = Time::from_ns(0);
        log.json(Topic::Map, 0, &scene::map_grid(&scene.world.grid, t0))?;
        log.zones(0.0, scene.world)?;
        log.path(0.0, scene.path)?;
        Ok(log)
    }

    /// Whether step `step` logs a camera frame and the particles (every
    /// `output.every`-th step), so the loop can skip collecting particles otherwise.
    pub fn logs_frame(&self, step: usize) -> bool {
        step.is_multiple_of(self.every)
    }

    /// Log one step: poses and `/tf` and the detector every step; the camera
    /// frame, its overlays and the particles on [`McapLog::logs_frame`] steps.
    pub fn step(&mut self, v: &StepView) -> Result<(), LogError> {
        let t = self.stamp(v.t);
        let time = Time::from_ns(t);
        let pose = |p: Pose| msg::PoseInFrame {
            timestamp: time,
            frame_id: MAP_FRAME,
            pose: msg::Pose::planar(p.x, p.y, 0.0, p.theta),
        };
        self.json(Topic::TruePose, t, &pose(v.true_pose))?;
        self.json(Topic::Estimate, t, &pose(v.estimate))?;
        if let Some(m) = v.measured {
            self.json(Topic::Measured, t, &pose(m))?;
        }
        let body = msg::Pose::planar(v.true_pose.x, v.true_pose.y, 0.0, v.true_pose.theta);
        self.json(
            Topic::Tf,
            t,
            &msg::FrameTransform {
                timestamp: time,
                parent_frame_id: MAP_FRAME,
                child_frame_id: ROBOT_FRAME,
                translation: body.position,
                rotation: body.orientation,
            },
        )?;
        self.json(
            Topic::Detector,
            t,
            &msg::Detector {
                timestamp: time,
                step: v.step as u64,
                score: v.score,
                threshold: v.threshold,
                nis: v.nis,
                n_eff: v.n_eff,
                alarm: v.alarm,
                fault_active: v.fault_active,
                error_m: v.estimate.distance(&v.true_pose),
            },
        )?;
        if !self.logs_frame(v.step) {
            return Ok(());
        }
        if !v.particles.is_empty() {
            self.json(
                Topic::Particles,
                t,
                &scene::particle_cloud(v.particles, time),
            )?;
        }
        if let Some(frame) = v.frame {
            let (done, encoded) = sync_channel(1);
            let queued = match &self.worker {
                Some(w) => w.png_tx.send((t, frame.clone(), done)).is_ok(),
                None => false,
            };
            if !queued {
                return Err(self.error("the PNG encoders stopped".into()));
            }
            self.send(Job::Png { ns: t, encoded })?;
            let caption = format!(
                "t = {:.1} s  step {}   score {:.2} / {:.2}   N_eff {:.0}{}",
                v.t,
                v.step,
                v.score,
                v.threshold,
                v.n_eff,
                if v.alarm { "   FAULT DECLARED" } else { "" }
            );
            let overlay = scene::Overlay {
                true_pose: v.true_pose,
                measured: v.measured,
                estimate: v.estimate,
                particles: v.particles,
                path: &self.plan,
                caption,
                alarm: v.alarm,
            };
            let ann = scene::image_annotations(&self.camera, &overlay, time);
            self.json(Topic::Annotations, t, &ann)?;
        }
        Ok(())
    }

    /// Log an event on `/events` (stamped no earlier than the last message).
    pub fn event(&mut self, e: &Event) -> Result<(), LogError> {
        let t = self.stamp(e.t);
        let log = msg::Log {
            timestamp: Time::from_ns(t),
            level: e.level as u8,
            message: &e.message,
            name: e.kind,
            file: "",
            line: 0,
        };
        self.json(Topic::Events, t, &log)
    }

    /// A new planned path (after replanning) replaces the old one, here and on
    /// later camera overlays.
    pub fn path(&mut self, t: f64, path: &[[f64; 2]]) -> Result<(), LogError> {
        let t = self.stamp(t);
        self.plan = path.to_vec();
        self.json(Topic::Path, t, &scene::path_update(path, Time::from_ns(t)))
    }

    /// The slip map as it stands (`/slip_map`, a grid of P(slippery) in percent, −1
    /// where nothing is known), replacing the earlier one.
    pub fn slip_map(&mut self, t: f64, grid: &OccupancyGrid) -> Result<(), LogError> {
        let t = self.stamp(t);
        self.json(Topic::SlipMap, t, &scene::map_grid(grid, Time::from_ns(t)))
    }

    /// Re-send the slip zones and the planner's avoided zones of `world`
    /// (e.g. after a learned zone was added), replacing the earlier set.
    pub fn zones(&mut self, t: f64, world: &World) -> Result<(), LogError> {
        let t = self.stamp(t);
        let update = scene::zones_update(&world.friction, &world.avoid, Time::from_ns(t));
        self.json(Topic::Zones, t, &update)
    }

    /// Flush, write the summary and index, and rename to the final name.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        let worker = self.worker.take().expect("finish runs once");
        let result = worker.close().and_then(|(mut w, stats)| {
            w.finish().map_err(|e| super::error_chain(&e))?;
            let mut buf = w.into_inner();
            buf.flush().map_err(|e| super::error_chain(&e))?;
            Ok(stats)
        });
        // A failed finish (a full disk) removes its temporary file, keeping the error.
        let mut stats = result.map_err(|msg| {
            let _ = std::fs::remove_file(&self.tmp);
            self.error(msg)
        })?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| self.error(e.to_string()))?;
        self.renamed = true;
        stats.bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        Ok(stats)
    }

    fn error(&self, msg: String) -> LogError {
        LogError {
            path: self.path.clone(),
            msg,
        }
    }

    /// Log time for simulated time `t`: never before the last message, so the
    /// file's log times are monotonic even if an event arrives late.
    fn stamp(&mut self, t: f64) -> u64 {
        self.last_ns = self.last_ns.max(ns(t));
        self.last_ns
    }

    fn json<T: Serialize>(&mut self, topic: Topic, ns: u64, m: &T) -> Result<(), LogError> {
        let data = serde_json::to_vec(m).map_err(|e| self.error(e.to_string()))?;
        self.send(Job::Json { topic, ns, data })
    }

    fn send(&mut self, job: Job) -> Result<(), LogError> {
        let Some(w) = &self.worker else {
            return Err(self.error("the log was already closed".into()));
        };
        if w.tx.send(job).is_ok() {
            return Ok(());
        }
        // The writer thread stopped on an error: report it.
        let w = self.worker.take().expect("checked above");
        let msg = match w.close() {
            Err(msg) => msg,
            Ok(_) => "the writer thread stopped early".into(),
        };
        Err(self.error(msg))
    }
}

impl Drop for McapLog {
    /// An unfinished log (an error, an early return) leaves no temporary file behind.
    fn drop(&mut self) {
        if let Some(w) = self.worker.take() {
            let _ = w.close();
        }
        if !self.renamed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// An encoder thread: frame → PNG or JPEG → `/camera/image` JSON, sent back to the writer.
fn encode_loop(rx: &std::sync::Mutex<Receiver<PngJob>>, codec: FrameCodec) {
    let mut png = Vec::new();
    loop {
        let job = match rx.lock() {
            Ok(rx) => rx.recv(),
            Err(_) => return,
        };
        let Ok((ns, frame, done)) = job else {
            return;
        };
        let start = Instant::now();
        let encoded = codec
            .encode(&frame, &mut png)
            .map_err(|e| format!("{} frame: {e}", codec.format()))
            .and_then(|()| {
                let img = msg::CompressedImage {
                    timestamp: Time::from_ns(ns),
                    frame_id: CAMERA_FRAME,
                    data: msg::b64(&png),
                    format: codec.format(),
                };
                serde_json::to_vec(&img).map_err(|e| e.to_string())
            })
            .map(|data| (data, start.elapsed()));
        // The writer may have stopped on an error; nothing to do then.
        let _ = done.send(encoded);
    }
}

/// The writer thread: number messages per channel, write, in arrival order.
fn write_loop(
    rx: Receiver<Job>,
    mut w: McapWriter,
    channels: [u16; TOPICS.len()],
) -> Result<(McapWriter, LogStats), String> {
    let mut seq = [0u32; TOPICS.len()];
    let mut stats = LogStats::default();
    for job in rx {
        let (topic, ns, data) = match job {
            Job::Json { topic, ns, data } => (topic, ns, data),
            Job::Png { ns, encoded } => {
                let (data, took) = encoded
                    .recv()
                    .map_err(|_| "a PNG encoder stopped".to_string())??;
                stats.png_time += took;
                stats.camera_frames += 1;
                (Topic::Image, ns, data)
            }
        };
        let i = topic as usize;
        let header = MessageHeader {
            channel_id: channels[i],
            sequence: seq[i],
            log_time: ns,
            publish_time: ns,
        };
        seq[i] += 1;
        w.write_to_known_channel(&header, &data)
            .map_err(|e| super::error_chain(&e))?;
        stats.messages += 1;
    }
    Ok((w, stats))
}

/// PNG with fast compression, as the frame writer does.
fn encode_png(img: &RgbImage, out: &mut Vec<u8>) -> image::ImageResult<()> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    out.clear();
    PngEncoder::new_with_quality(&mut *out, CompressionType::Fast, FilterType::Sub).write_image(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Camera;
    use crate::scenario::{LoadedScenario, validate};

    fn with_log<R>(f: impl FnOnce(McapLog, &Path) -> R) -> R {
        let ls = LoadedScenario::embedded_default();
        let (world, _) = validate::validate(&ls).unwrap();
        let cam = Camera::try_new(&ls.scenario, &world).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let log = McapLog::create(
            &path,
            &Scene {
                name: "t",
                seed: 1,
                world: &world,
                path: &[[1.0, 1.0], [2.0, 2.0]],
                camera: cam.model(),
                every: 2,
                image: FrameCodec::Png,
            },
        )
        .unwrap();
        f(log, dir.path())
    }

    fn view(step: usize) -> StepView<'static> {
        StepView {
            step,
            t: step as f64 * 0.1,
            true_pose: Pose::new(1.0, 1.0, 0.0),
            measured: None,
            estimate: Pose::new(1.0, 1.0, 0.0),
            particles: &[],
            frame: None,
            score: 0.0,
            threshold: 1.0,
            nis: None,
            n_eff: 1.0,
            alarm: false,
            fault_active: false,
        }
    }

    #[test]
    fn unfinished_log_leaves_no_file() {
        with_log(|mut log, dir| {
            log.step(&view(1)).unwrap();
            drop(log);
            assert_eq!(std::fs::read_dir(dir).unwrap().count(), 0);
        });
    }

    #[test]
    fn late_event_is_stamped_at_the_last_message_and_cadence_follows_every() {
        with_log(|mut log, dir| {
            assert!(!log.logs_frame(1) && log.logs_frame(2));
            log.step(&view(5)).unwrap();
            log.event(&Event {
                t: 0.2,
                kind: "late",
                level: Level::Info,
                message: "x".into(),
            })
            .unwrap();
            let stats = log.finish().unwrap();
            // map, zones, path, then 2 poses + tf + detector, then the event.
            assert_eq!(stats.messages, 3 + 4 + 1);
            let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
            let times: Vec<u64> = mcap::MessageStream::new(&bytes)
                .unwrap()
                .map(|m| m.unwrap().log_time)
                .collect();
            assert_eq!(times.last(), Some(&500_000_000));
            assert_eq!(stats.bytes, bytes.len() as u64);
        });
    }
}

//! Viewer logs: `run.mcap` for Foxglove (`run --log mcap`, `[output] mcap = true`).
//!
//! A run is written as an MCAP file with Foxglove's message schemas, JSON-encoded
//! (schema encoding `jsonschema`, message encoding `json`: what Foxglove and the
//! Python/Rust `mcap` readers decode without generated code). Log time is the
//! simulated time in nanoseconds. Channels ([`TOPICS`]):
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/camera/image` | `foxglove.CompressedImage` (PNG) | every `output.every`-th step with a frame |
//! | `/camera/annotations` | `foxglove.ImageAnnotations` | with each image: truth, measurement, estimate, particles, path, caption |
//! | `/robot/true_pose`, `/robot/estimate` | `foxglove.PoseInFrame` | every step |
//! | `/robot/measured` | `foxglove.PoseInFrame` | steps where perception found the robot |
//! | `/tf` | `foxglove.FrameTransform` | every step: `map` → `robot` (true pose) |
//! | `/filter/particles` | `foxglove.PointCloud` | every `output.every`-th step (≤ 4096 points) |
//! | `/map` | `foxglove.Grid` | once, t = 0 (`int8` field `occupancy`) |
//! | `/plan/path` | `foxglove.SceneUpdate` | t = 0 and on each replan |
//! | `/floor/zones` | `foxglove.SceneUpdate` | t = 0 and when the avoided zones change |
//! | `/detector` | `slipwatch.Detector` (score, threshold, NIS, N_eff, alarm …) | every step |
//! | `/events` | `foxglove.Log` | detected, diagnosed, halted, replanned, … (`name` = kind) |
//!
//! The step loop drives it with four calls: [`McapLog::create`] with the
//! static [`Scene`], [`McapLog::step`] with a [`StepView`] once per step,
//! [`McapLog::event`] when something happens ([`McapLog::path`] /
//! [`McapLog::zones`] after a replan), and [`McapLog::finish`].
//! `assets/foxglove_layout.json` is a Foxglove layout for these topics.

pub mod mcap_log;
pub mod msg;
pub mod scene;
pub mod schemas;

pub use mcap_log::{
    Event, FrameCodec, Level, LogError, LogStats, McapLog, Scene, StepView, TOPICS,
};

/// The file name of the log in a run's output folder.
pub const FILE_NAME: &str = "run.mcap";

//! Viewer logs: `run.mcap` for Foxglove (`run --log mcap`, `[output] mcap = true`), or in
//! ROS 2's form for `ros2 bag`, rviz2 and ROS 2 nodes (`run --log ros2`,
//! `[output] mcap_profile = "ros2"`: [`ros2`]).
//!
//! A run is written as an MCAP file with Foxglove's message schemas, JSON-encoded
//! (schema encoding `jsonschema`, message encoding `json`: what Foxglove and the
//! Python/Rust `mcap` readers decode without generated code). Log time is the
//! simulated time in nanoseconds. Channels ([`TOPICS`]):
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/camera/image` | `foxglove.CompressedImage` (JPEG, or PNG: `output.mcap_image`) | every `output.every`-th step with a frame |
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
pub mod ros2;
pub mod scene;
pub mod schemas;

pub use ros2::Ros2Log;

/// An error with the causes under it: the `mcap` crate's I/O error says "I/O error from
/// writing …" and keeps the OS's reason ("No space left on device") as its source.
pub(crate) fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let more = c.to_string();
        if !text.contains(&more) {
            text += &format!(": {more}");
        }
        cause = c.source();
    }
    text
}

pub use mcap_log::{
    Event, FrameCodec, Level, LogError, LogStats, McapLog, Scene, StepView, TOPICS,
};

/// A run's viewer log in either form: Foxglove's schemas (JSON) or ROS 2's (CDR).
pub enum AnyLog {
    Foxglove(Box<McapLog>),
    Ros2(Box<Ros2Log>),
}

impl AnyLog {
    /// Open the log at `path` in the form `ros2` says.
    pub fn create(path: &std::path::Path, scene: &Scene, ros2: bool) -> Result<AnyLog, LogError> {
        Ok(if ros2 {
            AnyLog::Ros2(Box::new(Ros2Log::create(path, scene)?))
        } else {
            AnyLog::Foxglove(Box::new(McapLog::create(path, scene)?))
        })
    }

    pub fn logs_frame(&self, step: usize) -> bool {
        match self {
            AnyLog::Foxglove(l) => l.logs_frame(step),
            AnyLog::Ros2(l) => l.logs_frame(step),
        }
    }

    pub fn step(&mut self, v: &StepView) -> Result<(), LogError> {
        match self {
            AnyLog::Foxglove(l) => l.step(v),
            AnyLog::Ros2(l) => l.step(v),
        }
    }

    pub fn event(&mut self, e: &Event) -> Result<(), LogError> {
        match self {
            AnyLog::Foxglove(l) => l.event(e),
            AnyLog::Ros2(l) => l.event(e),
        }
    }

    pub fn path(&mut self, t: f64, path: &[[f64; 2]]) -> Result<(), LogError> {
        match self {
            AnyLog::Foxglove(l) => l.path(t, path),
            AnyLog::Ros2(l) => l.path(t, path),
        }
    }

    pub fn zones(&mut self, t: f64, world: &crate::world::World) -> Result<(), LogError> {
        match self {
            AnyLog::Foxglove(l) => l.zones(t, world),
            AnyLog::Ros2(l) => l.zones(t, world),
        }
    }

    /// The slip map as it stands, as a grid of map_server values.
    pub fn slip_map(&mut self, t: f64, grid: &crate::world::OccupancyGrid) -> Result<(), LogError> {
        match self {
            AnyLog::Foxglove(l) => l.slip_map(t, grid),
            AnyLog::Ros2(l) => l.slip_map(t, grid),
        }
    }

    pub fn finish(self) -> Result<LogStats, LogError> {
        match self {
            AnyLog::Foxglove(l) => l.finish(),
            AnyLog::Ros2(l) => l.finish(),
        }
    }
}

/// The file name of the log in a run's output folder.
pub const FILE_NAME: &str = "run.mcap";

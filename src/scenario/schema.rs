//! The scenario file schema: every key a scenario may hold, with its default
//! (docs/FORMATS.md lists them with the reason for each value).
//!
//! This file is the one place where defaults are documented. Every table
//! rejects unknown keys (`deny_unknown_fields`) so a typo is an error that
//! names the key instead of a silently ignored setting.

use schemars::JsonSchema;
use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

/// A whole scenario (`scenario.toml`). Only `name`, `[map]` and
/// `task.start` / `task.goal` are required.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The file format this scenario is written in: absent means the current one
    /// ([`FORMAT_VERSION`]); a newer number is refused, naming the version this build reads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format_version: Option<u32>,
    /// Output folder name: `out/<name>/`.
    pub name: String,
    /// Root of every RNG stream. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Control, camera and filter period \[s\]. Default 0.1 (the paper).
    #[serde(default = "d_dt")]
    pub dt: f64,
    /// Simulated time limit \[s\]. Default 60.
    #[serde(default = "d_duration")]
    pub duration: f64,
    /// Physics substeps per second. Default 500.
    #[serde(default = "d_physics_hz")]
    pub physics_hz: u32,
    pub map: MapSpec,
    #[serde(default)]
    pub robot: RobotParams,
    pub task: Task,
    #[serde(default)]
    pub planner: PlannerParams,
    #[serde(default)]
    pub floor: FloorSpec,
    /// Zero or more faults; they may overlap.
    #[serde(default, rename = "fault")]
    pub faults: Vec<FaultSpec>,
    #[serde(default)]
    pub camera: CameraParams,
    #[serde(default)]
    pub filter: FilterParams,
    #[serde(default)]
    pub detector: DetectorParams,
    #[serde(default)]
    pub output: OutputParams,
    /// Expectations checked by `slipwatch test`.
    #[serde(default)]
    pub expect: Option<Expect>,
    /// Ranges for `slipwatch sweep`.
    #[serde(default)]
    pub sweep: SweepParams,
}

fn d_dt() -> f64 {
    0.1
}
fn d_duration() -> f64 {
    60.0
}
fn d_physics_hz() -> u32 {
    500
}

/// `[map]`: either `yaml` (a ROS map_server YAML) or the inline form
/// (`image` + `resolution` + `origin`, optional thresholds).
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// map_server YAML, relative to the scenario file.
    pub yaml: Option<PathBuf>,
    /// Inline form: image relative to the scenario file.
    pub image: Option<PathBuf>,
    /// Inline form: metres per cell.
    pub resolution: Option<f64>,
    /// Inline form: world pose of the lower-left pixel [x, y, yaw]. Default [0, 0, 0].
    #[serde(default, deserialize_with = "exact::opt")]
    pub origin: Option<[f64; 3]>,
    /// Inline form: invert the image. Default false.
    pub negate: Option<bool>,
    /// Inline form. Default 0.65.
    pub occupied_thresh: Option<f64>,
    /// Inline form. Default 0.25.
    pub free_thresh: Option<f64>,
    /// Inline form: trinary | scale | raw. Default trinary.
    pub mode: Option<MapMode>,
    /// How unknown cells count for physics and planning. Default occupied.
    #[serde(default)]
    pub unknown: UnknownAs,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum MapMode {
    #[default]
    Trinary,
    Scale,
    Raw,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum UnknownAs {
    #[default]
    Occupied,
    Free,
}

/// `[robot]`, paper symbols in brackets.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// \[R\] m. Default 0.05.
    pub wheel_radius: f64,
    /// \[L\] m, centre to wheel. Default 0.15.
    pub half_axle: f64,
    /// \[d\] m, centre of mass ahead of the axle. Default 0.
    pub com_offset: f64,
    /// \[m\] kg. Default 8.
    pub mass: f64,
    /// \[I\] kg m², about the centre of mass. Default 0.12.
    pub inertia: f64,
    /// \[I_w\] kg m². Default 0.002.
    pub wheel_inertia: f64,
    /// Footprint radius for collisions and planning, m. Default 0.22.
    pub radius: f64,
    /// rad/s. Default 12.
    pub max_wheel_speed: f64,
    /// N m per wheel. Default 1.5.
    pub max_torque: f64,
    /// Encoder ticks per revolution, 0 = ideal. Default 2048.
    pub encoder_ticks: u32,
    /// σ of encoder speed measurement noise, rad/s. Default 0.01.
    pub encoder_noise: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            wheel_radius: 0.05,
            half_axle: 0.15,
            com_offset: 0.0,
            mass: 8.0,
            inertia: 0.12,
            wheel_inertia: 0.002,
            radius: 0.22,
            max_wheel_speed: 12.0,
            max_torque: 1.5,
            encoder_ticks: 2048,
            encoder_noise: 0.01,
        }
    }
}

/// `[task]`.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// x, y, θ.
    #[serde(deserialize_with = "exact::array")]
    pub start: [f64; 3],
    /// x, y.
    #[serde(deserialize_with = "exact::array")]
    pub goal: [f64; 2],
    /// m/s. Default 0.5.
    #[serde(default = "d_cruise")]
    pub cruise_speed: f64,
    /// Body acceleration limit of the timed trajectory, m/s². Default 0.5.
    #[serde(default = "d_accel")]
    pub max_accel: f64,
    /// Distance to the goal that counts as reached, m. Default 0.15.
    #[serde(default = "d_goal_tol")]
    pub goal_tolerance: f64,
}
fn d_cruise() -> f64 {
    0.5
}
fn d_accel() -> f64 {
    0.5
}
fn d_goal_tol() -> f64 {
    0.15
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    #[default]
    Prm,
    PrmStar,
}

/// `[planner]`.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerParams {
    /// prm | prm-star. Default prm.
    pub kind: PlannerKind,
    /// Roadmap size: nodes in free space (up to half of them narrow-passage nodes from
    /// the map's distance transform, the rest uniform samples). Default 500. If start and goal
    /// are still apart at that size the roadmap grows on (narrow-passage samples
    /// too) up to 8 × `samples` before planning fails.
    pub samples: usize,
    /// k nearest neighbours (prm). Default 10.
    pub neighbors: usize,
    /// Extra margin around the footprint, m. Default 0.05.
    pub clearance: f64,
    /// Slip-zone files (relative to the scenario) whose zones the planner treats as
    /// obstacles: what an earlier run learned (`learned_zones.toml`), or known hazards.
    /// They change the route, not the floor. A mask zone's cells with μ below
    /// `floor.friction` are kept out of; an entry may also be a Nav2 keepout mask YAML
    /// (`learned_keepout.yaml`), whose occupied cells are. Default none.
    pub avoid: Vec<PathBuf>,
    /// A slip map saved by an earlier run (`slip_map.yaml`, relative to the scenario) to
    /// start from: the robot plans around what it says from the first step, and goes on
    /// learning. Default none (an empty map).
    pub slip_map: Option<PathBuf>,
    /// Stop growing the roadmap as soon as start and goal are connected (batches of
    /// a tenth of `samples`): faster, but a sparse roadmap gives longer paths.
    /// Default false: the full `samples` budget.
    pub stop_when_connected: bool,
}
impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            kind: PlannerKind::Prm,
            samples: 500,
            neighbors: 10,
            clearance: 0.05,
            avoid: Vec::new(),
            slip_map: None,
            stop_when_connected: false,
        }
    }
}

/// `[floor]`.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FloorSpec {
    /// Nominal μ. Default 0.8.
    pub friction: f64,
    /// Slip-zone files relative to the scenario file.
    pub zones: Vec<PathBuf>,
    /// Inline zones (`[[floor.zone]]`).
    pub zone: Vec<ZoneSpec>,
}
impl Default for FloorSpec {
    fn default() -> Self {
        Self {
            friction: 0.8,
            zones: Vec::new(),
            zone: Vec::new(),
        }
    }
}

/// A slip-zone file: `[[zone]]` tables.
#[derive(Debug, Clone, Deserialize, Serialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ZoneFile {
    /// The file format: absent means the current one ([`FORMAT_VERSION`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub format_version: Option<u32>,
    #[serde(default)]
    pub zone: Vec<ZoneSpec>,
}

/// The scenario and slip-zone file format this build reads and writes. It changes only
/// when a file valid before would mean something else (a key renamed, a unit changed);
/// new keys with defaults do not change it.
pub const FORMAT_VERSION: u32 = 1;

/// `format_version` as written, checked: `None` or [`FORMAT_VERSION`] pass; the error says
/// why another value cannot be read.
pub fn check_format_version(v: Option<u32>) -> Result<(), String> {
    match v {
        None => Ok(()),
        Some(FORMAT_VERSION) => Ok(()),
        Some(v) if v > FORMAT_VERSION => Err(format!(
            "is {v}, newer than this slipwatch ({}) reads (format {FORMAT_VERSION}): \
             upgrade slipwatch, or remove the key to read the file as format {FORMAT_VERSION}",
            env!("CARGO_PKG_VERSION")
        )),
        Some(v) => Err(format!(
            "is {v}; format versions start at 1 and this slipwatch reads {FORMAT_VERSION}"
        )),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ZoneShape {
    #[default]
    Polygon,
    Circle,
    Rect,
    Mask,
}

/// How a mask zone's image becomes μ (`filter`, with `shape = "mask"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum MaskFilter {
    /// A friction mask: μ = `friction_white` at value 0 (white), `friction_black` at 100
    /// (black), linear between.
    #[default]
    Friction,
    /// A Nav2 keepout mask: cells of value 100 (occupied, lethal) are floor of μ `friction`.
    Keepout,
    /// A Nav2 speed mask: limit % = `base` + `multiplier` · value; cells with a limit are
    /// floor of μ `friction` below `speed_below` %, or μ = `friction_full` · (limit / 100)².
    Speed,
}

/// One slip zone. Which geometry keys apply depends on `shape`;
/// validation rejects keys of another shape.
#[derive(Debug, Clone, Default, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ZoneSpec {
    pub name: Option<String>,
    /// μ inside the zone (all shapes but mask).
    pub friction: Option<f64>,
    pub shape: ZoneShape,
    /// polygon: ≥ 3 vertices, not self-intersecting.
    #[serde(default, deserialize_with = "exact::opt_points")]
    pub points: Option<Vec<[f64; 2]>>,
    /// circle.
    #[serde(default, deserialize_with = "exact::opt")]
    pub center: Option<[f64; 2]>,
    /// circle.
    pub radius: Option<f64>,
    /// rect.
    #[serde(default, deserialize_with = "exact::opt")]
    pub min: Option<[f64; 2]>,
    /// rect.
    #[serde(default, deserialize_with = "exact::opt")]
    pub max: Option<[f64; 2]>,
    /// mask: a map_server YAML aligning the mask image, relative to the zone file.
    pub yaml: Option<PathBuf>,
    /// mask: μ where the mask is black.
    pub friction_black: Option<f64>,
    /// mask: μ where the mask is white.
    pub friction_white: Option<f64>,
    /// mask: what the image holds: `friction` (default), a Nav2 `keepout` or `speed` mask.
    pub filter: Option<MaskFilter>,
    /// mask: read the image in this map_server mode instead of the YAML's.
    pub mode: Option<MapMode>,
    /// mask: map_server `occupied_thresh` in place of the YAML's, in \[0, 1\].
    pub occupied_thresh: Option<f64>,
    /// mask: map_server `free_thresh` in place of the YAML's, in \[0, occupied_thresh\].
    pub free_thresh: Option<f64>,
    /// speed mask: the filter-info `base` (limit % = base + multiplier · value). Default 100.
    pub base: Option<f64>,
    /// speed mask: the filter-info `multiplier`. Default −1.
    pub multiplier: Option<f64>,
    /// speed mask: cells whose speed limit is below this percent are floor of μ `friction`.
    pub speed_below: Option<f64>,
    /// speed mask: μ of a cell at a 100 % limit; a cell at p % is μ = friction_full · (p / 100)²
    /// (the inverse of the rule slipwatch's `learned_speed` masks are written by).
    pub friction_full: Option<f64>,
    /// Time window \[s\]; default: always.
    #[serde(default, deserialize_with = "exact::opt")]
    pub active: Option<[f64; 2]>,
    /// Optional slope.
    pub incline: Option<Incline>,
}

/// A slope: heading of the downhill direction and tilt angle \[rad\].
#[derive(Debug, Clone, Copy, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Incline {
    pub direction: f64,
    pub angle: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    Slip,
    Actuator,
    Encoder,
    /// An external force on the body (a shove, a collision with something moving).
    Push,
}

impl FaultKind {
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::Slip => "slip",
            FaultKind::Actuator => "actuator",
            FaultKind::Encoder => "encoder",
            FaultKind::Push => "push",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum WheelSel {
    Left,
    Right,
    #[default]
    Both,
}

impl WheelSel {
    /// Whether wheel `i` (0 = left, 1 = right) is selected.
    pub fn has(self, i: usize) -> bool {
        matches!(
            (self, i),
            (WheelSel::Both, _) | (WheelSel::Left, 0) | (WheelSel::Right, 1)
        )
    }
    pub fn as_str(self) -> &'static str {
        match self {
            WheelSel::Left => "left",
            WheelSel::Right => "right",
            WheelSel::Both => "both",
        }
    }
}

/// A time that is either a number of seconds or `"random"` (drawn from the seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum TimeSpec {
    Fixed(f64),
    #[serde(serialize_with = "ser_random")]
    Random,
}

fn ser_random<S: serde::Serializer>(s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str("random")
}

impl JsonSchema for TimeSpec {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "TimeSpec".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": "Seconds, or \"random\" (drawn from the seed).",
            "anyOf": [{ "type": "number" }, { "const": "random" }]
        })
    }
}

impl<'de> Deserialize<'de> for TimeSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = TimeSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number of seconds or \"random\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<TimeSpec, E> {
                Ok(TimeSpec::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<TimeSpec, E> {
                Ok(TimeSpec::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<TimeSpec, E> {
                Ok(TimeSpec::Fixed(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<TimeSpec, E> {
                if v == "random" {
                    Ok(TimeSpec::Random)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// `[[fault]]`. Parameters of other kinds are rejected by validation.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    pub kind: FaultKind,
    /// left | right | both. Default both.
    #[serde(default)]
    pub wheel: WheelSel,
    /// s, or "random": uniform in `[sweep].onset` (default 20 %–70 % of `duration`).
    pub start: TimeSpec,
    /// s, or "random": uniform in `[sweep].fault_duration` (default 1–4 s).
    pub duration: TimeSpec,
    /// slip: μ under the chosen wheels while active. Default 0.02.
    pub friction: Option<f64>,
    /// actuator: motor torque multiplier. Default 1.
    pub torque_gain: Option<f64>,
    /// actuator: added torque, N m. Default 0.
    pub torque_bias: Option<f64>,
    /// encoder: reading multiplier. Default 1.
    pub speed_gain: Option<f64>,
    /// encoder: added reading, rad/s. Default 0.
    pub speed_bias: Option<f64>,
    /// encoder: reading frozen at its value at fault start. Default false.
    pub stuck: Option<bool>,
    /// push: magnitude of the force on the body's centre of mass while active, N.
    /// Default [`DEFAULT_PUSH_FORCE`].
    pub force: Option<f64>,
    /// push: direction of the force in the robot's frame, rad (0 = forward, π/2 = to the
    /// robot's left). Default π/2 (a shove from the right side).
    pub direction: Option<f64>,
}

impl FaultSpec {
    /// A fault of `kind` on `wheel` over a fixed window, every parameter left to its default.
    pub fn fixed(kind: FaultKind, wheel: WheelSel, start: f64, duration: f64) -> Self {
        FaultSpec {
            kind,
            wheel,
            start: TimeSpec::Fixed(start),
            duration: TimeSpec::Fixed(duration),
            friction: None,
            torque_gain: None,
            torque_bias: None,
            speed_gain: None,
            speed_bias: None,
            stuck: None,
            force: None,
            direction: None,
        }
    }
}

/// Default push magnitude, N: beyond what the tyres' lateral grip holds on the default
/// floor (μ = 0.8, 8 kg: ≈ 63 N), so the body slides.
pub const DEFAULT_PUSH_FORCE: f64 = 80.0;

/// `[camera]`.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Default 0.025.
    pub meters_per_pixel: f64,
    /// σ of pixel intensity noise, intensities in [0, 1]. Default 0.02.
    pub noise: f64,
    /// Probability a frame is lost. Default 0.
    pub drop_rate: f64,
    /// Whether slippery floor is visible to the camera. Default true.
    pub show_zones: bool,
    /// Optional view window [min_x, min_y, max_x, max_y] in m; default: whole map.
    #[serde(deserialize_with = "exact::opt")]
    pub window: Option<[f64; 4]>,
    /// Optional Gaussian blur σ in pixels. Default 0 (none).
    pub blur: f64,
    /// Frame rate, Hz, independent of `dt` (at most 1/dt: one frame a control step).
    /// Default: 1/dt, a frame every step.
    pub rate: Option<f64>,
    /// Delay from exposure to delivery (transport and detector pipeline), s. Default 0.
    pub latency: f64,
    /// Jitter on top of `latency`, s: each frame's delay is drawn uniformly from
    /// [latency, latency + latency_jitter] (so frames may arrive out of order). Default 0.
    pub latency_jitter: f64,
    /// Probability that a burst of lost frames starts at a frame (Gilbert–Elliott
    /// model, beside the independent `drop_rate`). Default 0.
    pub burst_rate: f64,
    /// Mean length of a burst of lost frames, frames (geometric). Default 5.
    pub burst_length: f64,
}
impl Default for CameraParams {
    fn default() -> Self {
        Self {
            meters_per_pixel: 0.025,
            noise: 0.02,
            drop_rate: 0.0,
            show_zones: true,
            window: None,
            blur: 0.0,
            rate: None,
            latency: 0.0,
            latency_jitter: 0.0,
            burst_rate: 0.0,
            burst_length: 5.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum FilterInput {
    #[default]
    Encoders,
    Commands,
}

/// `[filter]`.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FilterParams {
    /// N. Default 1000.
    pub particles: usize,
    /// N_T as a fraction of N. Default 0.5.
    pub resample_threshold: f64,
    /// What drives Eq. 1: encoders | commands. Default encoders.
    pub input: FilterInput,
    /// rad/s, σ on wheel speeds when propagating. Default 0.05: the simulated robot's
    /// nominal per-step mismatch between Eq. 1 on its encoders and its true motion is
    /// ~0.1 mm along track and ~0.4 mrad in heading RMS, and a σ just above that keeps
    /// the filter consistent (NIS ≈ its χ² mean) while staying sensitive to slip. The
    /// paper-like 0.3 makes the filter blind to anything smaller than centimetres.
    pub wheel_speed_noise: f64,
    /// σ of the camera likelihood: x, y \[m\], θ \[rad\], *added* to the covariance
    /// perception reports for each frame. Default [0.0005, 0.0005, 0.002] (slack on top
    /// of perception's own ~0.3 mm / 3 mrad at 0.025 m/px).
    #[serde(deserialize_with = "exact::array")]
    pub camera_sigma: [f64; 3],
    /// σ of the prior p(x₀) around the start pose: x, y \[m\], θ \[rad\]. Default
    /// [0.002, 0.002, 0.005]: the simulator places the robot exactly at `task.start`. A prior
    /// much wider than the camera likelihood leaves few particles near the truth, and
    /// with small process noise the cloud then needs many steps to converge.
    #[serde(deserialize_with = "exact::array")]
    pub prior_sigma: [f64; 3],
}
impl Default for FilterParams {
    fn default() -> Self {
        Self {
            particles: 1000,
            resample_threshold: 0.5,
            input: FilterInput::Encoders,
            wheel_speed_noise: 0.05,
            camera_sigma: [0.0005, 0.0005, 0.002],
            prior_sigma: [0.002, 0.002, 0.005],
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum DetectorKind {
    /// The paper: |estimate − camera pose| > threshold (2 m in the paper).
    Threshold,
    /// Σ NIS over a window against a χ² bound.
    Nis,
    /// Page's CUSUM on the NIS: the best detector we know, so the default.
    #[default]
    Cusum,
    /// A user's detector in its own process (`detect::external`).
    External,
}

impl DetectorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DetectorKind::Threshold => "threshold",
            DetectorKind::Nis => "nis",
            DetectorKind::Cusum => "cusum",
            DetectorKind::External => "external",
        }
    }
}

/// `detector.frames`: what an external detector receives of each camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ExternalFrames {
    /// No frame (the perceived pose and its covariance only).
    #[default]
    None,
    /// The frame as a base64 PNG.
    Png,
    /// The frame as base64 RGB8 bytes, row-major from the top-left pixel.
    Raw,
}

/// What the robot does once a fault is declared (`detector.on_fault`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum OnFault {
    /// Stop for good (the paper).
    Halt,
    /// Stop, diagnose; for an exogenous fault mark the slip region, plan around it, drive on.
    Replan,
    /// Only record the detection and drive on.
    Continue,
}

impl OnFault {
    pub fn as_str(self) -> &'static str {
        match self {
            OnFault::Halt => "halt",
            OnFault::Replan => "replan",
            OnFault::Continue => "continue",
        }
    }
}

/// `[detector]`. Parameter defaults depend on `kind` and are documented in `detect`.
/// A key whose meaning depends on the kind (`threshold`, `window`, `drift`,
/// `false_alarm`) is refused unless `kind` is written beside it, so a bound meant for
/// one detector never silently becomes another's.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorParams {
    /// cusum | nis | threshold | external. Default cusum (drift 6, h 30); the paper's
    /// detector is `kind = "threshold"` with `threshold = 2.0`.
    pub kind: DetectorKind,
    /// threshold: metres (default 2.0); nis: χ² bound (default from `false_alarm`);
    /// cusum: h (default 30).
    pub threshold: Option<f64>,
    /// Stop the robot once a fault is declared (the paper). Default true.
    /// Shorthand for `on_fault`: true = "halt", false = "continue".
    pub halt: bool,
    /// halt | replan | continue. Default: from `halt`.
    pub on_fault: Option<OnFault>,
    /// nis: steps summed. Default 1.
    pub window: Option<usize>,
    /// cusum: drift subtracted each step. Default 6 (twice the nominal NIS mean).
    pub drift: Option<f64>,
    /// nis: per-step false-alarm probability used to set the χ² bound. Default 1e-6.
    pub false_alarm: Option<f64>,
    /// Steps after start during which no alarm is raised (filter convergence). Default 20.
    pub warmup_steps: Option<usize>,
    /// external: the program and its arguments; it runs in the scenario file's folder, so
    /// relative paths resolve against that folder.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub command: Vec<String>,
    /// external: none | png | raw. Default none.
    #[serde(skip_serializing_if = "is_no_frames")]
    pub frames: ExternalFrames,
    /// external: seconds the detector may take to answer one message. Default 10.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step_timeout: Option<f64>,
    /// Folder of the scenario file (where `command` runs); set on loading, not a key.
    #[serde(skip)]
    pub dir: Option<PathBuf>,
}

fn is_no_frames(f: &ExternalFrames) -> bool {
    *f == ExternalFrames::None
}
impl DetectorParams {
    /// The fault policy in force: `on_fault`, else what `halt` means.
    pub fn policy(&self) -> OnFault {
        self.on_fault.unwrap_or(if self.halt {
            OnFault::Halt
        } else {
            OnFault::Continue
        })
    }
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            kind: DetectorKind::Cusum,
            threshold: None,
            halt: true,
            on_fault: None,
            window: None,
            drift: None,
            false_alarm: None,
            warmup_steps: None,
            command: Vec::new(),
            frames: ExternalFrames::None,
            step_timeout: None,
            dir: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum FramesKind {
    None,
    #[default]
    Camera,
    View,
    Both,
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OutputParams {
    /// none | camera | view | both. Default camera.
    pub frames: FramesKind,
    /// Write every n-th frame. Default 1. Also the cadence of camera frames and
    /// particles in `run.mcap`.
    pub every: usize,
    /// Also write `run.mcap` for Foxglove (as `run --log mcap`). Default false.
    pub mcap: bool,
    /// How `run.mcap` stores camera frames: jpeg | png. Default jpeg (a tenth of the
    /// size of a noisy frame's PNG; the filter always sees the raw frame).
    pub mcap_image: McapImage,
    /// JPEG quality of `run.mcap` frames, 1–100. Default 80.
    pub mcap_jpeg_quality: u8,
    /// The form of `run.mcap`: foxglove (Foxglove's schemas, JSON) | ros2 (profile `ros2`,
    /// `ros2msg` schemas, CDR messages of standard ROS 2 types; as `run --log ros2`).
    /// Default foxglove.
    pub mcap_profile: McapProfile,
}

/// `output.mcap_profile`: the form of `run.mcap`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum McapProfile {
    #[default]
    Foxglove,
    Ros2,
}

/// `output.mcap_image`: the encoding of camera frames in `run.mcap`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum McapImage {
    #[default]
    Jpeg,
    Png,
}
impl Default for OutputParams {
    fn default() -> Self {
        Self {
            frames: FramesKind::Camera,
            every: 1,
            mcap: false,
            mcap_image: McapImage::Jpeg,
            mcap_jpeg_quality: 80,
            mcap_profile: McapProfile::Foxglove,
        }
    }
}

/// `[expect]`, checked by `slipwatch test`; all keys optional.
#[derive(Debug, Clone, Deserialize, Serialize, Default, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    pub detected: Option<bool>,
    pub max_latency_steps: Option<i64>,
    pub max_latency_observable_steps: Option<i64>,
    pub false_alarm: Option<bool>,
    pub goal_reached: Option<bool>,
    pub max_nominal_error: Option<f64>,
    pub max_collisions: Option<u64>,
    pub halted: Option<bool>,
}

/// `[sweep]`: ranges drawn per run by `slipwatch sweep` and for `"random"` times.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SweepParams {
    /// Fault kinds drawn uniformly per faulty run. Default ["slip"].
    pub kinds: Vec<FaultKind>,
    /// Onset range \[s\]. Default [0.2·duration, 0.7·duration] (set from duration when absent).
    #[serde(deserialize_with = "exact::opt")]
    pub onset: Option<[f64; 2]>,
    /// Fault duration range \[s\]. Default [1, 4].
    #[serde(deserialize_with = "exact::array")]
    pub fault_duration: [f64; 2],
    /// Slip μ range. Default [0.0, 0.05].
    #[serde(deserialize_with = "exact::array")]
    pub friction: [f64; 2],
    /// Fraction of runs with no fault (to measure false alarms). Default 0.2.
    pub fault_free_fraction: f64,
    /// `[sweep.grid]`: dotted scenario key → values; the sweep runs `--runs` runs at
    /// every point of the cartesian product (see `sweep::grid`). Default none.
    #[schemars(with = "std::collections::BTreeMap<String, Vec<serde_json::Value>>")]
    pub grid: std::collections::BTreeMap<String, Vec<toml::Value>>,
    /// Random slip zones each run draws, unknown to the planner. Default: none.
    pub zones: Option<ZoneDraw>,
}
impl Default for SweepParams {
    fn default() -> Self {
        Self {
            kinds: vec![FaultKind::Slip],
            onset: None,
            fault_duration: [1.0, 4.0],
            friction: [0.0, 0.05],
            fault_free_fraction: 0.2,
            grid: Default::default(),
            zones: None,
        }
    }
}

/// `[sweep] zones = { … }`: each run of a sweep draws its own circular slip zones.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ZoneDraw {
    /// How many zones, drawn uniformly from [low, high]. Default [1, 2].
    #[serde(deserialize_with = "exact::array")]
    pub count: [usize; 2],
    /// Radius range, m. Default [0.5, 1.5].
    #[serde(deserialize_with = "exact::array")]
    pub radius: [f64; 2],
    /// μ range inside. Default [0.012, 0.03].
    #[serde(deserialize_with = "exact::array")]
    pub friction: [f64; 2],
    /// Centre the zones on the planned route (else anywhere free on the map). Default true.
    pub on_route: bool,
}
impl Default for ZoneDraw {
    fn default() -> Self {
        Self {
            count: [1, 2],
            radius: [0.5, 1.5],
            friction: [0.012, 0.03],
            on_route: true,
        }
    }
}

impl SweepParams {
    /// The onset range for a scenario of `duration` seconds.
    pub fn onset_range(&self, duration: f64) -> [f64; 2] {
        self.onset.unwrap_or([0.2 * duration, 0.7 * duration])
    }
}

/// Fixed-length number arrays that refuse extra values: serde's `[T; N]` reads the
/// first N elements of a TOML array and silently drops the rest (`active = [1, 2, 3]`).
mod exact {
    use serde::de::{self, Deserialize, Deserializer};
    use std::fmt;

    struct Len(usize);
    impl de::Expected for Len {
        fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "an array of length {}", self.0)
        }
    }

    fn fixed<E: de::Error, T, const N: usize>(v: Vec<T>) -> Result<[T; N], E> {
        let n = v.len();
        v.try_into().map_err(|_| E::invalid_length(n, &Len(N)))
    }

    pub fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
        d: D,
    ) -> Result<[T; N], D::Error> {
        fixed(Vec::<T>::deserialize(d)?)
    }

    pub fn opt<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<Option<[f64; N]>, D::Error> {
        Option::<Vec<f64>>::deserialize(d)?.map(fixed).transpose()
    }

    pub fn opt_points<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<[f64; 2]>>, D::Error> {
        Option::<Vec<Vec<f64>>>::deserialize(d)?
            .map(|pts| pts.into_iter().map(fixed).collect())
            .transpose()
    }
}

/// Which file a JSON Schema describes (`slipwatch schema scenario|zones`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchemaFor {
    Scenario,
    Zones,
}

/// The JSON Schema of scenario or slip-zone files, pretty-printed: editors that validate
/// TOML against a JSON Schema (taplo, Even Better TOML) complete and check keys with it.
/// `assets/scenario.schema.json` and `assets/zones.schema.json` are these texts.
pub fn json_schema(which: SchemaFor) -> String {
    let schema = match which {
        SchemaFor::Scenario => schemars::schema_for!(Scenario),
        SchemaFor::Zones => schemars::schema_for!(ZoneFile),
    };
    let mut text = serde_json::to_string_pretty(&schema).expect("a schema serialises");
    text.push('\n');
    text
}

/// The values a key accepts when it is one of a fixed set (`fault[0].wheel` → `left`,
/// `right`, `both`), read from the file's JSON Schema, so an error for a value of the
/// wrong type (`wheel = 1`) can list them. `None` for free-form keys and unknown keys.
pub fn allowed_values(which: SchemaFor, key: &str) -> Option<Vec<String>> {
    let schema = match which {
        SchemaFor::Scenario => schemars::schema_for!(Scenario),
        SchemaFor::Zones => schemars::schema_for!(ZoneFile),
    };
    let root = schema.as_value();
    let resolve = |v| resolve_schema(root, v);
    let mut node = resolve(root)?;
    for part in key.split('.') {
        let (name, indexed) = match part.split_once('[') {
            Some((n, _)) => (n, true),
            None => (part, false),
        };
        node = resolve(node.get("properties")?.get(name)?)?;
        if indexed {
            node = resolve(node.get("items")?)?;
        }
    }
    let strings = |vals: &Vec<serde_json::Value>| -> Vec<String> {
        vals.iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect()
    };
    if let Some(vals) = node.get("enum").and_then(|e| e.as_array()) {
        return Some(strings(vals)).filter(|v| !v.is_empty());
    }
    // Documented variants come as `oneOf` of `const`s.
    let consts: Vec<serde_json::Value> = node
        .get("oneOf")?
        .as_array()?
        .iter()
        .filter_map(|b| {
            b.get("const")
                .cloned()
                .or_else(|| b.get("enum").and_then(|e| e.get(0)).cloned())
        })
        .collect();
    Some(strings(&consts)).filter(|v| !v.is_empty())
}

/// Follow `$ref`s, and the non-null branch of an optional value's `anyOf`.
fn resolve_schema<'a>(
    root: &'a serde_json::Value,
    mut v: &'a serde_json::Value,
) -> Option<&'a serde_json::Value> {
    for _ in 0..8 {
        if let Some(r) = v.get("$ref").and_then(|r| r.as_str()) {
            v = root.pointer(r.strip_prefix('#')?)?;
        } else if let Some(branch) = v
            .get("anyOf")
            .and_then(|a| a.as_array())
            .and_then(|a| a.iter().find(|b| b.get("type") != Some(&"null".into())))
        {
            v = branch;
        } else {
            break;
        }
    }
    Some(v)
}

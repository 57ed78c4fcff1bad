//! The ROS 2 form of the viewer log (`run --log ros2`, `[output] mcap_profile = "ros2"`).
//!
//! The same run as [`super::McapLog`] writes for Foxglove, as MCAP with profile `ros2`:
//! `ros2msg` schemas (the message definitions, dependencies appended as `ros2 bag`
//! stores them) and CDR-encoded messages of standard types, so `ros2 bag play`, rviz2
//! and a team's own nodes read it as well as Foxglove does. Stamps are simulated time.
//!
//! | topic | type | when |
//! |---|---|---|
//! | `/camera/image/compressed` | `sensor_msgs/msg/CompressedImage` (JPEG or PNG) | every `output.every`-th step with a frame |
//! | `/robot/true_pose`, `/robot/estimate` | `geometry_msgs/msg/PoseStamped` | every step |
//! | `/robot/measured` | `geometry_msgs/msg/PoseStamped` | steps where perception found the robot |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | every step: `map` → `robot` (true pose) |
//! | `/filter/particles` | `visualization_msgs/msg/MarkerArray` (one `POINTS` marker) | every `output.every`-th step |
//! | `/map` | `nav_msgs/msg/OccupancyGrid` | once, t = 0 |
//! | `/slip_map` | `nav_msgs/msg/OccupancyGrid` (P(slippery) in percent, −1 no evidence) | as the slip map grows: each replan and every 100th step |
//! | `/plan/path` | `nav_msgs/msg/Path` | t = 0 and on each replan |
//! | `/floor/zones` | `visualization_msgs/msg/MarkerArray` | t = 0 and when the avoided zones change |
//! | `/detector` | `slipwatch_msgs/msg/Detector` (below) | every step |
//! | `/events` | `rcl_interfaces/msg/Log` | detected, diagnosed, halted, replanned, … (`name` = kind) |
//!
//! `visualization_msgs/Marker` is the definition of ROS 2 Humble and later. The
//! detector's message is our own; its definition travels in the file:
//! [`DETECTOR_MSG`].
//!
//! Written on the caller's thread (frames are encoded inline), atomically: a temporary
//! name renamed by [`Ros2Log::finish`], removed when dropped unfinished.

use super::mcap_log::{Event, FrameCodec, LogError, LogStats, Scene, StepView};
use super::msg::ns;
use super::scene::{CAMERA_FRAME, MAP_FRAME, ROBOT_FRAME};
use crate::model::Pose as Pose2;
use crate::world::{OccupancyGrid, World, Zone, ZoneGeometry};
use mcap::records::{MessageHeader, Metadata};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path as FsPath, PathBuf};

/// The definition of `slipwatch_msgs/msg/Detector`.
pub const DETECTOR_MSG: &str = "\
# The fault detector's state at one control step.
std_msgs/Header header
uint64 step
float64 score
float64 threshold
# NaN when the step had no camera measurement.
float64 nis
float64 n_eff
bool alarm
# Ground truth, for the viewer: a fault or a slippery floor is acting.
bool fault_active
float64 error_m
";

const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const POINT_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_MSG: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE_MSG: &str = "Point position\nQuaternion orientation\n";
const VECTOR3_MSG: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const COLOR_MSG: &str = "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n";
const COMPRESSED_IMAGE_MSG: &str = "std_msgs/Header header\nstring format\nuint8[] data\n";
const MARKER_MSG: &str = "\
int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
builtin_interfaces/Duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string texture_resource
sensor_msgs/CompressedImage texture
UVCoordinate[] uv_coordinates
string text
string mesh_resource
MeshFile mesh_file
bool mesh_use_embedded_materials
";

/// A `ros2msg` schema: the type's own definition, then each dependency's after the
/// separator line, as rosbag2 writes them.
fn schema(own: &str, deps: &[(&str, &str)]) -> String {
    let mut s = own.to_string();
    for (name, def) in deps {
        s.push_str(&"=".repeat(80));
        s.push_str("\nMSG: ");
        s.push_str(name);
        s.push('\n');
        s.push_str(def);
    }
    s
}

const TIME: (&str, &str) = ("builtin_interfaces/Time", TIME_MSG);
const HEADER: (&str, &str) = ("std_msgs/Header", HEADER_MSG);
const POINT: (&str, &str) = ("geometry_msgs/Point", POINT_MSG);
const QUATERNION: (&str, &str) = ("geometry_msgs/Quaternion", QUATERNION_MSG);
const POSE: (&str, &str) = ("geometry_msgs/Pose", POSE_MSG);
const VECTOR3: (&str, &str) = ("geometry_msgs/Vector3", VECTOR3_MSG);
const COLOR: (&str, &str) = ("std_msgs/ColorRGBA", COLOR_MSG);

/// Every channel: topic, type, and its `ros2msg` schema.
fn channels() -> [(&'static str, &'static str, String); 11] {
    let grid_schema = schema(
        "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
        &[
            HEADER,
            TIME,
            (
                "nav_msgs/MapMetaData",
                "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
            ),
            POSE,
            POINT,
            QUATERNION,
        ],
    );
    let pose_stamped = schema(
        "std_msgs/Header header\nPose pose\n",
        &[HEADER, TIME, POSE, POINT, QUATERNION],
    );
    let markers = schema(
        "visualization_msgs/Marker[] markers\n",
        &[
            ("visualization_msgs/Marker", MARKER_MSG),
            HEADER,
            TIME,
            ("geometry_msgs/Pose", POSE_MSG),
            POINT,
            QUATERNION,
            VECTOR3,
            COLOR,
            ("builtin_interfaces/Duration", TIME_MSG),
            ("sensor_msgs/CompressedImage", COMPRESSED_IMAGE_MSG),
            ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"),
            (
                "visualization_msgs/MeshFile",
                "string filename\nuint8[] data\n",
            ),
        ],
    );
    [
        (
            "/camera/image/compressed",
            "sensor_msgs/msg/CompressedImage",
            schema(COMPRESSED_IMAGE_MSG, &[HEADER, TIME]),
        ),
        (
            "/robot/true_pose",
            "geometry_msgs/msg/PoseStamped",
            pose_stamped.clone(),
        ),
        (
            "/robot/estimate",
            "geometry_msgs/msg/PoseStamped",
            pose_stamped.clone(),
        ),
        (
            "/robot/measured",
            "geometry_msgs/msg/PoseStamped",
            pose_stamped.clone(),
        ),
        (
            "/tf",
            "tf2_msgs/msg/TFMessage",
            schema(
                "geometry_msgs/TransformStamped[] transforms\n",
                &[
                    (
                        "geometry_msgs/TransformStamped",
                        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
                    ),
                    HEADER,
                    TIME,
                    (
                        "geometry_msgs/Transform",
                        "Vector3 translation\nQuaternion rotation\n",
                    ),
                    VECTOR3,
                    QUATERNION,
                ],
            ),
        ),
        (
            "/filter/particles",
            "visualization_msgs/msg/MarkerArray",
            markers.clone(),
        ),
        ("/map", "nav_msgs/msg/OccupancyGrid", grid_schema.clone()),
        ("/slip_map", "nav_msgs/msg/OccupancyGrid", grid_schema),
        (
            "/plan/path",
            "nav_msgs/msg/Path",
            schema(
                "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
                &[
                    HEADER,
                    TIME,
                    (
                        "geometry_msgs/PoseStamped",
                        "std_msgs/Header header\nPose pose\n",
                    ),
                    POSE,
                    POINT,
                    QUATERNION,
                ],
            ),
        ),
        (
            "/floor/zones",
            "visualization_msgs/msg/MarkerArray",
            markers,
        ),
        (
            "/detector",
            "slipwatch_msgs/msg/Detector",
            schema(DETECTOR_MSG, &[HEADER, TIME]),
        ),
    ]
}

/// `/events`: `rcl_interfaces/msg/Log` (registered apart: its schema has no header).
const LOG_MSG: &str = "\
byte DEBUG=10
byte INFO=20
byte WARN=30
byte ERROR=40
byte FATAL=50
builtin_interfaces/Time stamp
uint8 level
string name
string msg
string file
string function
uint32 line
";

mod m {
    //! The messages, field for field as their definitions above (CDR follows the order).
    use serde::Serialize;

    #[derive(Serialize, Clone, Copy)]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }
    #[derive(Serialize, Clone)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: String,
    }
    #[derive(Serialize, Clone, Copy, Default)]
    pub struct Point {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
    #[derive(Serialize, Clone, Copy)]
    pub struct Quaternion {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }
    #[derive(Serialize, Clone, Copy)]
    pub struct Pose {
        pub position: Point,
        pub orientation: Quaternion,
    }
    #[derive(Serialize, Clone)]
    pub struct PoseStamped {
        pub header: Header,
        pub pose: Pose,
    }
    #[derive(Serialize)]
    pub struct CompressedImage {
        pub header: Header,
        pub format: String,
        pub data: Vec<u8>,
    }
    #[derive(Serialize)]
    pub struct Transform {
        pub translation: Point,
        pub rotation: Quaternion,
    }
    #[derive(Serialize)]
    pub struct TransformStamped {
        pub header: Header,
        pub child_frame_id: String,
        pub transform: Transform,
    }
    #[derive(Serialize)]
    pub struct TfMessage {
        pub transforms: Vec<TransformStamped>,
    }
    #[derive(Serialize)]
    pub struct MapMetaData {
        pub map_load_time: Time,
        pub resolution: f32,
        pub width: u32,
        pub height: u32,
        pub origin: Pose,
    }
    #[derive(Serialize)]
    pub struct OccupancyGrid {
        pub header: Header,
        pub info: MapMetaData,
        pub data: Vec<i8>,
    }
    #[derive(Serialize)]
    pub struct Path {
        pub header: Header,
        pub poses: Vec<PoseStamped>,
    }
    #[derive(Serialize, Clone, Copy)]
    pub struct Color {
        pub r: f32,
        pub g: f32,
        pub b: f32,
        pub a: f32,
    }
    #[derive(Serialize)]
    pub struct MeshFile {
        pub filename: String,
        pub data: Vec<u8>,
    }
    #[derive(Serialize)]
    pub struct Marker {
        pub header: Header,
        pub ns: String,
        pub id: i32,
        #[serde(rename = "type")]
        pub kind: i32,
        pub action: i32,
        pub pose: Pose,
        pub scale: Point,
        pub color: Color,
        pub lifetime: Time,
        pub frame_locked: bool,
        pub points: Vec<Point>,
        pub colors: Vec<Color>,
        pub texture_resource: String,
        pub texture: CompressedImage,
        pub uv_coordinates: Vec<[f32; 2]>,
        pub text: String,
        pub mesh_resource: String,
        pub mesh_file: MeshFile,
        pub mesh_use_embedded_materials: bool,
    }
    #[derive(Serialize)]
    pub struct MarkerArray {
        pub markers: Vec<Marker>,
    }
    #[derive(Serialize)]
    pub struct Detector {
        pub header: Header,
        pub step: u64,
        pub score: f64,
        pub threshold: f64,
        pub nis: f64,
        pub n_eff: f64,
        pub alarm: bool,
        pub fault_active: bool,
        pub error_m: f64,
    }
    #[derive(Serialize)]
    pub struct Log {
        pub stamp: Time,
        pub level: u8,
        pub name: String,
        pub msg: String,
        pub file: String,
        pub function: String,
        pub line: u32,
    }
}

/// Marker types and actions used here.
const CYLINDER: i32 = 3;
const LINE_STRIP: i32 = 4;
const CUBE_LIST: i32 = 6;
const POINTS: i32 = 8;
const DELETEALL: i32 = 3;
/// Most particles logged per frame (an even stride over the cloud).
const MAX_PARTICLES: usize = 4096;

fn time(ns: u64) -> m::Time {
    m::Time {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

fn header(ns: u64, frame: &str) -> m::Header {
    m::Header {
        stamp: time(ns),
        frame_id: frame.into(),
    }
}

/// A planar pose: yaw as the quaternion about z.
fn pose(x: f64, y: f64, z: f64, yaw: f64) -> m::Pose {
    let (s, c) = (0.5 * yaw).sin_cos();
    m::Pose {
        position: m::Point { x, y, z },
        orientation: m::Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        },
    }
}

fn marker(ns: u64, ns_name: &str, id: i32, kind: i32) -> m::Marker {
    m::Marker {
        header: header(ns, MAP_FRAME),
        ns: ns_name.into(),
        id,
        kind,
        action: 0,
        pose: pose(0.0, 0.0, 0.0, 0.0),
        scale: m::Point {
            x: 1.0,
            y: 1.0,
            z: 1.0,
        },
        color: m::Color {
            r: 1.0,
            g: 1.0,
            b: 1.0,
            a: 1.0,
        },
        lifetime: time(0),
        frame_locked: false,
        points: Vec::new(),
        colors: Vec::new(),
        texture_resource: String::new(),
        texture: m::CompressedImage {
            header: header(0, ""),
            format: String::new(),
            data: Vec::new(),
        },
        uv_coordinates: Vec::new(),
        text: String::new(),
        mesh_resource: String::new(),
        mesh_file: m::MeshFile {
            filename: String::new(),
            data: Vec::new(),
        },
        mesh_use_embedded_materials: false,
    }
}

type Writer = mcap::Writer<BufWriter<File>>;

/// Indices of the channels of [`channels`], then `/events`.
#[derive(Clone, Copy)]
enum Ch {
    Image = 0,
    TruePose,
    Estimate,
    Measured,
    Tf,
    Particles,
    Map,
    SlipMap,
    Path,
    Zones,
    Detector,
    Events,
}

/// The ROS 2 log of one run (see the module docs).
pub struct Ros2Log {
    path: PathBuf,
    tmp: PathBuf,
    w: Option<Writer>,
    ids: [u16; 12],
    seq: u32,
    codec: FrameCodec,
    every: usize,
    last_ns: u64,
    stats: LogStats,
    jpeg: Vec<u8>,
}

impl Ros2Log {
    /// Open `path` (a temporary file until [`Ros2Log::finish`]) and log the static scene.
    pub fn create(path: &FsPath, scene: &Scene) -> Result<Ros2Log, LogError> {
        let tmp = crate::io::temp_name(path);
        let err = |e: &dyn std::fmt::Display| LogError {
            path: path.to_path_buf(),
            msg: e.to_string(),
        };
        let file = File::create(&tmp).map_err(|e| err(&e))?;
        let opened = (|| -> mcap::McapResult<(Writer, [u16; 12])> {
            let mut w = mcap::WriteOptions::new()
                .profile("ros2")
                .compression(Some(mcap::Compression::Zstd))
                .compression_threads(0)
                .create(BufWriter::new(file))?;
            let mut ids = [0u16; 12];
            for (i, (topic, kind, def)) in channels().iter().enumerate() {
                let sid = w.add_schema(kind, "ros2msg", def.as_bytes())?;
                ids[i] = w.add_channel(sid, topic, "cdr", &BTreeMap::new())?;
            }
            let log_def = schema(LOG_MSG, &[TIME]);
            let sid = w.add_schema("rcl_interfaces/msg/Log", "ros2msg", log_def.as_bytes())?;
            ids[Ch::Events as usize] = w.add_channel(sid, "/events", "cdr", &BTreeMap::new())?;
            w.write_metadata(&Metadata {
                name: "slipwatch".into(),
                metadata: BTreeMap::from([
                    ("scenario".to_string(), scene.name.to_string()),
                    ("seed".to_string(), scene.seed.to_string()),
                    ("frame".to_string(), MAP_FRAME.to_string()),
                ]),
            })?;
            Ok((w, ids))
        })();
        let (w, ids) = opened.map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            err(&super::error_chain(&e))
        })?;
        let mut log = Ros2Log {
            path: path.to_path_buf(),
            tmp,
            w: Some(w),
            ids,
            seq: 0,
            codec: scene.image,
            every: scene.every.max(1),
            last_ns: 0,
            stats: LogStats::default(),
            jpeg: Vec::new(),
        };
        log.put(Ch::Map, 0, &occupancy_grid(&scene.world.grid))?;
        log.zones(0.0, scene.world)?;
        log.path(0.0, scene.path)?;
        Ok(log)
    }

    /// Whether step `step` logs a camera frame and the particles.
    pub fn logs_frame(&self, step: usize) -> bool {
        step.is_multiple_of(self.every)
    }

    /// Log one step (see the module docs for what, when).
    pub fn step(&mut self, v: &StepView) -> Result<(), LogError> {
        let t = self.stamp(v.t);
        let stamped = |p: Pose2| m::PoseStamped {
            header: header(t, MAP_FRAME),
            pose: pose(p.x, p.y, 0.0, p.theta),
        };
        self.put(Ch::TruePose, t, &stamped(v.true_pose))?;
        self.put(Ch::Estimate, t, &stamped(v.estimate))?;
        if let Some(p) = v.measured {
            self.put(Ch::Measured, t, &stamped(p))?;
        }
        let body = pose(v.true_pose.x, v.true_pose.y, 0.0, v.true_pose.theta);
        let tf = m::TfMessage {
            transforms: vec![m::TransformStamped {
                header: header(t, MAP_FRAME),
                child_frame_id: ROBOT_FRAME.into(),
                transform: m::Transform {
                    translation: body.position,
                    rotation: body.orientation,
                },
            }],
        };
        self.put(Ch::Tf, t, &tf)?;
        let det = m::Detector {
            header: header(t, MAP_FRAME),
            step: v.step as u64,
            score: v.score,
            threshold: v.threshold,
            nis: v.nis.unwrap_or(f64::NAN),
            n_eff: v.n_eff,
            alarm: v.alarm,
            fault_active: v.fault_active,
            error_m: v.estimate.distance(&v.true_pose),
        };
        self.put(Ch::Detector, t, &det)?;
        if !self.logs_frame(v.step) {
            return Ok(());
        }
        if !v.particles.is_empty() {
            let stride = v.particles.len().div_ceil(MAX_PARTICLES).max(1);
            let mut mk = marker(t, "particles", 0, POINTS);
            mk.scale = m::Point {
                x: 0.02,
                y: 0.02,
                z: 0.0,
            };
            mk.color = m::Color {
                r: 1.0,
                g: 0.6,
                b: 0.1,
                a: 0.8,
            };
            mk.points = v
                .particles
                .iter()
                .step_by(stride)
                .map(|p| m::Point {
                    x: p.x,
                    y: p.y,
                    z: 0.02,
                })
                .collect();
            self.put(Ch::Particles, t, &m::MarkerArray { markers: vec![mk] })?;
        }
        if let Some(frame) = v.frame {
            let mut data = std::mem::take(&mut self.jpeg);
            self.codec
                .encode(frame, &mut data)
                .map_err(|e| self.error(e.to_string()))?;
            let img = m::CompressedImage {
                header: header(t, CAMERA_FRAME),
                format: self.codec.format().into(),
                data,
            };
            self.put(Ch::Image, t, &img)?;
            self.jpeg = img.data;
            self.stats.camera_frames += 1;
        }
        Ok(())
    }

    /// Log an event on `/events`.
    pub fn event(&mut self, e: &Event) -> Result<(), LogError> {
        let t = self.stamp(e.t);
        // rcl_interfaces/Log levels: INFO 20, WARN 30, ERROR 40.
        let level = match e.level {
            super::Level::Info => 20,
            super::Level::Warning => 30,
            super::Level::Error => 40,
        };
        let log = m::Log {
            stamp: time(t),
            level,
            name: e.kind.into(),
            msg: e.message.clone(),
            file: String::new(),
            function: String::new(),
            line: 0,
        };
        self.put(Ch::Events, t, &log)
    }

    /// A new planned route (after replanning).
    pub fn path(&mut self, t: f64, path: &[[f64; 2]]) -> Result<(), LogError> {
        let t = self.stamp(t);
        let poses = path
            .iter()
            .map(|p| m::PoseStamped {
                header: header(t, MAP_FRAME),
                pose: pose(p[0], p[1], 0.0, 0.0),
            })
            .collect();
        self.put(
            Ch::Path,
            t,
            &m::Path {
                header: header(t, MAP_FRAME),
                poses,
            },
        )
    }

    /// The slip map as it stands (`/slip_map`), replacing the earlier one.
    pub fn slip_map(&mut self, t: f64, grid: &OccupancyGrid) -> Result<(), LogError> {
        let t = self.stamp(t);
        self.put(Ch::SlipMap, t, &occupancy_grid_at(t, grid))
    }

    /// The slip zones and the planner's avoided zones of `world`, replacing the earlier set.
    pub fn zones(&mut self, t: f64, world: &World) -> Result<(), LogError> {
        let t = self.stamp(t);
        let mut markers = vec![m::Marker {
            action: DELETEALL,
            ..marker(t, "", 0, 0)
        }];
        let slip = m::Color {
            r: 0.2,
            g: 0.5,
            b: 1.0,
            a: 0.5,
        };
        let avoid = m::Color {
            r: 1.0,
            g: 0.3,
            b: 0.3,
            a: 0.5,
        };
        for (name, list, color) in [
            ("zone", &world.friction.zones[..], slip),
            ("avoid", &world.avoid[..], avoid),
        ] {
            for (i, z) in list.iter().enumerate() {
                markers.push(zone_marker(
                    t,
                    name,
                    i as i32,
                    z,
                    world.friction.nominal,
                    color,
                ));
            }
        }
        self.put(Ch::Zones, t, &m::MarkerArray { markers })
    }

    /// Write the summary and index; rename to the final name.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        let w = self.w.take().expect("finish runs once");
        let done = (|| -> Result<(), String> {
            let mut w = w;
            w.finish().map_err(|e| super::error_chain(&e))?;
            w.into_inner().flush().map_err(|e| super::error_chain(&e))
        })();
        if let Err(msg) = done {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(self.error(msg));
        }
        std::fs::rename(&self.tmp, &self.path).map_err(|e| {
            let _ = std::fs::remove_file(&self.tmp);
            self.error(e.to_string())
        })?;
        self.stats.bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        Ok(self.stats)
    }

    fn error(&self, msg: String) -> LogError {
        LogError {
            path: self.path.clone(),
            msg,
        }
    }

    fn stamp(&mut self, t: f64) -> u64 {
        self.last_ns = self.last_ns.max(ns(t));
        self.last_ns
    }

    fn put<T: Serialize>(&mut self, ch: Ch, ns: u64, msg: &T) -> Result<(), LogError> {
        let data = cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite)
            .map_err(|e| self.error(e.to_string()))?;
        let header = MessageHeader {
            channel_id: self.ids[ch as usize],
            sequence: self.seq,
            log_time: ns,
            publish_time: ns,
        };
        self.seq = self.seq.wrapping_add(1);
        let Some(w) = self.w.as_mut() else {
            return Err(self.error("the log was already closed".into()));
        };
        w.write_to_known_channel(&header, &data)
            .map_err(|e| self.error(super::error_chain(&e)))?;
        self.stats.messages += 1;
        Ok(())
    }
}

impl Drop for Ros2Log {
    fn drop(&mut self) {
        if self.w.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The map as `nav_msgs/OccupancyGrid` (row 0 at the bottom, as the grid keeps it).
fn occupancy_grid(grid: &OccupancyGrid) -> m::OccupancyGrid {
    occupancy_grid_at(0, grid)
}

/// A grid as `nav_msgs/OccupancyGrid` stamped `t` ns.
fn occupancy_grid_at(t: u64, grid: &OccupancyGrid) -> m::OccupancyGrid {
    m::OccupancyGrid {
        header: header(t, MAP_FRAME),
        info: m::MapMetaData {
            map_load_time: time(t),
            resolution: grid.resolution as f32,
            width: grid.width as u32,
            height: grid.height as u32,
            origin: pose(grid.origin[0], grid.origin[1], 0.0, 0.0),
        },
        data: grid.values.clone(),
    }
}

fn zone_marker(
    t: u64,
    ns_name: &str,
    id: i32,
    z: &Zone,
    nominal: f64,
    color: m::Color,
) -> m::Marker {
    let p = |x: f64, y: f64| m::Point { x, y, z: 0.01 };
    let mut mk = marker(t, ns_name, id, LINE_STRIP);
    mk.color = color;
    mk.text = format!("{} (μ {})", z.name, z.friction);
    match &z.geometry {
        ZoneGeometry::Circle { center, radius } => {
            mk.kind = CYLINDER;
            mk.pose = pose(center[0], center[1], 0.01, 0.0);
            mk.scale = m::Point {
                x: 2.0 * radius,
                y: 2.0 * radius,
                z: 0.01,
            };
        }
        ZoneGeometry::Rect { min, max } => {
            mk.scale.x = 0.04;
            mk.points = vec![
                p(min[0], min[1]),
                p(max[0], min[1]),
                p(max[0], max[1]),
                p(min[0], max[1]),
                p(min[0], min[1]),
            ];
        }
        ZoneGeometry::Polygon(pts) => {
            mk.scale.x = 0.04;
            mk.points = pts.iter().map(|q| p(q[0], q[1])).collect();
            mk.points.extend(pts.first().map(|q| p(q[0], q[1])));
        }
        ZoneGeometry::Mask { grid } => {
            // One cube per slippery cell.
            mk.kind = CUBE_LIST;
            mk.scale = m::Point {
                x: grid.resolution,
                y: grid.resolution,
                z: 0.01,
            };
            for j in 0..grid.height {
                for i in 0..grid.width {
                    if (grid.mu[j * grid.width + i] as f64) < nominal {
                        mk.points.push(p(
                            grid.origin[0] + (i as f64 + 0.5) * grid.resolution,
                            grid.origin[1] + (j as f64 + 0.5) * grid.resolution,
                        ));
                    }
                }
            }
        }
    }
    mk
}

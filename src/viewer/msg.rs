//! Foxglove messages as serde types, serialised to JSON (the `json` message
//! encoding). Field names match [`super::schemas`]; every field of a type is
//! written, so a reader never meets a missing one.

use base64::Engine;
use serde::Serialize;

/// Simulated time as Foxglove's `time` / `duration`.
#[derive(Serialize, Clone, Copy, Debug, PartialEq, Eq)]
pub struct Time {
    pub sec: u32,
    pub nsec: u32,
}

impl Time {
    pub fn from_ns(ns: u64) -> Time {
        Time {
            sec: (ns / 1_000_000_000) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Simulated seconds → nanoseconds (the MCAP log time); negative → 0.
pub fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// Base64 text for a `bytes` field.
pub fn b64(data: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(data)
}

/// An empty list of a primitive we never draw.
pub type None0 = [(); 0];

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Vector2 {
    pub x: f64,
    pub y: f64,
}

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// A planar pose: position (x, y, z), yaw θ about +z.
    pub fn planar(x: f64, y: f64, z: f64, theta: f64) -> Pose {
        let h = 0.5 * theta;
        Pose {
            position: Vector3 { x, y, z },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: libm::sin(h),
                w: libm::cos(h),
            },
        }
    }

    pub fn at(x: f64, y: f64, z: f64) -> Pose {
        Pose::planar(x, y, z, 0.0)
    }
}

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
        Color { r, g, b, a }
    }
}

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Serialize, Clone, Copy, Debug)]
pub struct Point2 {
    pub x: f64,
    pub y: f64,
}

#[derive(Serialize, Clone, Debug)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

#[derive(Serialize)]
pub struct PoseInFrame<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
}

#[derive(Serialize)]
pub struct FrameTransform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

#[derive(Serialize)]
pub struct CompressedImage<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub data: String,
    pub format: &'a str,
}

/// `foxglove.NumericType` values used here.
pub const UINT8: u8 = 1;
pub const INT8: u8 = 2;
pub const FLOAT32: u8 = 7;

#[derive(Serialize)]
pub struct PackedElementField<'a> {
    pub name: &'a str,
    pub offset: u32,
    #[serde(rename = "type")]
    pub kind: u8,
}

#[derive(Serialize)]
pub struct PointCloud<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
    pub point_stride: u32,
    pub fields: Vec<PackedElementField<'a>>,
    pub data: String,
}

#[derive(Serialize)]
pub struct Grid<'a> {
    pub timestamp: Time,
    pub frame_id: &'a str,
    pub pose: Pose,
    pub column_count: u32,
    pub cell_size: Vector2,
    pub row_stride: u32,
    pub cell_stride: u32,
    pub fields: Vec<PackedElementField<'a>>,
    pub data: String,
}

/// `foxglove.LineType`.
pub const LINE_STRIP: u8 = 0;
pub const LINE_LOOP: u8 = 1;

#[derive(Serialize, Clone, Debug)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub kind: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

#[derive(Serialize, Clone, Debug)]
pub struct CubePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

#[derive(Serialize, Clone, Debug)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

#[derive(Serialize, Clone, Debug)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

#[derive(Serialize, Clone, Debug)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// Zero: shown until replaced or deleted.
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: None0,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: None0,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: None0,
    pub texts: Vec<TextPrimitive>,
    pub models: None0,
}

impl SceneEntity {
    /// An empty, never-expiring entity `id` in `frame_id`.
    pub fn new(timestamp: Time, frame_id: &str, id: &str) -> SceneEntity {
        SceneEntity {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: Vec::new(),
            arrows: [],
            cubes: Vec::new(),
            spheres: [],
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: Vec::new(),
            models: [],
        }
    }
}

/// `foxglove.SceneEntityDeletionType`.
pub const DELETE_ALL: u8 = 1;

#[derive(Serialize, Clone, Debug)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub kind: u8,
    pub id: String,
}

#[derive(Serialize, Clone, Debug)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

#[derive(Serialize)]
pub struct Log<'a> {
    pub timestamp: Time,
    pub level: u8,
    pub message: &'a str,
    pub name: &'a str,
    pub file: &'a str,
    pub line: u32,
}

#[derive(Serialize, Clone, Debug)]
pub struct CircleAnnotation {
    pub timestamp: Time,
    pub position: Point2,
    pub diameter: f64,
    pub thickness: f64,
    pub fill_color: Color,
    pub outline_color: Color,
    pub metadata: Vec<KeyValuePair>,
}

/// `foxglove.PointsAnnotationType`.
pub const POINTS: u8 = 1;
pub const ANN_LINE_STRIP: u8 = 3;
pub const ANN_LINE_LIST: u8 = 4;

#[derive(Serialize, Clone, Debug)]
pub struct PointsAnnotation {
    pub timestamp: Time,
    #[serde(rename = "type")]
    pub kind: u8,
    pub points: Vec<Point2>,
    pub outline_color: Color,
    pub outline_colors: Vec<Color>,
    pub fill_color: Color,
    pub thickness: f64,
    pub metadata: Vec<KeyValuePair>,
}

#[derive(Serialize, Clone, Debug)]
pub struct TextAnnotation {
    pub timestamp: Time,
    pub position: Point2,
    pub text: String,
    pub font_size: f64,
    pub text_color: Color,
    pub background_color: Color,
    pub metadata: Vec<KeyValuePair>,
}

#[derive(Serialize, Clone, Debug)]
pub struct ImageAnnotations {
    pub timestamp: Time,
    pub circles: Vec<CircleAnnotation>,
    pub points: Vec<PointsAnnotation>,
    pub texts: Vec<TextAnnotation>,
    pub metadata: Vec<KeyValuePair>,
}

/// `slipwatch.Detector`.
#[derive(Serialize)]
pub struct Detector {
    pub timestamp: Time,
    pub step: u64,
    pub score: f64,
    pub threshold: f64,
    pub nis: Option<f64>,
    pub n_eff: f64,
    pub alarm: bool,
    pub fault_active: bool,
    pub error_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_splits_nanoseconds_and_rounds_seconds() {
        assert_eq!(ns(12.3), 12_300_000_000);
        assert_eq!(ns(-1.0), 0);
        assert_eq!(
            Time::from_ns(12_300_000_001),
            Time {
                sec: 12,
                nsec: 300_000_001
            }
        );
    }

    #[test]
    fn empty_primitive_lists_serialise_as_empty_arrays() {
        let e = SceneEntity::new(Time::from_ns(0), "map", "x");
        let v = serde_json::to_value(&e).unwrap();
        assert_eq!(v["arrows"], serde_json::json!([]));
        assert_eq!(v["lifetime"], serde_json::json!({"sec": 0, "nsec": 0}));
    }

    #[test]
    fn planar_pose_is_a_unit_yaw_quaternion() {
        let p = Pose::planar(1.0, 2.0, 0.0, std::f64::consts::FRAC_PI_2);
        let q = p.orientation;
        assert!((q.z * q.z + q.w * q.w - 1.0).abs() < 1e-12);
        // yaw = 2 atan2(z, w)
        assert!((2.0 * q.z.atan2(q.w) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}

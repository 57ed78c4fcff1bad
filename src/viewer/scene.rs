//! Building the Foxglove messages from simulation data: the map as a grid,
//! slip zones and the planned path as scene entities, particles as a point
//! cloud, and the camera-frame overlays as image annotations.
//!
//! Colours follow the annotated view (`camera::view`): path yellow, particles
//! orange, truth green, measurement magenta, estimate cyan.

use super::msg::{self, Color, Point2, Point3, Pose, SceneEntity, Time};
use crate::camera::CameraModel;
use crate::model::Pose as Pose2;
use crate::world::{FrictionField, OccupancyGrid, Zone, ZoneGeometry};

/// The world frame every 3D message lives in.
pub const MAP_FRAME: &str = "map";
/// The robot's body frame (`/tf`: map → robot, from the true pose).
pub const ROBOT_FRAME: &str = "robot";
/// The camera image's frame.
pub const CAMERA_FRAME: &str = "camera";

/// At most this many particles per point cloud (an even stride through the cloud):
/// 16 bytes a point, base64 in JSON, every logged step.
pub const MAX_LOGGED_PARTICLES: usize = 4096;
/// At most this many particles drawn on a camera frame.
const MAX_DRAWN_PARTICLES: usize = 500;

pub const PATH_RGB: Color = Color::rgba(0.92, 0.78, 0.12, 1.0);
pub const PARTICLE_RGB: Color = Color::rgba(1.0, 0.55, 0.1, 0.8);
pub const TRUE_RGB: Color = Color::rgba(0.1, 0.85, 0.2, 1.0);
pub const MEASURED_RGB: Color = Color::rgba(0.9, 0.1, 0.9, 1.0);
pub const ESTIMATE_RGB: Color = Color::rgba(0.1, 0.85, 0.95, 1.0);
const ZONE_RGB: Color = Color::rgba(0.2, 0.45, 1.0, 0.35);
const AVOID_RGB: Color = Color::rgba(1.0, 0.25, 0.2, 0.35);
const CLEAR: Color = Color::rgba(0.0, 0.0, 0.0, 0.0);

/// Heights above the floor, so layers don't z-fight in the 3D panel.
const Z_ZONES: f64 = 0.005;
const Z_PATH: f64 = 0.01;
const Z_PARTICLES: f64 = 0.02;

/// The occupancy grid as `foxglove.Grid`: one `int8` field `occupancy` with
/// map_server values (0 free … 100 occupied, −1 unknown); row 0 at the bottom
/// (min y), as the grid stores it, so the grid pose is the map origin.
pub fn map_grid(grid: &OccupancyGrid, stamp: Time) -> msg::Grid<'static> {
    let data: Vec<u8> = grid.values.iter().map(|v| *v as u8).collect();
    msg::Grid {
        timestamp: stamp,
        frame_id: MAP_FRAME,
        pose: Pose::at(grid.origin[0], grid.origin[1], 0.0),
        column_count: grid.width as u32,
        cell_size: msg::Vector2 {
            x: grid.resolution,
            y: grid.resolution,
        },
        row_stride: grid.width as u32,
        cell_stride: 1,
        fields: vec![msg::PackedElementField {
            name: "occupancy",
            offset: 0,
            kind: msg::INT8,
        }],
        data: msg::b64(&data),
    }
}

/// The planned path as one line strip (entity `plan`, replaced on replanning).
pub fn path_update(path: &[[f64; 2]], stamp: Time) -> msg::SceneUpdate {
    let mut e = SceneEntity::new(stamp, MAP_FRAME, "plan");
    e.lines.push(msg::LinePrimitive {
        kind: msg::LINE_STRIP,
        pose: Pose::at(0.0, 0.0, 0.0),
        thickness: 0.05,
        scale_invariant: false,
        points: path
            .iter()
            .map(|p| Point3 {
                x: p[0],
                y: p[1],
                z: Z_PATH,
            })
            .collect(),
        color: PATH_RGB,
        colors: Vec::new(),
        indices: Vec::new(),
    });
    msg::SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// Slip zones (blue, `zone/<name>`) and planner-avoided zones (red,
/// `avoid/<name>`). The update first deletes all earlier entities, so a
/// re-sent set replaces the old one.
pub fn zones_update(floor: &FrictionField, avoid: &[Zone], stamp: Time) -> msg::SceneUpdate {
    let mut entities = Vec::new();
    for (prefix, list, color) in [
        ("zone", &floor.zones[..], ZONE_RGB),
        ("avoid", avoid, AVOID_RGB),
    ] {
        for (i, z) in list.iter().enumerate() {
            entities.push(zone_entity(
                &format!("{prefix}/{i}/{}", z.name),
                z,
                floor.nominal,
                color,
                stamp,
            ));
        }
    }
    msg::SceneUpdate {
        deletions: vec![msg::SceneEntityDeletion {
            timestamp: stamp,
            kind: msg::DELETE_ALL,
            id: String::new(),
        }],
        entities,
    }
}

fn zone_entity(id: &str, z: &Zone, nominal: f64, color: Color, stamp: Time) -> SceneEntity {
    let mut e = SceneEntity::new(stamp, MAP_FRAME, id);
    let outline = |pts: Vec<Point3>| msg::LinePrimitive {
        kind: msg::LINE_LOOP,
        pose: Pose::at(0.0, 0.0, 0.0),
        thickness: 0.04,
        scale_invariant: false,
        points: pts,
        color: Color { a: 1.0, ..color },
        colors: Vec::new(),
        indices: Vec::new(),
    };
    let p3 = |x: f64, y: f64| Point3 { x, y, z: Z_ZONES };
    match &z.geometry {
        ZoneGeometry::Polygon(pts) => {
            e.lines
                .push(outline(pts.iter().map(|p| p3(p[0], p[1])).collect()));
        }
        ZoneGeometry::Circle { center, radius } => e.cylinders.push(msg::CylinderPrimitive {
            pose: Pose::at(center[0], center[1], Z_ZONES),
            size: msg::Vector3 {
                x: 2.0 * radius,
                y: 2.0 * radius,
                z: 0.01,
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        }),
        ZoneGeometry::Rect { min, max } => e.cubes.push(flat_cube(*min, *max, color)),
        ZoneGeometry::Mask { grid } => {
            // One flat cube per horizontal run of slippery cells (μ below nominal).
            let slick = |mu: f32| (mu as f64) < nominal;
            for j in 0..grid.height {
                let mut i = 0;
                while i < grid.width {
                    if !slick(grid.mu[j * grid.width + i]) {
                        i += 1;
                        continue;
                    }
                    let i0 = i;
                    while i < grid.width && slick(grid.mu[j * grid.width + i]) {
                        i += 1;
                    }
                    let x0 = grid.origin[0] + i0 as f64 * grid.resolution;
                    let y0 = grid.origin[1] + j as f64 * grid.resolution;
                    e.cubes.push(flat_cube(
                        [x0, y0],
                        [
                            grid.origin[0] + i as f64 * grid.resolution,
                            y0 + grid.resolution,
                        ],
                        color,
                    ));
                }
            }
        }
    }
    let [x0, y0, x1, y1] = z.bbox;
    let window = z
        .active
        .map_or(String::new(), |[a, b]| format!(", {a}–{b} s"));
    e.texts.push(msg::TextPrimitive {
        pose: Pose::at(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.05),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: msg::Color::rgba(1.0, 1.0, 1.0, 1.0),
        text: format!("{} (μ {}{window})", z.name, z.friction),
    });
    e.metadata.push(msg::KeyValuePair {
        key: "friction".into(),
        value: z.friction.to_string(),
    });
    e
}

fn flat_cube(min: [f64; 2], max: [f64; 2], color: Color) -> msg::CubePrimitive {
    msg::CubePrimitive {
        pose: Pose::at(0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]), Z_ZONES),
        size: msg::Vector3 {
            x: max[0] - min[0],
            y: max[1] - min[1],
            z: 0.01,
        },
        color,
    }
}

/// Particles as `foxglove.PointCloud`: `x, y, z, theta` as float32 (16 bytes a
/// point), at most [`MAX_LOGGED_PARTICLES`] by an even stride.
pub fn particle_cloud(particles: &[Pose2], stamp: Time) -> msg::PointCloud<'static> {
    let picked = stride(particles, MAX_LOGGED_PARTICLES);
    let mut data = Vec::with_capacity(particles.len().min(MAX_LOGGED_PARTICLES) * 16);
    for p in picked {
        for v in [p.x as f32, p.y as f32, Z_PARTICLES as f32, p.theta as f32] {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    let field = |name, offset| msg::PackedElementField {
        name,
        offset,
        kind: msg::FLOAT32,
    };
    msg::PointCloud {
        timestamp: stamp,
        frame_id: MAP_FRAME,
        pose: Pose::at(0.0, 0.0, 0.0),
        point_stride: 16,
        fields: vec![
            field("x", 0),
            field("y", 4),
            field("z", 8),
            field("theta", 12),
        ],
        data: msg::b64(&data),
    }
}

/// Every ⌈n/max⌉-th element, so at most about `max` of them.
fn stride<T>(v: &[T], max: usize) -> impl Iterator<Item = &T> {
    let step = v.len().div_ceil(max.max(1)).max(1);
    v.iter().step_by(step)
}

/// What the camera-frame overlay shows.
pub struct Overlay<'a> {
    pub true_pose: Pose2,
    pub measured: Option<Pose2>,
    pub estimate: Pose2,
    pub particles: &'a [Pose2],
    pub path: &'a [[f64; 2]],
    pub caption: String,
    pub alarm: bool,
}

/// Overlays in image pixels (the same world → pixel map perception uses).
pub fn image_annotations(model: &CameraModel, o: &Overlay, stamp: Time) -> msg::ImageAnnotations {
    let px = |x: f64, y: f64| {
        let p = model.world_to_pixel(x, y);
        Point2 { x: p[0], y: p[1] }
    };
    let r = model.robot_radius_px();
    let thick = (r / 6.0).clamp(1.0, 3.0);
    let mut circles = Vec::new();
    let mut points = Vec::new();
    let mut pose_mark = |p: Pose2, color: Color| {
        circles.push(msg::CircleAnnotation {
            timestamp: stamp,
            position: px(p.x, p.y),
            diameter: 2.0 * r,
            thickness: thick,
            fill_color: CLEAR,
            outline_color: color,
            metadata: Vec::new(),
        });
        let reach = model.robot_radius * 1.4;
        points.push(msg::PointsAnnotation {
            timestamp: stamp,
            kind: msg::ANN_LINE_LIST,
            points: vec![
                px(p.x, p.y),
                px(
                    p.x + reach * libm::cos(p.theta),
                    p.y + reach * libm::sin(p.theta),
                ),
            ],
            outline_color: color,
            outline_colors: Vec::new(),
            fill_color: CLEAR,
            thickness: thick,
            metadata: Vec::new(),
        });
    };
    pose_mark(o.true_pose, TRUE_RGB);
    if let Some(m) = o.measured {
        pose_mark(m, MEASURED_RGB);
    }
    pose_mark(o.estimate, ESTIMATE_RGB);
    if o.path.len() >= 2 {
        points.push(msg::PointsAnnotation {
            timestamp: stamp,
            kind: msg::ANN_LINE_STRIP,
            points: o.path.iter().map(|q| px(q[0], q[1])).collect(),
            outline_color: PATH_RGB,
            outline_colors: Vec::new(),
            fill_color: CLEAR,
            thickness: thick,
            metadata: Vec::new(),
        });
    }
    if !o.particles.is_empty() {
        points.push(msg::PointsAnnotation {
            timestamp: stamp,
            kind: msg::POINTS,
            points: stride(o.particles, MAX_DRAWN_PARTICLES)
                .map(|q| px(q.x, q.y))
                .collect(),
            outline_color: PARTICLE_RGB,
            outline_colors: Vec::new(),
            fill_color: PARTICLE_RGB,
            thickness: 2.0,
            metadata: Vec::new(),
        });
    }
    let bg = if o.alarm {
        Color::rgba(0.8, 0.05, 0.05, 0.85)
    } else {
        Color::rgba(0.0, 0.0, 0.0, 0.6)
    };
    let texts = vec![msg::TextAnnotation {
        timestamp: stamp,
        position: Point2 { x: 8.0, y: 20.0 },
        text: o.caption.clone(),
        font_size: 14.0,
        text_color: Color::rgba(1.0, 1.0, 1.0, 1.0),
        background_color: bg,
        metadata: Vec::new(),
    }];
    msg::ImageAnnotations {
        timestamp: stamp,
        circles,
        points,
        texts,
        metadata: Vec::new(),
    }
}

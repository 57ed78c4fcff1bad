//! The exogenous camera: a rendered top-down view of the scene and perception
//! that turns its pixels back into a pose measurement z_t.
//!
//! The paper's detector compares the particle filter's estimate against an
//! external camera's reading of the robot pose (the |estimate − camera pose| >
//! threshold test). Here that camera is simulated:
//!
//! * [`render`] — an orthographic top-down renderer. The static scene (floor,
//!   obstacles, unknown cells, tinted slip zones) is rasterised **once** with
//!   area anti-aliasing; per frame only a small box around the robot is
//!   composed (body disc + a red front and a blue rear marker, analytically
//!   anti-aliased so sub-pixel motion changes pixel values), then the sensor
//!   effects apply in a fixed order: frame drop, optional optical blur,
//!   Gaussian intensity noise.
//! * [`perceive()`](perceive::perceive) — pixels only → (x, y, θ) of the axle centre and a 3×3
//!   covariance: colour segmentation, connected components, intensity-weighted
//!   sub-pixel centroids of the two markers. It never sees the true pose: its
//!   inputs are a frame, the [`CameraModel`] and an optional predicted pose.
//! * [`clock`] — the camera in time: its own frame rate, losses in bursts, latency and
//!   jitter; each frame reaches the robot tagged with the step it was taken.
//! * [`frames`] — a [`FrameWriter`] that encodes PNGs on worker threads and
//!   writes them atomically.
//! * [`view`] — an annotator for people (true/measured/estimated pose, path,
//!   particles, fault banner).
//!
//! Colour design (why markers cannot be confused with the scene): everything
//! in the scene except slip-zone tint is neutral grey (R = G = B), the tint
//! is green, so the marker measures (∝ `2R − G − B` for the red front marker,
//! `2B − R − G` for the blue rear one) are exactly 0 on floor, obstacles,
//! unknown cells and the body, and *negative* on tint and on the other marker.
//! Detection thresholds sit at 45 % of marker contrast: 5.5 σ of a single
//! pixel's measure noise at `camera.noise = 0.05`, 16 σ on the 3 × 3 box sums
//! used when the plain pass fails; blobs must also have a marker's size, pair
//! at the marker spacing and sit on a body-coloured disc. Tested: no pose is
//! ever produced from robot-free frames up to `noise = 0.2`.

pub mod clock;
pub mod frames;
pub mod perceive;
pub mod render;
pub mod view;

pub use clock::{CameraClock, TimedFrame};
pub use frames::FrameWriter;
pub use perceive::{Measurement, perceive};
pub use render::Camera;
pub use view::{ViewOverlay, annotate};

/// Colours of the scene and robot, sRGB.
pub mod palette {
    /// Free floor (neutral).
    pub const FLOOR: [u8; 3] = [212, 212, 212];
    /// Occupied cells (neutral).
    pub const OBSTACLE: [u8; 3] = [46, 46, 46];
    /// Unknown cells and anything outside the map (neutral grey).
    pub const UNKNOWN: [u8; 3] = [128, 128, 128];
    /// Full-strength slip-zone tint (μ = 0); green, so both marker measures are negative on it.
    pub const ZONE: [u8; 3] = [70, 190, 70];
    /// Robot body (neutral).
    pub const BODY: [u8; 3] = [84, 84, 84];
    /// Front marker (ahead of the axle).
    pub const FRONT: [u8; 3] = [230, 40, 40];
    /// Rear marker (behind the axle).
    pub const REAR: [u8; 3] = [40, 40, 230];
}

/// Everything perception may know about the camera and the robot's
/// appearance: the pixel ↔ world mapping, marker colours and offsets, the
/// robot radius and the optics. Nothing about the true pose.
#[derive(Clone, Debug)]
pub struct CameraModel {
    /// Frame width, px.
    pub width: u32,
    /// Frame height, px.
    pub height: u32,
    /// World rectangle shown, `[min_x, min_y, max_x, max_y]` m; pixel (0, 0) is its top-left.
    pub bounds: [f64; 4],
    /// Metres per pixel.
    pub mpp: f64,
    /// Robot body radius, m.
    pub robot_radius: f64,
    /// Front marker centre, m ahead of the axle centre along the heading.
    pub front_offset: f64,
    /// Rear marker centre, m behind the axle centre.
    pub rear_offset: f64,
    /// Marker disc radius, m.
    pub marker_radius: f64,
    pub body_rgb: [u8; 3],
    pub front_rgb: [u8; 3],
    pub rear_rgb: [u8; 3],
    /// Optical blur σ, px (0 = none).
    pub blur: f64,
}

impl CameraModel {
    /// Continuous pixel coordinates (u right, v down; pixel (i, j) covers
    /// `[i, i+1) × [j, j+1)`, its centre is `(i + 0.5, j + 0.5)`).
    pub fn world_to_pixel(&self, x: f64, y: f64) -> [f64; 2] {
        [
            (x - self.bounds[0]) / self.mpp,
            (self.bounds[3] - y) / self.mpp,
        ]
    }

    /// Inverse of [`CameraModel::world_to_pixel`].
    pub fn pixel_to_world(&self, u: f64, v: f64) -> [f64; 2] {
        [self.bounds[0] + u * self.mpp, self.bounds[3] - v * self.mpp]
    }

    pub fn meters_per_pixel(&self) -> f64 {
        self.mpp
    }

    /// Marker radius in px.
    pub fn marker_radius_px(&self) -> f64 {
        self.marker_radius / self.mpp
    }

    /// Body radius in px.
    pub fn robot_radius_px(&self) -> f64 {
        self.robot_radius / self.mpp
    }
}

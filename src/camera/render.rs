//! The renderer: an orthographic top-down camera over the map.
//!
//! The static scene is rasterised once in [`Camera::new`] with 4 × 4
//! supersampling per pixel (area anti-aliasing): floor, obstacles and unknown
//! cells from the occupancy grid, and — when `camera.show_zones` — slip zones
//! tinted green in proportion to how far their μ is below nominal
//! (`world.friction.zones`, masks by their per-cell μ; lowest μ wins).
//!
//! Zones with an `active` time window: [`Camera::render`] shows every zone
//! (the API has no time); [`Camera::render_at`] picks a background rendered
//! per interval between activity breakpoints, so a spill appears when it starts.
//!
//! Per frame only the robot's bounding box is composed onto a copy of that
//! background: the body disc and the two marker discs with analytic
//! edge coverage `clamp(r − d + ½, 0, 1)` (d = distance of the pixel centre
//! from the disc centre). That coverage is radially symmetric with a 1-px
//! linear ramp, so the sampled intensity-weighted centroid is unbiased to
//! ~10⁻³ px — which is what lets perception reach sub-pixel accuracy. (tiny-skia
//! quantises coverage vertically in quarter pixels, which biases centroids,
//! so it is used for people-facing drawing in [`super::view`] instead.)
//!
//! Sensor effects, in this fixed order so RNG streams stay deterministic:
//! 1. frame drop: one `f64` draw per frame, dropped if `< camera.drop_rate`;
//! 2. optical blur `camera.blur` (σ px): the background is blurred once, and
//!    only the robot box (plus the kernel's support) is re-blurred per frame;
//! 3. intensity noise `camera.noise` (σ in [0, 1] intensities): a table of
//!    Gaussian deviates (in 1/255 units, rounded, clipped to ±127) is drawn once
//!    from `stream(seed, "camera/noise-table")`; each frame row then adds a
//!    slice of it starting at a random offset drawn from the caller's stream.
//!    Noise is independent per channel. One `u64` draw per row.
//!
//! Trigonometry goes through `libm` so frames are bit-identical across machines.

use super::{CameraModel, palette};
use crate::model::Pose;
use crate::rng::{Stream, stream};
use crate::scenario::{ConfigError, Scenario};
use crate::world::{Cell, World};
use image::RgbImage;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

/// Largest frame side accepted, px.
pub const MAX_SIDE: u32 = 16384;
/// Length of the noise table, bytes (plus one row).
const NOISE_TABLE: usize = 1 << 20;
/// Supersampling factor per axis for the static background.
const SS: usize = 4;

/// A static background, valid from time `from` on (until the next layer).
#[derive(Clone)]
struct Layer {
    from: f64,
    /// As the sensor sees it (blurred if `blur > 0`).
    sensed: RgbImage,
    /// Sharp, only kept when blurring.
    sharp: Option<RgbImage>,
}

/// The camera: model, static background, sensor settings.
#[derive(Clone)]
pub struct Camera {
    model: CameraModel,
    /// Background with every zone shown (used by [`Camera::render`]).
    all_zones: Layer,
    /// Backgrounds per interval between zone activity breakpoints, sorted by
    /// start time (empty when no zone has an `active` window).
    timed: Vec<Layer>,
    /// Normalised 1D Gaussian kernel (empty: no blur).
    kernel: Vec<f32>,
    noise: f64,
    drop_rate: f64,
    /// Noise deviates in 1/255 units (empty when `noise == 0`).
    table: Vec<i8>,
}

impl Camera {
    /// Render the static background once. Panics with a clear message on a
    /// camera configuration [`Camera::try_new`] rejects (validated scenarios never do).
    pub fn new(s: &Scenario, world: &World) -> Camera {
        Self::try_new(s, world).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Check the `[camera]` settings against the world and build the pixel model,
    /// without rendering anything (validation uses this).
    pub fn model_for(s: &Scenario, world: &World) -> Result<CameraModel, ConfigError> {
        let c = &s.camera;
        let file = std::path::Path::new(&s.name);
        let err = |k: &str, m: String| ConfigError::new(file, Some(&format!("camera.{k}")), m);
        let mpp = c.meters_per_pixel;
        if !(mpp.is_finite() && mpp > 0.0) {
            return Err(err("meters_per_pixel", format!("must be > 0, got {mpp}")));
        }
        if !(c.noise.is_finite() && (0.0..=0.5).contains(&c.noise)) {
            return Err(err(
                "noise",
                format!("must be in [0, 0.5], got {}", c.noise),
            ));
        }
        if !(c.drop_rate.is_finite() && (0.0..=1.0).contains(&c.drop_rate)) {
            return Err(err(
                "drop_rate",
                format!("must be in [0, 1], got {}", c.drop_rate),
            ));
        }
        if !(c.blur.is_finite() && (0.0..=20.0).contains(&c.blur)) {
            return Err(err(
                "blur",
                format!("must be in [0, 20] px, got {}", c.blur),
            ));
        }
        let bounds = c.window.unwrap_or_else(|| world.grid.bounds());
        if !bounds.iter().all(|v| v.is_finite()) || bounds[2] <= bounds[0] || bounds[3] <= bounds[1]
        {
            return Err(err(
                "window",
                format!("must be [min_x, min_y, max_x, max_y] with max > min, got {bounds:?}"),
            ));
        }
        let side = |a: f64, b: f64| ((b - a) / mpp - 1e-6).ceil().max(1.0);
        let (w, h) = (side(bounds[0], bounds[2]), side(bounds[1], bounds[3]));
        if w > MAX_SIDE as f64 || h > MAX_SIDE as f64 {
            return Err(err(
                "meters_per_pixel",
                format!("gives a {w} × {h} px frame; the limit is {MAX_SIDE} px per side"),
            ));
        }
        let r = s.robot.radius;
        // Perception needs each marker (0.6·radius across) to cover at least 2 pixels.
        if 0.6 * r / mpp < 2.0 {
            return Err(err(
                "meters_per_pixel",
                format!(
                    "is too coarse for perception: the robot's markers would be {:.1} px across (need ≥ 2; use ≤ {:.4} m per pixel)",
                    0.6 * r / mpp,
                    0.3 * r
                ),
            ));
        }
        Ok(CameraModel {
            width: w as u32,
            height: h as u32,
            bounds,
            mpp,
            robot_radius: r,
            front_offset: 0.5 * r,
            rear_offset: 0.5 * r,
            marker_radius: 0.3 * r,
            body_rgb: palette::BODY,
            front_rgb: palette::FRONT,
            rear_rgb: palette::REAR,
            blur: c.blur,
        })
    }

    /// As [`Camera::new`], with bad `[camera]` keys as a [`ConfigError`].
    pub fn try_new(s: &Scenario, world: &World) -> Result<Camera, ConfigError> {
        let model = Self::model_for(s, world)?;
        let c = &s.camera;
        let kernel = gaussian_kernel(c.blur);
        let layer = |from: f64, t: Option<f64>| {
            let sharp = background(&model, world, c.show_zones, t);
            if kernel.is_empty() {
                Layer {
                    from,
                    sensed: sharp,
                    sharp: None,
                }
            } else {
                let mut b = sharp.clone();
                blur_region(&sharp, &mut b, &kernel, [0, 0, model.width, model.height]);
                Layer {
                    from,
                    sensed: b,
                    sharp: Some(sharp),
                }
            }
        };
        let all_zones = layer(f64::NEG_INFINITY, None);
        let mut breaks: Vec<f64> = world
            .friction
            .zones
            .iter()
            .filter_map(|z| z.active)
            .flatten()
            .filter(|t| t.is_finite())
            .collect();
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        let mut timed = Vec::new();
        if c.show_zones && !breaks.is_empty() {
            timed.push(layer(f64::NEG_INFINITY, Some(breaks[0] - 1.0)));
            for &b in &breaks {
                timed.push(layer(b, Some(b)));
            }
        }
        let table = if c.noise > 0.0 {
            let mut rng = stream(s.seed, "camera/noise-table");
            let sd = c.noise * 255.0;
            let row = 3 * model.width as usize;
            (0..NOISE_TABLE + row)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    (z * sd).round().clamp(-127.0, 127.0) as i8
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(Camera {
            model,
            all_zones,
            timed,
            kernel,
            noise: c.noise,
            drop_rate: c.drop_rate,
            table,
        })
    }

    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// The static background as the sensor sees it (no robot, no noise), every zone shown.
    pub fn background(&self) -> &RgbImage {
        &self.all_zones.sensed
    }

    /// The background at time `t`: only zones active at `t` are tinted.
    pub fn background_at(&self, t: f64) -> &RgbImage {
        &self.layer_at(t).sensed
    }

    fn layer_at(&self, t: f64) -> &Layer {
        self.timed
            .iter()
            .rev()
            .find(|l| t >= l.from)
            .unwrap_or(&self.all_zones)
    }

    /// A frame of the robot at `pose` with sensor effects; `None` = dropped.
    /// Every slip zone is shown regardless of its `active` window (see [`Camera::render_at`]).
    pub fn render(&self, pose: Pose, rng: &mut Stream) -> Option<RgbImage> {
        self.sense(&self.all_zones, pose, rng)
    }

    /// As [`Camera::render`] at simulated time `t`: zones are tinted only while active.
    pub fn render_at(&self, pose: Pose, t: f64, rng: &mut Stream) -> Option<RgbImage> {
        self.sense(self.layer_at(t), pose, rng)
    }

    /// A frame without noise or drop (blur still applies): for view frames.
    pub fn render_clean(&self, pose: Pose) -> RgbImage {
        self.compose(&self.all_zones, pose)
    }

    /// As [`Camera::render_clean`] at simulated time `t`.
    pub fn render_clean_at(&self, pose: Pose, t: f64) -> RgbImage {
        self.compose(self.layer_at(t), pose)
    }

    /// As [`Camera::render_at`], for perception alone: with the robot's `hint` (where it
    /// believes it is), only the window that [`perceive`](super::perceive()) reads is
    /// composed and noised; the rest of the frame is left black. When perception's
    /// hinted search, run here on that window, does not find the robot having read only
    /// the window's pixels, the whole frame is rendered instead. Either way
    /// `perceive(frame, model, Some(hint))` gives exactly what it gives on
    /// [`Camera::render_at`]'s frame, and `rng` ends in the same state (tested).
    ///
    /// `spare`, a frame of this camera's size that is no longer needed, is drawn into in
    /// place of a new one (its old pixels outside the window stay: perception never reads
    /// them, as the hinted search checked).
    pub fn render_window_at(
        &self,
        pose: Pose,
        t: f64,
        hint: Pose,
        rng: &mut Stream,
        spare: Option<RgbImage>,
    ) -> Option<RgbImage> {
        let layer = self.layer_at(t);
        let Some(window) = self.perception_window(hint) else {
            return self.sense(layer, pose, rng);
        };
        let replay = rng.clone();
        let m = &self.model;
        let d: f64 = rng.random();
        if d < self.drop_rate {
            return None;
        }
        let mut img = spare
            .filter(|f| f.dimensions() == (m.width, m.height))
            .unwrap_or_else(|| RgbImage::new(m.width, m.height));
        let row = 3 * m.width as usize;
        let (a, b) = (3 * window[0] as usize, 3 * window[2] as usize);
        let (j0, j1) = (window[1] as usize, window[3] as usize);
        let bg = layer.sensed.as_raw();
        for (dst, src) in img
            .chunks_exact_mut(row)
            .zip(bg.chunks_exact(row))
            .take(j1)
            .skip(j0)
        {
            dst[a..b].copy_from_slice(&src[a..b]);
        }
        self.draw(layer, pose, &mut img, window);
        self.add_noise_rows(&mut img, rng, window);
        match super::perceive::perceive_hinted(&img, m, hint, window) {
            super::perceive::Hinted::Found(_) => Some(img),
            super::perceive::Hinted::NeedsFrame => {
                *rng = replay;
                self.sense(layer, pose, rng)
            }
        }
    }

    /// The box perception's hinted search reads, with room for its centroid and body
    /// checks (reads past it make [`Camera::render_window_at`] render the whole frame).
    fn perception_window(&self, hint: Pose) -> Option<[u32; 4]> {
        let m = &self.model;
        let r = super::perceive::hint_rect(m, hint)?;
        let pad = (m.marker_radius_px() + 2.0 * m.blur).ceil() as u32 + 4;
        let w = [
            r[0].saturating_sub(pad),
            r[1].saturating_sub(pad),
            (r[2] + pad).min(m.width),
            (r[3] + pad).min(m.height),
        ];
        // A window that is most of the frame saves nothing.
        let area = |b: [u32; 4]| (b[2] - b[0]) as u64 * (b[3] - b[1]) as u64;
        (2 * area(w) < area([0, 0, m.width, m.height])).then_some(w)
    }

    /// Drop draw, composition, then noise (one draw per row).
    fn sense(&self, layer: &Layer, pose: Pose, rng: &mut Stream) -> Option<RgbImage> {
        let d: f64 = rng.random();
        if d < self.drop_rate {
            return None;
        }
        let mut img = self.compose(layer, pose);
        let full = [0, 0, self.model.width, self.model.height];
        self.add_noise_rows(&mut img, rng, full);
        Some(img)
    }

    /// Intensity noise on the columns and rows of `window`: one offset into the table is
    /// drawn for every row of the frame, in order, whether the row is in the window or not.
    fn add_noise_rows(&self, img: &mut RgbImage, rng: &mut Stream, window: [u32; 4]) {
        if self.noise <= 0.0 {
            return;
        }
        let row = 3 * self.model.width as usize;
        let span = self.table.len() - row;
        let (a, b) = (3 * window[0] as usize, 3 * window[2] as usize);
        let rows = window[1] as usize..window[3] as usize;
        for (j, line) in img.chunks_exact_mut(row).enumerate() {
            let off = rng.random_range(0..span);
            if rows.contains(&j) {
                add_noise(&mut line[a..b], &self.table[off + a..off + b]);
            }
        }
    }

    /// The robot composed over a copy of `layer`'s background.
    fn compose(&self, layer: &Layer, pose: Pose) -> RgbImage {
        let mut img = layer.sensed.clone();
        self.draw(
            layer,
            pose,
            &mut img,
            [0, 0, self.model.width, self.model.height],
        );
        img
    }

    /// Draw the robot onto `img` (which holds `layer`'s background) inside `window` only;
    /// every pixel is computed as on the whole frame.
    fn draw(&self, layer: &Layer, pose: Pose, img: &mut RgbImage, window: [u32; 4]) {
        let Some(bx) = self.robot_box(pose, 0) else {
            return;
        };
        let cut = |b: [u32; 4]| {
            let c = [
                b[0].max(window[0]),
                b[1].max(window[1]),
                b[2].min(window[2]),
                b[3].min(window[3]),
            ];
            [c[0], c[1], c[2].max(c[0]), c[3].max(c[1])]
        };
        match &layer.sharp {
            None => draw_robot(img, &self.model, pose, cut(bx)),
            Some(sharp) => {
                // Compose on the sharp background with room for the kernel, blur, copy back.
                let kr = (self.kernel.len() / 2) as u32;
                let outer = self.robot_box(pose, 2 * kr).expect("inner box exists");
                let inner = self.robot_box(pose, kr).expect("inner box exists");
                let (pw, ph) = (outer[2] - outer[0], outer[3] - outer[1]);
                let mut patch =
                    RgbImage::from_fn(pw, ph, |i, j| *sharp.get_pixel(outer[0] + i, outer[1] + j));
                let mut m = self.model.clone();
                let o = m.pixel_to_world(outer[0] as f64, outer[1] as f64);
                m.bounds = [o[0], m.bounds[1], m.bounds[2], o[1]];
                m.width = pw;
                m.height = ph;
                draw_robot(&mut patch, &m, pose, [0, 0, pw, ph]);
                let mut out = patch.clone();
                let rel = [
                    inner[0] - outer[0],
                    inner[1] - outer[1],
                    inner[2] - outer[0],
                    inner[3] - outer[1],
                ];
                blur_region(&patch, &mut out, &self.kernel, rel);
                let inner = cut(inner);
                for j in inner[1]..inner[3] {
                    for i in inner[0]..inner[2] {
                        img.put_pixel(i, j, *out.get_pixel(i - outer[0], j - outer[1]));
                    }
                }
            }
        }
    }

    /// Pixel box `[i0, j0, i1, j1)` around the robot grown by `pad` px, clipped to the frame.
    fn robot_box(&self, pose: Pose, pad: u32) -> Option<[u32; 4]> {
        let m = &self.model;
        let [u, v] = m.world_to_pixel(pose.x, pose.y);
        let r = m.robot_radius_px() + 1.0 + pad as f64;
        let clip = |a: f64, n: u32| a.floor().clamp(0.0, n as f64) as u32;
        let b = [
            clip(u - r, m.width),
            clip(v - r, m.height),
            clip(u + r + 1.0, m.width),
            clip(v + r + 1.0, m.height),
        ];
        (b[0] < b[2] && b[1] < b[3]).then_some(b)
    }
}

/// `line[k] = clamp(line[k] + noise[k], 0, 255)`; auto-vectorises.
#[inline]
fn add_noise(line: &mut [u8], noise: &[i8]) {
    for (p, &n) in line.iter_mut().zip(noise) {
        *p = (*p as i16 + n as i16).clamp(0, 255) as u8;
    }
}

/// Analytic disc coverage of the pixel whose centre is at distance² `d2`.
#[inline]
fn coverage(d2: f64, r: f64) -> f64 {
    if d2 <= (r - 0.5).max(0.0).powi(2) {
        1.0
    } else if d2 >= (r + 0.5).powi(2) {
        0.0
    } else {
        (r - d2.sqrt() + 0.5).clamp(0.0, 1.0)
    }
}

/// Compose body and markers over `img` within the pixel box `bx`.
fn draw_robot(img: &mut RgbImage, m: &CameraModel, pose: Pose, bx: [u32; 4]) {
    let [cu, cv] = m.world_to_pixel(pose.x, pose.y);
    // Heading in pixel coordinates (v points down).
    let (du, dv) = (libm::cos(pose.theta), -libm::sin(pose.theta));
    let fo = m.front_offset / m.mpp;
    let ro = m.rear_offset / m.mpp;
    let f = [cu + du * fo, cv + dv * fo];
    let b = [cu - du * ro, cv - dv * ro];
    let rb = m.robot_radius_px();
    let rm = m.marker_radius_px();
    let lerp = |c: [f64; 3], t: [u8; 3], a: f64| {
        [
            c[0] + (t[0] as f64 - c[0]) * a,
            c[1] + (t[1] as f64 - c[1]) * a,
            c[2] + (t[2] as f64 - c[2]) * a,
        ]
    };
    for j in bx[1]..bx[3] {
        let pv = j as f64 + 0.5;
        for i in bx[0]..bx[2] {
            let pu = i as f64 + 0.5;
            let ab = coverage((pu - cu).powi(2) + (pv - cv).powi(2), rb);
            if ab == 0.0 {
                continue;
            }
            let af = coverage((pu - f[0]).powi(2) + (pv - f[1]).powi(2), rm);
            let ar = coverage((pu - b[0]).powi(2) + (pv - b[1]).powi(2), rm);
            let px = img.get_pixel_mut(i, j);
            let mut c = [px[0] as f64, px[1] as f64, px[2] as f64];
            c = lerp(c, m.body_rgb, ab);
            c = lerp(c, m.front_rgb, af);
            c = lerp(c, m.rear_rgb, ar);
            px.0 = [c[0].round() as u8, c[1].round() as u8, c[2].round() as u8];
        }
    }
}

/// The static scene: 4 × 4 supersampled occupancy classes and zone tint.
/// With `t`, only zones active at `t` are shown; without, all of them.
fn background(m: &CameraModel, world: &World, show_zones: bool, t: Option<f64>) -> RgbImage {
    let g = &world.grid;
    let zones = &world.friction.zones;
    let nominal = world.friction.nominal;
    // Zone bounding boxes in pixels (rows/cols that need μ samples).
    let zone_px: Vec<[f64; 4]> = zones
        .iter()
        .map(|z| {
            let a = m.world_to_pixel(z.bbox[0], z.bbox[3]);
            let b = m.world_to_pixel(z.bbox[2], z.bbox[1]);
            [a[0] - 1.0, a[1] - 1.0, b[0] + 1.0, b[1] + 1.0]
        })
        .collect();
    let class =
        |x: f64, y: f64| -> Option<Cell> { g.world_to_cell(x, y).map(|(i, j)| g.cell(i, j)) };
    let sample = |x: f64, y: f64, zones_here: &[usize]| -> [f64; 3] {
        let c = match class(x, y) {
            None | Some(Cell::Unknown) => palette::UNKNOWN,
            Some(Cell::Occupied) => palette::OBSTACLE,
            Some(Cell::Free) => {
                let mut mu = nominal;
                for &k in zones_here {
                    if let Some(v) = zones[k].mu_at(x, y) {
                        mu = mu.min(v);
                    }
                }
                if mu < nominal && nominal > 0.0 {
                    let s = 0.25 + 0.75 * ((nominal - mu) / nominal).clamp(0.0, 1.0);
                    let f = palette::FLOOR;
                    let t = palette::ZONE;
                    return std::array::from_fn(|k| f[k] as f64 + (t[k] as f64 - f[k] as f64) * s);
                }
                palette::FLOOR
            }
        };
        [c[0] as f64, c[1] as f64, c[2] as f64]
    };
    let mut img = RgbImage::new(m.width, m.height);
    let step = m.mpp / SS as f64;
    let mut zones_here: Vec<usize> = Vec::new();
    for j in 0..m.height {
        for i in 0..m.width {
            zones_here.clear();
            if show_zones {
                let (u, v) = (i as f64, j as f64);
                zones_here.extend((0..zones.len()).filter(|&k| {
                    if t.is_some_and(|t| !zones[k].is_active(t)) {
                        return false;
                    }
                    let b = zone_px[k];
                    u >= b[0] && u <= b[2] && v >= b[1] && v <= b[3]
                }));
            }
            let [x0, y1] = m.pixel_to_world(i as f64, j as f64);
            // Fast path: the whole pixel footprint lies in one cell and no zone is near.
            if zones_here.is_empty() {
                let lo = g.world_to_cell(x0 + step * 0.5, y1 - m.mpp + step * 0.5);
                let hi = g.world_to_cell(x0 + m.mpp - step * 0.5, y1 - step * 0.5);
                if lo.is_some() && lo == hi {
                    let c = sample(x0 + 0.5 * m.mpp, y1 - 0.5 * m.mpp, &[]);
                    img.put_pixel(i, j, image::Rgb(c.map(|v| v.round() as u8)));
                    continue;
                }
            }
            let mut acc = [0.0; 3];
            for sj in 0..SS {
                for si in 0..SS {
                    let x = x0 + (si as f64 + 0.5) * step;
                    let y = y1 - (sj as f64 + 0.5) * step;
                    let c = sample(x, y, &zones_here);
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
            }
            let n = (SS * SS) as f64;
            img.put_pixel(i, j, image::Rgb(acc.map(|v| (v / n).round() as u8)));
        }
    }
    img
}

/// Normalised Gaussian kernel of σ px, radius ⌈3σ⌉; empty for σ < 0.05.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    if sigma < 0.05 {
        return Vec::new();
    }
    let r = (3.0 * sigma).ceil() as i32;
    let k: Vec<f64> = (-r..=r)
        .map(|i| libm::exp(-(i * i) as f64 / (2.0 * sigma * sigma)))
        .collect();
    let s: f64 = k.iter().sum();
    k.iter().map(|v| (v / s) as f32).collect()
}

/// Separable Gaussian blur of `src` into `dst` over box `[i0, j0, i1, j1)`
/// (edges clamp to `src`).
fn blur_region(src: &RgbImage, dst: &mut RgbImage, kernel: &[f32], bx: [u32; 4]) {
    let (w, h) = (src.width() as i64, src.height() as i64);
    let kr = (kernel.len() / 2) as i64;
    let [i0, j0, i1, j1] = bx.map(|v| v as i64);
    // Horizontal pass over rows j0−kr .. j1+kr (clamped), columns i0..i1.
    let ra = (j0 - kr).max(0);
    let rb = (j1 + kr).min(h);
    let bw = (i1 - i0) as usize;
    let mut tmp = vec![[0f32; 3]; bw * (rb - ra) as usize];
    let s = src.as_raw();
    for j in ra..rb {
        for i in i0..i1 {
            let mut acc = [0f32; 3];
            for (t, &kv) in kernel.iter().enumerate() {
                let ii = (i + t as i64 - kr).clamp(0, w - 1);
                let o = ((j * w + ii) * 3) as usize;
                for c in 0..3 {
                    acc[c] += kv * s[o + c] as f32;
                }
            }
            tmp[(j - ra) as usize * bw + (i - i0) as usize] = acc;
        }
    }
    for j in j0..j1 {
        for i in i0..i1 {
            let mut acc = [0f32; 3];
            for (t, &kv) in kernel.iter().enumerate() {
                let jj = (j + t as i64 - kr).clamp(0, h - 1);
                let p = tmp[(jj - ra) as usize * bw + (i - i0) as usize];
                for c in 0..3 {
                    acc[c] += kv * p[c];
                }
            }
            dst.put_pixel(
                i as u32,
                j as u32,
                image::Rgb(acc.map(|v| v.round().clamp(0.0, 255.0) as u8)),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::perceive;
    use crate::scenario::LoadedScenario;
    use crate::world::OccupancyGrid;

    /// A random map: free floor with occupied and unknown blocks (the default scenario's
    /// spill zones stay where they are, on the map or not).
    fn random_world(ls: &LoadedScenario, rng: &mut Stream) -> World {
        let (w, h) = (rng.random_range(100..320), rng.random_range(80..240));
        let mut g = OccupancyGrid::filled(w, h, 0.05, [0.0, 0.0], 0);
        for _ in 0..rng.random_range(0..12) {
            let (i0, j0) = (rng.random_range(0..w), rng.random_range(0..h));
            let (bw, bh) = (rng.random_range(1..30), rng.random_range(1..30));
            let v = if rng.random::<f64>() < 0.7 { 100 } else { -1 };
            for j in j0..(j0 + bh).min(h) {
                for i in i0..(i0 + bw).min(w) {
                    g.set(i, j, v);
                }
            }
        }
        World::with_grid(ls, g).expect("random map builds")
    }

    fn same(a: Option<perceive::Measurement>, b: Option<perceive::Measurement>) -> bool {
        let bits = |m: perceive::Measurement| {
            let mut v = vec![m.pose.x, m.pose.y, m.pose.theta];
            v.extend(m.cov.iter().flatten());
            v.into_iter().map(f64::to_bits).collect::<Vec<_>>()
        };
        a.map(bits) == b.map(bits)
    }

    /// The windowed render gives perception exactly what the whole frame gives it, with
    /// the noise stream left in the same state, on random maps, camera settings, poses
    /// and hints (near, off, far, none), drawing into fresh and reused buffers.
    #[test]
    fn windowed_render_perceives_as_the_whole_frame() {
        let mut rng = crate::rng::stream(7, "test/windowed-render");
        let (mut found, mut windowed, mut total) = (0, 0, 0);
        for map in 0..10 {
            let mut ls = LoadedScenario::embedded_default();
            let c = &mut ls.scenario.camera;
            c.meters_per_pixel = [0.02, 0.025, 0.035][map % 3];
            c.noise = [0.0, 0.02, 0.1][map % 3];
            c.blur = if map % 4 == 3 { 0.8 } else { 0.0 };
            c.drop_rate = if map % 5 == 4 { 0.3 } else { 0.0 };
            ls.scenario.seed = map as u64;
            let world = random_world(&ls, &mut rng);
            let cam = Camera::new(&ls.scenario, &world);
            let [x0, y0, x1, y1] = cam.model().bounds;
            let mut spare = None;
            for k in 0..40 {
                let pose = Pose::new(
                    x0 + (x1 - x0) * rng.random::<f64>(),
                    y0 + (y1 - y0) * rng.random::<f64>(),
                    std::f64::consts::TAU * rng.random::<f64>(),
                );
                let u: f64 = rng.random();
                let off = if u < 0.6 { 0.02 } else { 0.6 };
                let hint = match k % 10 {
                    9 => Pose::new(f64::NAN, f64::NAN, 0.0),
                    8 => Pose::new(x0 + (x1 - x0) * u, y0 + (y1 - y0) * (1.0 - u), 0.0),
                    _ => Pose::new(
                        pose.x + off * (rng.random::<f64>() - 0.5),
                        pose.y + off * (rng.random::<f64>() - 0.5),
                        pose.theta + 0.1 * (rng.random::<f64>() - 0.5),
                    ),
                };
                let t = 60.0 * rng.random::<f64>();
                let seed: u64 = rng.random();
                let (mut a, mut b) = (stream(seed, "camera"), stream(seed, "camera"));
                let full = cam.render_at(pose, t, &mut a);
                let win = cam.render_window_at(pose, t, hint, &mut b, spare.take());
                assert_eq!(
                    a.random::<u64>(),
                    b.random::<u64>(),
                    "map {map} pose {k}: stream"
                );
                assert_eq!(full.is_some(), win.is_some(), "map {map} pose {k}: drop");
                let (Some(full), Some(win)) = (full, win) else {
                    continue;
                };
                let zf = perceive::perceive(&full, cam.model(), Some(hint));
                let zw = perceive::perceive(&win, cam.model(), Some(hint));
                assert!(same(zf, zw), "map {map} pose {k}: {zf:?} vs {zw:?}");
                total += 1;
                found += zf.is_some() as usize;
                windowed += (win != full) as usize;
                if k % 2 == 0 {
                    spare = Some(win);
                }
            }
        }
        // Not vacuous: most frames were windowed, and most found the robot.
        assert!(2 * windowed > total, "{windowed} of {total} windowed");
        assert!(2 * found > total, "{found} of {total} found");
    }
}

//! Perception: an RGB frame → the robot's pose (x, y, θ) and its covariance.
//!
//! This is the camera reading z_t the particle filter weighs and the paper's
//! threshold detector compares against the estimate. It reads pixels only:
//! its inputs are the frame, the [`CameraModel`] (mapping, marker colours and
//! offsets) and optionally a predicted pose to search near first.
//!
//! Steps:
//! 1. **Colour measures.** For marker colour F, `a = 3F − (ΣF)·(1,1,1)` is a
//!    chroma direction (zero on any neutral grey); `m(p) = a·p − a·body` is 0 on
//!    the body, floor, obstacles and unknown cells, negative on green zone tint
//!    and on the other marker, and linear in the marker's coverage α.
//! 2. **Segmentation.** Pixels with `m > 0.45·contrast` (on 3 × 3 box sums of m,
//!    which divide the noise by 3, when markers are ≥ 2 px in radius; the whole-frame
//!    search tries plain pixels first, which is faster) are grouped into
//!    4-connected components; components of the wrong size are discarded.
//! 3. **Pairing.** Front/rear components whose separation matches the marker
//!    spacing (±20 %) are candidate robots, best match first (nearest the hint
//!    if one is given).
//! 4. **Sub-pixel centroids.** Each marker's centroid is the `max(m, 0)`-weighted
//!    mean over a disc window (marker radius + 1.5 px + 2σ_blur), iterated so the
//!    window is centred on the result. Windows must lie fully inside the frame
//!    and components must not touch its border (a marker cut by the frame edge
//!    would bias the pose), and the body must be visible around the axle.
//! 5. **Pose.** The axle centre lies on the front–rear segment at the model's
//!    offsets; θ is the segment's direction.
//! 6. **Covariance.** Per marker, `Var(c) = σ_m² Σ (p_i − c)(p_i − c)ᵀ / W²`
//!    (first-order propagation of pixel noise through the weighted mean), σ_m²
//!    estimated from the window's background ring, plus a 0.02 px floor for
//!    model error; then propagated to (x, y, θ) through the Jacobian of step 5.
//!
//! Returns `None` for no robot, a robot partly out of view, or an ambiguous scene.

use super::CameraModel;
use crate::model::Pose;
use image::RgbImage;

/// A camera pose reading and its covariance (x, y in m, θ in rad).
#[derive(Clone, Copy, Debug)]
pub struct Measurement {
    pub pose: Pose,
    pub cov: [[f64; 3]; 3],
}

/// Give up when the search area holds more candidate blobs than this.
const MAX_COMPONENTS: usize = 4096;
/// Detection threshold as a fraction of marker contrast.
const THRESHOLD: f64 = 0.45;

/// Find the robot in `frame`. With a `hint`, search a window around it first,
/// then fall back to the whole frame.
pub fn perceive(frame: &RgbImage, model: &CameraModel, hint: Option<Pose>) -> Option<Measurement> {
    if frame.width() != model.width || frame.height() != model.height {
        return None;
    }
    let full = [0, 0, model.width, model.height];
    if let Some(h) = hint
        && let Some(rect) = hint_rect(model, h)
    {
        let [u, v] = model.world_to_pixel(h.x, h.y);
        let mut reads = Reads::within(full);
        if let Some(m) = search(frame, model, rect, Some([u, v]), true, &mut reads) {
            return Some(m);
        }
        if rect == full {
            return None;
        }
    }
    // Whole frame: the plain threshold is twice as fast and enough at low
    // noise; retry with the 3 × 3 box sums when it finds nothing.
    let mut reads = Reads::within(full);
    search(frame, model, full, None, false, &mut reads)
        .or_else(|| search(frame, model, full, None, true, &mut reads))
}

/// The pixel box `[i0, j0, i1, j1)` that [`perceive`] searches first around `hint`, or
/// `None` when it searches the whole frame straight away (no finite hint, or a box
/// outside the frame).
pub fn hint_rect(model: &CameraModel, hint: Pose) -> Option<[u32; 4]> {
    if !(hint.x.is_finite() && hint.y.is_finite()) {
        return None;
    }
    let [u, v] = model.world_to_pixel(hint.x, hint.y);
    let half = model.robot_radius_px() + 12.0 + 0.3 / model.mpp;
    let clip = |a: f64, n: u32| a.floor().clamp(0.0, n as f64) as u32;
    let rect = [
        clip(u - half, model.width),
        clip(v - half, model.height),
        clip(u + half, model.width),
        clip(v + half, model.height),
    ];
    (rect[0] < rect[2] && rect[1] < rect[3]).then_some(rect)
}

/// What the hinted search of [`perceive`] makes of a frame whose pixels are known only
/// in the box `known` (the renderer's window, [`super::Camera::render_window_at`]).
#[derive(Clone, Copy, Debug)]
pub enum Hinted {
    /// Found, having read only known pixels: [`perceive`] returns this measurement for
    /// any frame that agrees with this one inside `known`.
    Found(Measurement),
    /// Not found near the hint (or a read fell outside `known`): [`perceive`] would go
    /// on to search the whole frame, so the whole frame is needed.
    NeedsFrame,
}

/// The hinted search alone, on a frame known only inside `known` (see [`Hinted`]).
pub fn perceive_hinted(
    frame: &RgbImage,
    model: &CameraModel,
    hint: Pose,
    known: [u32; 4],
) -> Hinted {
    if frame.width() != model.width || frame.height() != model.height {
        return Hinted::NeedsFrame;
    }
    let Some(rect) = hint_rect(model, hint) else {
        return Hinted::NeedsFrame;
    };
    let inside = known[0] <= rect[0] && known[1] <= rect[1] && rect[2] <= known[2];
    if !(inside && rect[3] <= known[3]) {
        return Hinted::NeedsFrame;
    }
    let [u, v] = model.world_to_pixel(hint.x, hint.y);
    let mut reads = Reads::within(known);
    match search(frame, model, rect, Some([u, v]), true, &mut reads) {
        Some(m) if !reads.strayed => Hinted::Found(m),
        _ => Hinted::NeedsFrame,
    }
}

/// The pixels a search may read: reads outside `known` mark it as strayed (its result
/// then says nothing about the real frame). On a whole frame nothing ever strays: the
/// centroid and body checks stay a pixel inside the frame on their own.
struct Reads {
    known: [u32; 4],
    strayed: bool,
}

impl Reads {
    fn within(known: [u32; 4]) -> Reads {
        Reads {
            known,
            strayed: false,
        }
    }

    /// Note a read of the box `[i0, i1) × [j0, j1)`; false when it leaves `known`.
    fn check(&mut self, i0: usize, j0: usize, i1: usize, j1: usize) -> bool {
        let k = self.known.map(|v| v as usize);
        let ok = i0 >= k[0] && j0 >= k[1] && i1 <= k[2] && j1 <= k[3];
        self.strayed |= !ok;
        ok
    }
}

/// A marker colour's measure: coefficients and the body's value.
#[derive(Clone, Copy)]
struct Measure {
    a: [i32; 3],
    /// |a|.
    norm: f64,
    base: i32,
    contrast: i32,
}

impl Measure {
    fn new(marker: [u8; 3], body: [u8; 3]) -> Measure {
        let s: i32 = marker.iter().map(|&v| v as i32).sum();
        let a = marker.map(|v| 3 * v as i32 - s);
        let dot = |p: [u8; 3]| a[0] * p[0] as i32 + a[1] * p[1] as i32 + a[2] * p[2] as i32;
        let base = dot(body);
        Measure {
            a,
            norm: (a.iter().map(|&v| (v * v) as f64).sum::<f64>()).sqrt(),
            base,
            contrast: dot(marker) - base,
        }
    }

    #[inline]
    fn at(&self, p: &[u8]) -> i32 {
        self.a[0] * p[0] as i32 + self.a[1] * p[1] as i32 + self.a[2] * p[2] as i32 - self.base
    }
}

#[derive(Clone, Copy, Debug)]
struct Blob {
    n: usize,
    c: [f64; 2],
    border: bool,
}

/// Search pixel box `rect` = `[i0, j0, i1, j1)`.
fn search(
    frame: &RgbImage,
    model: &CameraModel,
    rect: [u32; 4],
    hint_px: Option<[f64; 2]>,
    smooth: bool,
    reads: &mut Reads,
) -> Option<Measurement> {
    let rpx = model.marker_radius_px();
    if rpx < 1.0 {
        return None;
    }
    let mf = Measure::new(model.front_rgb, model.body_rgb);
    let mr = Measure::new(model.rear_rgb, model.body_rgb);
    if mf.contrast <= 0 || mr.contrast <= 0 {
        return None;
    }
    // Detection runs on 3 × 3 box sums of the measures (noise ÷ 3) when the
    // markers are big enough to survive it; centroids use the raw pixels.
    if smooth && rpx < 2.0 && hint_px.is_none() {
        return None; // the plain pass already ran
    }
    let smooth = smooth && rpx >= 2.0;
    let gain = if smooth { 9.0 } else { 1.0 };
    let tf = (gain * THRESHOLD * mf.contrast as f64) as i32;
    let tr = (gain * THRESHOLD * mr.contrast as f64) as i32;
    let (w, h) = (model.width as usize, model.height as usize);
    let [i0, j0, i1, j1] = rect.map(|v| v as usize);
    let (rw, rh) = (i1 - i0, j1 - j0);
    let (class, any) = classify(frame, rect, &mf, &mr, [tf, tr], smooth);
    if !any {
        return None;
    }
    let mut class = class;
    let area = std::f64::consts::PI * rpx * rpx;
    let size_ok = |b: &Blob| {
        let n = b.n as f64;
        n >= (0.4 * area).max(2.0) && n <= 2.2 * area + 4.0 + 8.0 * model.blur * rpx
    };
    // Connected components (4-neighbourhood), flood fill from each unvisited pixel;
    // only blobs of a marker's size are kept.
    let mut fronts = Vec::new();
    let mut rears = Vec::new();
    let mut stack = Vec::new();
    for start in 0..class.len() {
        let k = class[start];
        if k == 0 || k > 2 {
            continue;
        }
        let mut blob = Blob {
            n: 0,
            c: [0.0; 2],
            border: false,
        };
        class[start] = 4; // visited
        stack.push(start);
        while let Some(q) = stack.pop() {
            let (x, y) = (q % rw, q / rw);
            let (gx, gy) = (x + i0, y + j0);
            blob.n += 1;
            blob.c[0] += gx as f64 + 0.5;
            blob.c[1] += gy as f64 + 0.5;
            blob.border |= gx == 0 || gy == 0 || gx + 1 == w || gy + 1 == h;
            // Reaching the edge of a sub-rect means the blob may continue outside it.
            blob.border |= x == 0 || y == 0 || x + 1 == rw || y + 1 == rh;
            let mut push = |p: usize| {
                if class[p] == k {
                    class[p] = 4;
                    stack.push(p);
                }
            };
            if x > 0 {
                push(q - 1);
            }
            if x + 1 < rw {
                push(q + 1);
            }
            if y > 0 {
                push(q - rw);
            }
            if y + 1 < rh {
                push(q + rw);
            }
        }
        blob.c = blob.c.map(|v| v / blob.n as f64);
        if !size_ok(&blob) {
            continue;
        }
        if k == 1 {
            fronts.push(blob);
        } else {
            rears.push(blob);
        }
        if fronts.len() + rears.len() > MAX_COMPONENTS {
            return None;
        }
    }
    let spacing = (model.front_offset + model.rear_offset) / model.mpp;
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (a, f) in fronts.iter().enumerate() {
        for (b, r) in rears.iter().enumerate() {
            let d = libm::hypot(f.c[0] - r.c[0], f.c[1] - r.c[1]);
            if (d - spacing).abs() <= 0.2 * spacing + 1.5 {
                let mut score = (d - spacing).abs();
                if let Some(hp) = hint_px {
                    let m = [(f.c[0] + r.c[0]) / 2.0, (f.c[1] + r.c[1]) / 2.0];
                    score += 0.05 * libm::hypot(m[0] - hp[0], m[1] - hp[1]);
                }
                pairs.push((score, a, b));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    for &(_, a, b) in pairs.iter().take(8) {
        let (f, r) = (&fronts[a], &rears[b]);
        if f.border || r.border {
            continue;
        }
        let cf = centroid(frame, model, &mf, f.c, reads);
        let cr = cf
            .as_ref()
            .and_then(|_| centroid(frame, model, &mr, r.c, reads));
        if reads.strayed {
            return None;
        }
        let (Some(cf), Some(cr)) = (cf, cr) else {
            continue;
        };
        let m = pose_from(model, frame, &cf, &cr, spacing, reads);
        if reads.strayed {
            return None;
        }
        if m.is_some() {
            return m;
        }
    }
    None
}

/// Class per pixel of `rect`: 1 = front, 2 = rear, 0 = neither, by thresholding
/// the measures (3 × 3 box sums when `smooth`; outside the rect counts as 0).
fn classify(
    frame: &RgbImage,
    rect: [u32; 4],
    mf: &Measure,
    mr: &Measure,
    t: [i32; 2],
    smooth: bool,
) -> (Vec<u8>, bool) {
    let w = frame.width() as usize;
    let [i0, j0, i1, j1] = rect.map(|v| v as usize);
    let (rw, rh) = (i1 - i0, j1 - j0);
    let raw = frame.as_raw();
    let mut class = vec![0u8; rw * rh];
    let mut any = false;
    // Raw measures of row j of the rect into `f`, `r`.
    let measures = |j: usize, f: &mut [i32], r: &mut [i32]| {
        let row = &raw[((j0 + j) * w + i0) * 3..((j0 + j) * w + i1) * 3];
        for ((p, a), b) in row.chunks_exact(3).zip(f.iter_mut()).zip(r.iter_mut()) {
            *a = mf.at(p);
            *b = mr.at(p);
        }
    };
    let (mut f, mut r) = (vec![0i32; rw], vec![0i32; rw]);
    if !smooth {
        for j in 0..rh {
            measures(j, &mut f, &mut r);
            let out = &mut class[j * rw..(j + 1) * rw];
            for ((o, a), b) in out.iter_mut().zip(&f).zip(&r) {
                let (x, y) = (*a > t[0], *b > t[1]);
                *o = x as u8 | ((y as u8) << 1);
                any |= x | y;
            }
        }
        return (class, any);
    }
    // Horizontal 3-sums of rows j − 2, j − 1, j in a ring of three slots.
    let mut hf = [vec![0i32; rw], vec![0i32; rw], vec![0i32; rw]];
    let mut hr = [vec![0i32; rw], vec![0i32; rw], vec![0i32; rw]];
    let (mut vf, mut vr) = (vec![0i32; rw], vec![0i32; rw]);
    for j in 0..=rh {
        let k = j % 3;
        if j < rh {
            measures(j, &mut f, &mut r);
            hsum3(&f, &mut hf[k]);
            hsum3(&r, &mut hr[k]);
        } else {
            hf[k].fill(0);
            hr[k].fill(0);
        }
        if j == 0 {
            continue;
        }
        // Emit row j − 1 (slots hold rows j − 2, j − 1, j; zeros where none).
        vsum3(&hf, &mut vf);
        vsum3(&hr, &mut vr);
        let c = j - 1;
        let out = &mut class[c * rw..(c + 1) * rw];
        let mut hit = false;
        for ((o, a), b) in out.iter_mut().zip(&vf).zip(&vr) {
            let (x, y) = (*a > t[0], *b > t[1]);
            *o = x as u8 | ((y as u8) << 1);
            hit |= x | y;
        }
        any |= hit;
    }
    (class, any)
}

/// `dst[i] = src[i − 1] + src[i] + src[i + 1]` (missing neighbours count 0).
fn hsum3(src: &[i32], dst: &mut [i32]) {
    let n = src.len();
    if n < 3 {
        let s: i32 = src.iter().sum();
        dst.fill(s);
        return;
    }
    dst[0] = src[0] + src[1];
    dst[n - 1] = src[n - 2] + src[n - 1];
    for (d, w) in dst[1..n - 1].iter_mut().zip(src.windows(3)) {
        *d = w[0] + w[1] + w[2];
    }
}

/// `dst = a + b + c` element-wise.
fn vsum3(rows: &[Vec<i32>; 3], dst: &mut [i32]) {
    for (((d, a), b), c) in dst.iter_mut().zip(&rows[0]).zip(&rows[1]).zip(&rows[2]) {
        *d = a + b + c;
    }
}

/// A refined marker centroid in pixel coordinates and its 2×2 covariance.
struct Centroid {
    c: [f64; 2],
    cov: [[f64; 2]; 2],
    /// Estimated pixel noise σ per channel, intensity levels.
    noise: f64,
}

/// Weighted centroid of `max(m, 0)` over a disc window around `start`, twice re-centred.
fn centroid(
    frame: &RgbImage,
    model: &CameraModel,
    m: &Measure,
    start: [f64; 2],
    reads: &mut Reads,
) -> Option<Centroid> {
    let rpx = model.marker_radius_px();
    let rw = rpx + 1.5 + 2.0 * model.blur;
    let ring = rpx + 1.0 + 2.0 * model.blur;
    let (w, h) = (model.width as f64, model.height as f64);
    let raw = frame.as_raw();
    let stride = model.width as usize;
    let mut c = start;
    let mut out = None;
    for _ in 0..3 {
        if c[0] - rw < 1.0 || c[1] - rw < 1.0 || c[0] + rw > w - 1.0 || c[1] + rw > h - 1.0 {
            return None;
        }
        let (ia, ib) = ((c[0] - rw).floor() as usize, (c[0] + rw).ceil() as usize);
        let (ja, jb) = ((c[1] - rw).floor() as usize, (c[1] + rw).ceil() as usize);
        if !reads.check(ia, ja, ib, jb) {
            return None;
        }
        let mut sw = 0.0;
        let mut su = 0.0;
        let mut sv = 0.0;
        let mut pix: Vec<[f64; 3]> = Vec::with_capacity((ib - ia) * (jb - ja));
        let mut ring_sq = 0.0;
        let mut ring_n = 0usize;
        for j in ja..jb {
            let pv = j as f64 + 0.5;
            for i in ia..ib {
                let pu = i as f64 + 0.5;
                let d2 = (pu - c[0]).powi(2) + (pv - c[1]).powi(2);
                if d2 > rw * rw {
                    continue;
                }
                let o = (j * stride + i) * 3;
                let v = m.at(&raw[o..o + 3]) as f64;
                if d2 > ring * ring {
                    ring_sq += v * v;
                    ring_n += 1;
                }
                let wt = v.max(0.0);
                sw += wt;
                su += wt * pu;
                sv += wt * pv;
                pix.push([pu, pv, v]);
            }
        }
        // Too little marker signal for a marker of this size.
        if sw < 0.3 * m.contrast as f64 * std::f64::consts::PI * rpx * rpx {
            return None;
        }
        let nc = [su / sw, sv / sw];
        let var_m = if ring_n >= 4 {
            ring_sq / ring_n as f64
        } else {
            (0.02 * m.contrast as f64).powi(2)
        };
        let mut s = [[0.0; 2]; 2];
        // A pixel's weight max(m, 0) carries the full noise variance where the
        // marker signal is well above noise, about half of it where there is no
        // signal (the variance of a clipped Gaussian is 0.34 σ²; its mean shift
        // pulls towards the window centre, which the re-centring removes).
        let sd_m = var_m.sqrt();
        for p in &pix {
            let (du, dv) = (p[0] - nc[0], p[1] - nc[1]);
            let f = if p[2] > 2.0 * sd_m { 1.0 } else { 0.5 };
            s[0][0] += f * du * du;
            s[0][1] += f * du * dv;
            s[1][1] += f * dv * dv;
        }
        let k = var_m / (sw * sw);
        let floor = 0.02f64.powi(2);
        let cov = [
            [k * s[0][0] + floor, k * s[0][1]],
            [k * s[0][1], k * s[1][1] + floor],
        ];
        let moved = libm::hypot(nc[0] - c[0], nc[1] - c[1]);
        c = nc;
        out = Some(Centroid {
            c,
            cov,
            noise: var_m.sqrt() / m.norm,
        });
        if moved < 1e-3 {
            break;
        }
    }
    out
}

/// Pose and covariance from the two marker centroids; checks spacing and body.
fn pose_from(
    model: &CameraModel,
    frame: &RgbImage,
    f: &Centroid,
    r: &Centroid,
    spacing: f64,
    reads: &mut Reads,
) -> Option<Measurement> {
    let (du, dv) = (f.c[0] - r.c[0], f.c[1] - r.c[1]);
    let d = libm::hypot(du, dv);
    if (d - spacing).abs() > 0.15 * spacing + 0.5 {
        return None;
    }
    let (af, ar) = (model.front_offset, model.rear_offset);
    let t = af / (af + ar); // axle = f + t (r − f)
    let cu = f.c[0] + t * (r.c[0] - f.c[0]);
    let cv = f.c[1] + t * (r.c[1] - f.c[1]);
    // Body must be visible around the axle: 3 × 3 means at the centre and both
    // sides across the heading match the body colour within a tolerance that
    // grows with the pixel noise estimated at the markers.
    let (nu, nv) = (-dv / d, du / d);
    let side = 0.6 * model.robot_radius_px();
    let sd = f.noise.max(r.noise);
    let tol = 3.0 * 60.0 + 4.0 * sd;
    for s in [-1.0, 0.0, 1.0] {
        let (pu, pv) = (cu + s * side * nu, cv + s * side * nv);
        if pu < 1.0 || pv < 1.0 || pu >= model.width as f64 - 1.0 || pv >= model.height as f64 - 1.0
        {
            return None;
        }
        let (pi, pj) = (pu as u32, pv as u32);
        let (i, j) = (pi as usize, pj as usize);
        if !reads.check(i - 1, j - 1, i + 2, j + 2) {
            return None;
        }
        let mut mean = [0.0f64; 3];
        for j in pj - 1..=pj + 1 {
            for i in pi - 1..=pi + 1 {
                let p = frame.get_pixel(i, j).0;
                for k in 0..3 {
                    mean[k] += p[k] as f64 / 9.0;
                }
            }
        }
        let diff: f64 = (0..3)
            .map(|k| (mean[k] - model.body_rgb[k] as f64).abs())
            .sum();
        if diff > tol {
            return None;
        }
    }
    let [x, y] = model.pixel_to_world(cu, cv);
    // World direction: v points down.
    let (dx, dy) = (du * model.mpp, -dv * model.mpp);
    let theta = libm::atan2(dy, dx);
    // World covariances of the two centroids (y flips the sign of the cross term).
    let m2 = model.mpp * model.mpp;
    let world = |c: &[[f64; 2]; 2]| [[c[0][0] * m2, -c[0][1] * m2], [-c[0][1] * m2, c[1][1] * m2]];
    let (cf, cr) = (world(&f.cov), world(&r.cov));
    // Jacobian of (x, y, θ) w.r.t. (fx, fy, rx, ry).
    let dd = dx * dx + dy * dy;
    let jac = [
        [1.0 - t, 0.0, t, 0.0],
        [0.0, 1.0 - t, 0.0, t],
        [-dy / dd, dx / dd, dy / dd, -dx / dd],
    ];
    let mut sig = [[0.0; 4]; 4];
    for a in 0..2 {
        for b in 0..2 {
            sig[a][b] = cf[a][b];
            sig[2 + a][2 + b] = cr[a][b];
        }
    }
    let mut cov = [[0.0; 3]; 3];
    for (i, ji) in jac.iter().enumerate() {
        for (k, jk) in jac.iter().enumerate() {
            let mut s = 0.0;
            for a in 0..4 {
                for b in 0..4 {
                    s += ji[a] * sig[a][b] * jk[b];
                }
            }
            cov[i][k] = s;
        }
    }
    Some(Measurement {
        pose: Pose::new(x, y, theta),
        cov,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::palette;
    use rand::RngExt;

    #[test]
    fn measures_are_zero_on_neutral_and_negative_on_tint() {
        let mf = Measure::new(palette::FRONT, palette::BODY);
        let mr = Measure::new(palette::REAR, palette::BODY);
        for g in [0u8, 46, 84, 128, 212, 255] {
            assert_eq!(mf.at(&[g, g, g]), mf.at(&palette::BODY));
            assert_eq!(mf.at(&[g, g, g]), 0);
            assert_eq!(mr.at(&[g, g, g]), 0);
        }
        assert!(mf.at(&palette::ZONE) < 0 && mr.at(&palette::ZONE) < 0);
        assert!(mf.at(&palette::REAR) < 0 && mr.at(&palette::FRONT) < 0);
        assert!(mf.contrast > 0 && mr.contrast > 0);
    }

    #[test]
    fn smoothed_classification_matches_brute_force_box_sums() {
        let mut rng = crate::rng::stream(1, "test");
        let (w, h) = (23u32, 17u32);
        let img = RgbImage::from_fn(w, h, |_, _| {
            image::Rgb([rng.random(), rng.random(), rng.random()])
        });
        let mf = Measure::new(palette::FRONT, palette::BODY);
        let mr = Measure::new(palette::REAR, palette::BODY);
        let rect = [2, 3, 20, 15];
        let t = [20_000, 15_000];
        let (class, _) = classify(&img, rect, &mf, &mr, t, true);
        let rw = (rect[2] - rect[0]) as i64;
        for j in rect[1]..rect[3] {
            for i in rect[0]..rect[2] {
                let (mut sf, mut sr) = (0, 0);
                for dj in -1i64..=1 {
                    for di in -1i64..=1 {
                        let (x, y) = (i as i64 + di, j as i64 + dj);
                        if x < rect[0] as i64
                            || y < rect[1] as i64
                            || x >= rect[2] as i64
                            || y >= rect[3] as i64
                        {
                            continue;
                        }
                        let p = img.get_pixel(x as u32, y as u32).0;
                        sf += mf.at(&p);
                        sr += mr.at(&p);
                    }
                }
                let want = (sf > t[0]) as u8 | (((sr > t[1]) as u8) << 1);
                let k = ((j - rect[1]) as i64 * rw + (i - rect[0]) as i64) as usize;
                assert_eq!(class[k], want, "pixel ({i}, {j})");
            }
        }
    }
}

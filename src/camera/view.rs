//! The annotated view for people (`frames/view_*.png`).
//!
//! Draws, on a copy of a camera frame, with tiny-skia (anti-aliased): the
//! planned path (yellow polyline), particles (orange dots), the true pose
//! (green outline + heading), the camera measurement (magenta cross +
//! heading), the filter estimate (cyan outline + heading), and a red bar
//! across the top once a fault is declared (an amber strip at the bottom
//! while a fault is active in the simulation). tiny-skia has no text; labels
//! can be added later.

use super::CameraModel;
use crate::model::Pose;
use image::RgbImage;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform};

/// What to draw over a frame.
pub struct ViewOverlay<'a> {
    pub true_pose: Pose,
    pub measured: Option<Pose>,
    pub estimate: Option<Pose>,
    pub particles: &'a [Pose],
    /// World polyline.
    pub path: &'a [[f64; 2]],
    pub fault_declared: bool,
    pub fault_active: bool,
}

fn paint(r: u8, g: u8, b: u8, a: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(r, g, b, a));
    p.anti_alias = true;
    p
}

/// Annotate a copy of `frame`.
pub fn annotate(frame: &RgbImage, model: &CameraModel, overlay: &ViewOverlay) -> RgbImage {
    let (w, h) = (frame.width(), frame.height());
    let Some(mut pm) = Pixmap::new(w, h) else {
        return frame.clone();
    };
    for (d, s) in pm
        .data_mut()
        .chunks_exact_mut(4)
        .zip(frame.as_raw().chunks_exact(3))
    {
        d.copy_from_slice(&[s[0], s[1], s[2], 255]);
    }
    let px = |x: f64, y: f64| {
        let p = model.world_to_pixel(x, y);
        (p[0] as f32, p[1] as f32)
    };
    let id = Transform::identity();
    let rpx = model.robot_radius_px() as f32;
    let line_w = (rpx / 6.0).clamp(1.0, 3.0);

    // Path.
    if overlay.path.len() >= 2 {
        let mut pb = PathBuilder::new();
        let (x, y) = px(overlay.path[0][0], overlay.path[0][1]);
        pb.move_to(x, y);
        for q in &overlay.path[1..] {
            let (x, y) = px(q[0], q[1]);
            pb.line_to(x, y);
        }
        if let Some(p) = pb.finish() {
            let s = Stroke {
                width: line_w,
                ..Stroke::default()
            };
            pm.stroke_path(&p, &paint(235, 200, 30, 220), &s, id, None);
        }
    }
    // Particles.
    if !overlay.particles.is_empty() {
        let mut pb = PathBuilder::new();
        let r = (rpx / 12.0).clamp(0.6, 1.5);
        for q in overlay.particles {
            let (x, y) = px(q.x, q.y);
            if x > -2.0 && y > -2.0 && x < w as f32 + 2.0 && y < h as f32 + 2.0 {
                pb.push_circle(x, y, r);
            }
        }
        if let Some(p) = pb.finish() {
            pm.fill_path(&p, &paint(255, 140, 0, 160), FillRule::Winding, id, None);
        }
    }
    let pose_mark = |pm: &mut Pixmap, q: Pose, col: Paint, radius: f32| {
        let (x, y) = px(q.x, q.y);
        let s = Stroke {
            width: line_w,
            ..Stroke::default()
        };
        let mut pb = PathBuilder::new();
        pb.push_circle(x, y, radius);
        pb.move_to(x, y);
        let l = radius * 1.6;
        pb.line_to(x + l * q.theta.cos() as f32, y - l * q.theta.sin() as f32);
        if let Some(p) = pb.finish() {
            pm.stroke_path(&p, &col, &s, id, None);
        }
    };
    pose_mark(
        &mut pm,
        overlay.true_pose,
        paint(0, 200, 0, 255),
        rpx + 2.0 * line_w,
    );
    if let Some(e) = overlay.estimate {
        pose_mark(&mut pm, e, paint(0, 220, 255, 255), rpx + 4.0 * line_w);
    }
    if let Some(m) = overlay.measured {
        let (x, y) = px(m.x, m.y);
        let a = rpx * 0.6;
        let mut pb = PathBuilder::new();
        pb.move_to(x - a, y - a);
        pb.line_to(x + a, y + a);
        pb.move_to(x - a, y + a);
        pb.line_to(x + a, y - a);
        pb.move_to(x, y);
        let l = rpx * 2.2;
        pb.line_to(x + l * m.theta.cos() as f32, y - l * m.theta.sin() as f32);
        if let Some(p) = pb.finish() {
            let s = Stroke {
                width: line_w,
                ..Stroke::default()
            };
            pm.stroke_path(&p, &paint(255, 0, 255, 255), &s, id, None);
        }
    }
    let bar = ((h as f32) * 0.04).clamp(6.0, 24.0);
    if overlay.fault_active
        && let Some(r) = Rect::from_xywh(0.0, h as f32 - bar * 0.5, w as f32, bar * 0.5)
    {
        pm.fill_rect(r, &paint(255, 170, 0, 230), id, None);
    }
    if overlay.fault_declared
        && let Some(r) = Rect::from_xywh(0.0, 0.0, w as f32, bar)
    {
        pm.fill_rect(r, &paint(220, 0, 0, 255), id, None);
    }
    // Opaque background: premultiplied RGBA equals RGB.
    let mut out = RgbImage::new(w, h);
    for (d, s) in out.chunks_exact_mut(3).zip(pm.data().chunks_exact(4)) {
        d.copy_from_slice(&s[..3]);
    }
    out
}

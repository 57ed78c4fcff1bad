//! The roadmap picture (paper Fig. 3): map, roadmap nodes and edges, the
//! A* path, the smoothed path, start (with heading and footprint) and goal
//! (with its tolerance). Drawn anti-aliased with tiny-skia into an RGB image.
//!
//! Colours: free floor white, slippery floor (μ below nominal at t = 0)
//! light blue, blocked cells dark grey, unknown cells light grey (when they
//! count as free) — edges pale blue, nodes dark blue, raw path orange,
//! smoothed path red, start green, goal magenta.

use super::Plan;
use crate::scenario::Scenario;
use crate::world::{Cell, World};
use image::RgbImage;
use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, Transform,
};

/// Pixels per map cell so the picture is about 1200 px on its long side (1…4).
pub fn scale_for(world: &World) -> u32 {
    let long = world.grid.width.max(world.grid.height).max(1) as f64;
    (1200.0 / long).round().clamp(1.0, 4.0) as u32
}

/// World → pixel mapping of a rendered map.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub origin: [f64; 2],
    pub height_px: f64,
    /// Pixels per metre.
    pub ppm: f64,
}

impl View {
    pub fn new(world: &World) -> View {
        let s = scale_for(world) as f64;
        View {
            origin: world.grid.origin,
            height_px: world.grid.height as f64 * s,
            ppm: s / world.grid.resolution,
        }
    }
    pub fn px(&self, p: [f64; 2]) -> (f32, f32) {
        (
            ((p[0] - self.origin[0]) * self.ppm) as f32,
            (self.height_px - (p[1] - self.origin[1]) * self.ppm) as f32,
        )
    }
}

fn paint(r: u8, g: u8, b: u8, a: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(r, g, b, a));
    p.anti_alias = true;
    p
}

fn stroke(w: f32) -> Stroke {
    Stroke {
        width: w,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    }
}

/// The map alone (floor, slippery zones, obstacles) as a pixmap.
fn map_pixmap(world: &World) -> Pixmap {
    let g = &world.grid;
    let s = scale_for(world) as usize;
    let (w, h) = (g.width * s, g.height * s);
    let mut pm = Pixmap::new(w as u32, h as u32).expect("map has cells");
    let data = pm.data_mut();
    for j in 0..g.height {
        for i in 0..g.width {
            let c = match g.cell(i, j) {
                Cell::Occupied => [60, 60, 64],
                Cell::Unknown if world.blocked_cell(i, j) => [110, 110, 116],
                Cell::Unknown => [205, 205, 205],
                Cell::Free => {
                    let p = g.cell_center(i, j);
                    if world.friction.slippery(p[0], p[1], 0.0) {
                        [170, 215, 245]
                    } else {
                        [255, 255, 255]
                    }
                }
            };
            let row0 = (g.height - 1 - j) * s;
            for dy in 0..s {
                for dx in 0..s {
                    let k = ((row0 + dy) * w + i * s + dx) * 4;
                    data[k..k + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
                }
            }
        }
    }
    pm
}

fn polyline(v: &View, pts: &[[f64; 2]]) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for (k, p) in pts.iter().enumerate() {
        let (x, y) = v.px(*p);
        if k == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    pb.finish()
}

/// Render the roadmap figure.
pub fn render_roadmap(world: &World, plan: &Plan, s: &Scenario) -> RgbImage {
    let mut pm = map_pixmap(world);
    let v = View::new(world);
    let id = Transform::identity();
    let unit = (v.ppm * 0.02).clamp(1.0, 3.0) as f32; // ~2 cm of line per px, 1…3 px
    // Edges.
    let mut pb = PathBuilder::new();
    for &(a, b) in &plan.roadmap.edges {
        let (x0, y0) = v.px(plan.roadmap.nodes[a]);
        let (x1, y1) = v.px(plan.roadmap.nodes[b]);
        pb.move_to(x0, y0);
        pb.line_to(x1, y1);
    }
    if let Some(p) = pb.finish() {
        pm.stroke_path(&p, &paint(70, 110, 190, 150), &stroke(0.8 * unit), id, None);
    }
    // Nodes.
    let mut pb = PathBuilder::new();
    for &n in &plan.roadmap.nodes {
        let (x, y) = v.px(n);
        pb.push_circle(x, y, 1.8 * unit);
    }
    if let Some(p) = pb.finish() {
        pm.fill_path(&p, &paint(30, 60, 140, 230), FillRule::Winding, id, None);
    }
    // Raw A* path (cyan, in a cyan frame, when the grid search found it), then the smoothed one.
    let raw_paint = if plan.grid_fallback {
        paint(0, 190, 210, 240)
    } else {
        paint(245, 150, 30, 230)
    };
    if let Some(p) = polyline(&v, &plan.raw_path) {
        pm.stroke_path(&p, &raw_paint, &stroke(1.5 * unit), id, None);
    }
    if plan.grid_fallback {
        let (w, h) = (pm.width() as f32, pm.height() as f32);
        let b = 3.0 * unit;
        if let Some(r) = tiny_skia::Rect::from_xywh(b, b, w - 2.0 * b, h - 2.0 * b) {
            let frame = PathBuilder::from_rect(r);
            pm.stroke_path(&frame, &raw_paint, &stroke(2.0 * b), id, None);
        }
    }
    if let Some(p) = polyline(&v, &plan.path) {
        pm.stroke_path(&p, &paint(215, 25, 35, 255), &stroke(2.5 * unit), id, None);
        let mut pb = PathBuilder::new();
        for &q in &plan.path {
            let (x, y) = v.px(q);
            pb.push_circle(x, y, 1.4 * unit);
        }
        if let Some(c) = pb.finish() {
            pm.fill_path(&c, &paint(215, 25, 35, 255), FillRule::Winding, id, None);
        }
    }
    // Start: footprint circle and heading.
    let st = s.task.start;
    let r_px = (s.robot.radius * v.ppm) as f32;
    let (sx, sy) = v.px([st[0], st[1]]);
    if let Some(c) = PathBuilder::from_circle(sx, sy, r_px.max(3.0)) {
        pm.fill_path(&c, &paint(30, 170, 60, 200), FillRule::Winding, id, None);
        pm.stroke_path(&c, &paint(10, 90, 30, 255), &stroke(unit), id, None);
    }
    let tip = v.px([
        st[0] + 1.8 * s.robot.radius * st[2].cos(),
        st[1] + 1.8 * s.robot.radius * st[2].sin(),
    ]);
    let mut pb = PathBuilder::new();
    pb.move_to(sx, sy);
    pb.line_to(tip.0, tip.1);
    if let Some(p) = pb.finish() {
        pm.stroke_path(&p, &paint(10, 90, 30, 255), &stroke(2.0 * unit), id, None);
    }
    // Goal: tolerance circle and a cross.
    let g = s.task.goal;
    let (gx, gy) = v.px(g);
    let gr = ((s.task.goal_tolerance * v.ppm) as f32).max(4.0);
    if let Some(c) = PathBuilder::from_circle(gx, gy, gr) {
        pm.fill_path(&c, &paint(200, 30, 200, 90), FillRule::Winding, id, None);
        pm.stroke_path(&c, &paint(150, 0, 150, 255), &stroke(1.5 * unit), id, None);
    }
    let mut pb = PathBuilder::new();
    let a = gr * 1.4;
    pb.move_to(gx - a, gy - a);
    pb.line_to(gx + a, gy + a);
    pb.move_to(gx - a, gy + a);
    pb.line_to(gx + a, gy - a);
    if let Some(p) = pb.finish() {
        pm.stroke_path(&p, &paint(150, 0, 150, 255), &stroke(2.0 * unit), id, None);
    }
    to_rgb(&pm)
}

/// Drop alpha (the map background is opaque, so premultiplied = straight).
pub fn to_rgb(pm: &Pixmap) -> RgbImage {
    let mut img = RgbImage::new(pm.width(), pm.height());
    for (dst, src) in img.pixels_mut().zip(pm.data().chunks_exact(4)) {
        dst.0 = [src[0], src[1], src[2]];
    }
    img
}

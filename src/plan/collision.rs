//! Footprint collision checks against the map with parry2d.
//!
//! The robot is a disc of radius `robot.radius + planner.clearance`. Blocked
//! cells, merged into rectangles by [`World::obstacle_rects`], become parry
//! `Cuboid`s in one `Compound` (whose BVH prunes the narrow phase). A point
//! is free when the footprint `Ball` there intersects no cuboid; an edge is
//! free when the *swept* footprint — exactly a `Capsule` of the same radius
//! around the segment — intersects none, so no obstacle, however thin, can be
//! stepped over. The map edge counts as blocked: the footprint must lie inside
//! the map bounds (the bounds box is convex, so both endpoints inside suffices
//! for a segment).
//!
//! parry2d works in `f32`; the radius carries a 1 mm margin so that rounding
//! never lets a checked path come closer than the footprint in `f64`.
//!
//! Keep-out circles ([`Circle`], e.g. a detected slip region handed to
//! [`crate::plan::Planner::replan`]) are extra obstacles checked exactly in
//! `f64` (point/segment distance to the centre against zone radius + footprint),
//! so adding them needs no rebuild of the compound: [`Collider::with_keep_out`].

use crate::world::{World, Zone, ZoneGeometry};
use parry2d::math::{Pose, Vector};
use parry2d::query;
use parry2d::shape::{Ball, Capsule, Compound, ConvexPolygon, Cuboid, SharedShape};
use std::sync::Arc;

/// Margin added to the footprint radius to absorb `f32` rounding, m.
pub const F32_MARGIN: f64 = 1e-3;

/// A circular keep-out zone: the footprint may not overlap it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub center: [f64; 2],
    /// m
    pub radius: f64,
}

impl Circle {
    /// Whether a footprint of radius `r` centred at `p` overlaps the circle.
    pub fn hits_point(&self, p: [f64; 2], r: f64) -> bool {
        (p[0] - self.center[0]).hypot(p[1] - self.center[1]) < self.radius + r
    }

    /// Whether a footprint of radius `r` swept along `a → b` overlaps the circle.
    pub fn hits_segment(&self, a: [f64; 2], b: [f64; 2], r: f64) -> bool {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((self.center[0] - a[0]) * dx + (self.center[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.hits_point([a[0] + t * dx, a[1] + t * dy], r)
    }
}

/// Bounds of every cell centre's distance to the nearest blocked cell or the
/// map edge, in quarter cells, from the distance transform
/// ([`super::passages::passages_and_mask`]). They let [`Collider`] decide most
/// points and segments without parry2d: the distance to a set is 1-Lipschitz,
/// so along a segment of length L it stays above (c(a) + c(b) − L) / 2, a
/// footprint centred at p is free up to lower(p) − radius further on, and it
/// is blocked wherever upper(p) < radius.
#[derive(Debug, Clone)]
pub struct ClearanceGrid {
    pub w: usize,
    pub h: usize,
    /// Cell size, m.
    pub res: f64,
    /// World position of cell (0, 0)'s lower-left corner.
    pub origin: [f64; 2],
    /// Lower bounds, floored, saturating at 255.
    pub quarters: Vec<u8>,
    /// Upper bounds, rounded up; 255 = none known.
    pub upper: Vec<u8>,
}

impl ClearanceGrid {
    /// The cell holding `p`: its index and the distance from `p` to its centre.
    fn cell(&self, p: [f64; 2]) -> Option<(usize, f64)> {
        let x = (p[0] - self.origin[0]) / self.res;
        let y = (p[1] - self.origin[1]) / self.res;
        if !(x >= 0.0 && y >= 0.0 && x < self.w as f64 && y < self.h as f64) {
            return None;
        }
        // Truncation is the floor here (x, y ≥ 0), and inlines where `floor` is a
        // libm call without SSE4.1.
        let (i, j) = (x as usize, y as usize);
        let (dx, dy) = (
            p[0] - (self.origin[0] + (i as f64 + 0.5) * self.res),
            p[1] - (self.origin[1] + (j as f64 + 0.5) * self.res),
        );
        // sqrt, not hypot: a bound used only against thresholds with a margin, and
        // hypot was 6 % of a warm plan.
        Some((j * self.w + i, (dx * dx + dy * dy).sqrt()))
    }

    /// A lower bound of the clearance at `p`, m (0 outside the grid).
    pub fn lower_bound(&self, p: [f64; 2]) -> f64 {
        match self.cell(p) {
            Some((k, d)) => f64::from(self.quarters[k]) * 0.25 * self.res - d,
            None => 0.0,
        }
    }

    /// An upper bound of the clearance at `p`, m (infinite where none is known).
    pub fn upper_bound(&self, p: [f64; 2]) -> f64 {
        match self.cell(p) {
            Some((k, d)) if self.upper[k] != u8::MAX => {
                f64::from(self.upper[k]) * 0.25 * self.res + d
            }
            _ => f64::INFINITY,
        }
    }
}

/// What the clearance bounds say about a swept segment.
enum Swept {
    Free,
    Blocked,
    /// Only the part between these two points is undecided.
    Check([f64; 2], [f64; 2]),
}

/// Steps of the conservative advance from each end of a segment, at most.
const MARCH_STEPS: usize = 24;
/// Rejection probes along the undecided part of a segment, at most.
const PROBES: usize = 48;

/// Collision checker for a disc footprint on one map.
#[derive(Clone)]
pub struct Collider {
    compound: Option<Compound>,
    /// Footprint radius as checked (with margin), m.
    radius: f64,
    /// Free box for the footprint centre: map bounds shrunk by `radius`.
    inner: [f64; 4],
    /// Map bounds.
    bounds: [f64; 4],
    /// Shapes are placed relative to this point (keeps f32 coordinates small).
    origin: [f64; 2],
    /// Extra circular obstacles, checked in f64.
    keep_out: Vec<Circle>,
    /// Clearance lower bounds of the map's obstacles (only when the compound
    /// holds nothing else), for accepting segments without parry2d.
    clearance: Option<Arc<ClearanceGrid>>,
}

impl Collider {
    /// Checker for a footprint of `radius` m on `world`: rectangles from
    /// `world.obstacle_rects()` plus the zones the planner avoids (`world.avoid`).
    pub fn new(world: &World, radius: f64) -> Collider {
        Self::with_zones(
            &world.obstacle_rects(),
            &world.avoid,
            world.grid.bounds(),
            radius,
        )
    }

    /// Checker from explicit obstacle rectangles `[min_x, min_y, max_x, max_y]` and map bounds.
    pub fn from_rects(rects: &[[f64; 4]], bounds: [f64; 4], radius: f64) -> Collider {
        Self::with_zones(rects, &[], bounds, radius)
    }

    /// As [`Collider::from_rects`], with zones as extra obstacles: circles as balls,
    /// rectangles as cuboids, polygons as their convex hull (conservative for concave ones).
    pub fn with_zones(
        rects: &[[f64; 4]],
        zones: &[Zone],
        bounds: [f64; 4],
        radius: f64,
    ) -> Collider {
        let origin = [0.5 * (bounds[0] + bounds[2]), 0.5 * (bounds[1] + bounds[3])];
        let local = |x: f64, y: f64| Vector::new((x - origin[0]) as f32, (y - origin[1]) as f32);
        let zone_shapes = zones.iter().filter_map(|z| match &z.geometry {
            ZoneGeometry::Circle { center, radius } => Some((
                Pose::from_translation(local(center[0], center[1])),
                SharedShape::new(Ball::new(*radius as f32)),
            )),
            ZoneGeometry::Rect { min, max } => Some((
                Pose::from_translation(local(0.5 * (min[0] + max[0]), 0.5 * (min[1] + max[1]))),
                SharedShape::new(Cuboid::new(Vector::new(
                    (0.5 * (max[0] - min[0])) as f32,
                    (0.5 * (max[1] - min[1])) as f32,
                ))),
            )),
            ZoneGeometry::Polygon(pts) => {
                let pts: Vec<Vector> = pts.iter().map(|p| local(p[0], p[1])).collect();
                ConvexPolygon::from_convex_hull(&pts).map(|c| (Pose::IDENTITY, SharedShape::new(c)))
            }
            ZoneGeometry::Mask { .. } => None,
        });
        let shapes: Vec<(Pose, SharedShape)> = rects
            .iter()
            .map(|r| {
                let c = Vector::new(
                    (0.5 * (r[0] + r[2]) - origin[0]) as f32,
                    (0.5 * (r[1] + r[3]) - origin[1]) as f32,
                );
                let he = Vector::new((0.5 * (r[2] - r[0])) as f32, (0.5 * (r[3] - r[1])) as f32);
                (Pose::from_translation(c), SharedShape::new(Cuboid::new(he)))
            })
            .chain(zone_shapes)
            .collect();
        let radius = radius + F32_MARGIN;
        Collider {
            compound: (!shapes.is_empty()).then(|| Compound::new(shapes)),
            radius,
            inner: [
                bounds[0] + radius,
                bounds[1] + radius,
                bounds[2] - radius,
                bounds[3] - radius,
            ],
            bounds,
            origin,
            keep_out: Vec::new(),
            clearance: None,
        }
    }

    /// This checker with `grid` (the clearance of exactly the obstacles it
    /// checks: the map without `[planner] avoid` zones) for fast acceptance.
    pub fn with_clearance(&self, grid: Arc<ClearanceGrid>) -> Collider {
        let mut c = self.clone();
        c.clearance = Some(grid);
        c
    }

    /// This checker for another footprint radius (same obstacles and zones).
    pub fn with_radius(&self, radius: f64) -> Collider {
        let mut c = self.clone();
        let r = radius + F32_MARGIN;
        let b = self.bounds;
        c.radius = r;
        c.inner = [b[0] + r, b[1] + r, b[2] - r, b[3] - r];
        c
    }

    /// This checker with `zones` as extra obstacles (on top of any it already has).
    pub fn with_keep_out(&self, zones: &[Circle]) -> Collider {
        let mut c = self.clone();
        c.keep_out.extend_from_slice(zones);
        c
    }

    /// The keep-out circles this checker avoids.
    pub fn keep_out(&self) -> &[Circle] {
        &self.keep_out
    }

    /// Footprint radius as checked (including the f32 margin), m.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Box the footprint centre must stay in: `[min_x, min_y, max_x, max_y]`.
    pub fn inner_bounds(&self) -> [f64; 4] {
        self.inner
    }

    fn inside(&self, p: [f64; 2]) -> bool {
        p[0] >= self.inner[0]
            && p[0] <= self.inner[2]
            && p[1] >= self.inner[1]
            && p[1] <= self.inner[3]
    }

    fn local(&self, p: [f64; 2]) -> Vector {
        Vector::new(
            (p[0] - self.origin[0]) as f32,
            (p[1] - self.origin[1]) as f32,
        )
    }

    /// Whether the footprint centred at `p` touches no obstacle and stays in the map.
    pub fn point_free(&self, p: [f64; 2]) -> bool {
        if !self.inside(p) || self.keep_out.iter().any(|z| z.hits_point(p, self.radius)) {
            return false;
        }
        let Some(c) = &self.compound else {
            return true;
        };
        if let Some(g) = &self.clearance {
            if g.lower_bound(p) > self.radius + F32_MARGIN {
                return true;
            }
            if g.upper_bound(p) < self.radius - 2.0 * F32_MARGIN {
                return false;
            }
        }
        let ball = Ball::new(self.radius as f32);
        !query::intersection_test(
            &Pose::from_translation(self.local(p)),
            &ball,
            &Pose::IDENTITY,
            c,
        )
        .map(|r| r.intersecting)
        .unwrap_or(true)
    }

    /// Whether the footprint swept along `a → b` stays in the map and clear of
    /// the keep-out circles (the map's obstacles are not checked).
    pub fn keep_out_segment_free(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        self.inside(a)
            && self.inside(b)
            && !self
                .keep_out
                .iter()
                .any(|z| z.hits_segment(a, b, self.radius))
    }

    /// Decide the swept footprint along `a → b` from the clearance bounds where
    /// they can: advance from each end while the lower bound proves the footprint
    /// free further on (a disc of radius lower(p) − radius around p is free for
    /// the centre), and probe the rest for a point the upper bound proves
    /// blocked. The margins keep parry2d's f32 answer out of the way: accepted
    /// means ≥ 2 mm beyond the footprint, rejected ≥ 1 mm inside it.
    fn swept(&self, g: &ClearanceGrid, a: [f64; 2], b: [f64; 2]) -> Swept {
        let need = self.radius + F32_MARGIN;
        let reject = self.radius - 2.0 * F32_MARGIN;
        let l = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let (la, lb) = (g.lower_bound(a), g.lower_bound(b));
        if 0.5 * (la + lb - l) > need {
            return Swept::Free;
        }
        if l == 0.0 {
            return Swept::Check(a, b);
        }
        let u = [(b[0] - a[0]) / l, (b[1] - a[1]) / l];
        let at = |t: f64| [a[0] + t * u[0], a[1] + t * u[1]];
        // Steps shorter than half a cell are not worth another look-up.
        let min_step = 0.5 * g.res;
        let (mut t0, mut t1) = (0.0, l);
        let mut c0 = la;
        for _ in 0..MARCH_STEPS {
            let s = c0 - need;
            if s < min_step {
                break;
            }
            t0 += s;
            if t0 >= t1 {
                return Swept::Free;
            }
            c0 = g.lower_bound(at(t0));
        }
        let mut c1 = lb;
        for _ in 0..MARCH_STEPS {
            let s = c1 - need;
            if s < min_step {
                break;
            }
            t1 -= s;
            if t1 <= t0 {
                return Swept::Free;
            }
            c1 = g.lower_bound(at(t1));
        }
        // Probes a cell apart (fewer on a long remainder) over [t0, t1].
        let span = t1 - t0;
        let n = ((span / g.res).ceil() as usize).clamp(1, PROBES);
        for i in 0..=n {
            if g.upper_bound(at(t0 + span * i as f64 / n as f64)) < reject {
                return Swept::Blocked;
            }
        }
        Swept::Check(at(t0), at(t1))
    }

    /// Whether the footprint swept along the segment `a → b` (a capsule) touches no obstacle.
    pub fn segment_free(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        if !self.keep_out_segment_free(a, b) {
            return false;
        }
        let Some(c) = &self.compound else {
            return true;
        };
        let (a, b) = match self.clearance.as_deref().map(|g| self.swept(g, a, b)) {
            Some(Swept::Free) => return true,
            Some(Swept::Blocked) => return false,
            Some(Swept::Check(a, b)) => (a, b),
            None => (a, b),
        };
        let cap = Capsule::new(self.local(a), self.local(b), self.radius as f32);
        !query::intersection_test(&Pose::IDENTITY, &cap, &Pose::IDENTITY, c)
            .map(|r| r.intersecting)
            .unwrap_or(true)
    }
}

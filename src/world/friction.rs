//! The friction field μ(x, y, t): nominal friction plus slip zones.
//!
//! Zones are polygons, circles, rectangles or image masks, each optionally
//! limited to a time window and optionally inclined. Where zones overlap the
//! lowest μ wins. Queries sit on the physics hot path (two per substep), so
//! vector zones are bucketed in a coarse uniform grid of bounding boxes and
//! mask zones are a direct cell lookup: O(1) per query in both cases.

use super::grid::OccupancyGrid;
use crate::scenario::{ConfigError, Incline, ZoneShape, ZoneSpec};

/// Zone geometry in world coordinates.
#[derive(Debug, Clone)]
pub enum ZoneGeometry {
    Polygon(Vec<[f64; 2]>),
    Circle {
        center: [f64; 2],
        radius: f64,
    },
    Rect {
        min: [f64; 2],
        max: [f64; 2],
    },
    /// μ per cell of an aligned grid (row 0 at the bottom).
    Mask {
        grid: MaskGrid,
    },
}

/// A friction mask: μ per cell.
#[derive(Debug, Clone)]
pub struct MaskGrid {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: [f64; 2],
    pub mu: Vec<f32>,
}

impl MaskGrid {
    /// μ from a map_server grid of the mask image: `black` at value 100 (occupied),
    /// `white` at 0 (free), linear between (`mode: scale` gives the in-between values);
    /// unknown cells (−1) are not part of the zone (NaN: the floor there is nominal).
    pub fn from_occupancy(grid: &OccupancyGrid, black: f64, white: f64) -> Self {
        let mu = grid
            .values
            .iter()
            .map(|&v| {
                if (0..=100).contains(&v) {
                    (white + (black - white) * v as f64 / 100.0) as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        Self {
            width: grid.width,
            height: grid.height,
            resolution: grid.resolution,
            origin: grid.origin,
            mu,
        }
    }

    #[inline]
    fn at(&self, x: f64, y: f64) -> Option<f64> {
        let fi = (x - self.origin[0]) / self.resolution;
        let fj = (y - self.origin[1]) / self.resolution;
        if fi < 0.0 || fj < 0.0 {
            return None;
        }
        let (i, j) = (fi as usize, fj as usize);
        (i < self.width && j < self.height).then(|| self.mu[j * self.width + i] as f64)
    }
}

/// A zone ready to query.
#[derive(Debug, Clone)]
pub struct Zone {
    pub name: String,
    /// μ inside (unused for masks).
    pub friction: f64,
    pub geometry: ZoneGeometry,
    /// `[t0, t1)`; `None` = always.
    pub active: Option<[f64; 2]>,
    pub incline: Option<Incline>,
    /// `[min_x, min_y, max_x, max_y]`.
    pub bbox: [f64; 4],
}

impl Zone {
    /// An always-active, flat circular zone of friction `mu`.
    pub fn circle(name: String, center: [f64; 2], radius: f64, mu: f64) -> Zone {
        Zone {
            name,
            friction: mu,
            geometry: ZoneGeometry::Circle { center, radius },
            active: None,
            incline: None,
            bbox: [
                center[0] - radius,
                center[1] - radius,
                center[0] + radius,
                center[1] + radius,
            ],
        }
    }

    pub fn is_active(&self, t: f64) -> bool {
        self.active.is_none_or(|[a, b]| t >= a && t < b)
    }

    /// μ of this zone at (x, y), if the point is inside it.
    #[inline]
    pub fn mu_at(&self, x: f64, y: f64) -> Option<f64> {
        let b = &self.bbox;
        if x < b[0] || y < b[1] || x > b[2] || y > b[3] {
            return None;
        }
        match &self.geometry {
            ZoneGeometry::Rect { .. } => Some(self.friction),
            ZoneGeometry::Circle { center, radius } => {
                let (dx, dy) = (x - center[0], y - center[1]);
                (dx * dx + dy * dy <= radius * radius).then_some(self.friction)
            }
            ZoneGeometry::Polygon(pts) => point_in_polygon(pts, x, y).then_some(self.friction),
            ZoneGeometry::Mask { grid } => grid.at(x, y).filter(|m| m.is_finite()),
        }
    }

    /// Area in m² (masks: cells whose μ is below `nominal`).
    pub fn area(&self, nominal: f64) -> f64 {
        match &self.geometry {
            ZoneGeometry::Rect { min, max } => (max[0] - min[0]) * (max[1] - min[1]),
            ZoneGeometry::Circle { radius, .. } => std::f64::consts::PI * radius * radius,
            ZoneGeometry::Polygon(p) => polygon_area(p).abs(),
            ZoneGeometry::Mask { grid } => {
                grid.mu.iter().filter(|m| (**m as f64) < nominal).count() as f64
                    * grid.resolution
                    * grid.resolution
            }
        }
    }
}

/// Shoelace area (positive counter-clockwise).
pub fn polygon_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i][0] * p[(i + 1) % n][1] - p[(i + 1) % n][0] * p[i][1])
        .sum::<f64>()
        / 2.0
}

/// Even-odd rule.
pub fn point_in_polygon(p: &[[f64; 2]], x: f64, y: f64) -> bool {
    if p.len() < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = p.len() - 1;
    for i in 0..p.len() {
        let (a, b) = (p[i], p[j]);
        if (a[1] > y) != (b[1] > y) && x < (b[0] - a[0]) * (y - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// What the floor is like at a point and time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorSample {
    pub mu: f64,
    /// Downhill acceleration g·sin(angle) as a world vector, m/s².
    pub slope_accel: [f64; 2],
}

/// Size of the bucket grid cells, m (grown for huge maps, see [`MAX_BUCKETS_SIDE`]).
const BUCKET: f64 = 1.0;
/// Most buckets along a side, so a map of kilometres does not allocate millions of buckets.
const MAX_BUCKETS_SIDE: usize = 1024;

/// Nominal μ plus zones, with a bucket index over their bounding boxes.
#[derive(Debug, Clone)]
pub struct FrictionField {
    pub nominal: f64,
    pub zones: Vec<Zone>,
    origin: [f64; 2],
    /// Bucket side, m.
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<u32>>,
}

impl FrictionField {
    /// Index `zones` over the area `bounds` = `[min_x, min_y, max_x, max_y]`.
    pub fn new(nominal: f64, zones: Vec<Zone>, bounds: [f64; 4]) -> Self {
        let (wx, wy) = (bounds[2] - bounds[0], bounds[3] - bounds[1]);
        let extent = wx.max(wy);
        let cell = if extent.is_finite() {
            BUCKET.max(extent / MAX_BUCKETS_SIDE as f64)
        } else {
            BUCKET
        };
        let nx = ((wx / cell).ceil() as usize).clamp(1, MAX_BUCKETS_SIDE);
        let ny = ((wy / cell).ceil() as usize).clamp(1, MAX_BUCKETS_SIDE);
        let mut buckets = vec![Vec::new(); nx * ny];
        let origin = [bounds[0], bounds[1]];
        for (k, z) in zones.iter().enumerate() {
            let cl =
                |v: f64, o: f64, n: usize| (((v - o) / cell).floor().max(0.0) as usize).min(n - 1);
            for j in cl(z.bbox[1], origin[1], ny)..=cl(z.bbox[3], origin[1], ny) {
                for i in cl(z.bbox[0], origin[0], nx)..=cl(z.bbox[2], origin[0], nx) {
                    buckets[j * nx + i].push(k as u32);
                }
            }
        }
        Self {
            nominal,
            zones,
            origin,
            cell,
            nx,
            ny,
            buckets,
        }
    }

    #[inline]
    fn bucket(&self, x: f64, y: f64) -> &[u32] {
        let fi = ((x - self.origin[0]) / self.cell).floor();
        let fj = ((y - self.origin[1]) / self.cell).floor();
        let i = (fi.max(0.0) as usize).min(self.nx - 1);
        let j = (fj.max(0.0) as usize).min(self.ny - 1);
        &self.buckets[j * self.nx + i]
    }

    /// μ(x, y, t): the lowest μ of the active zones containing the point, else nominal.
    #[inline]
    pub fn mu(&self, x: f64, y: f64, t: f64) -> f64 {
        self.sample(x, y, t).mu
    }

    /// μ and slope at (x, y, t). Slopes of overlapping inclined zones add up.
    #[inline]
    pub fn sample(&self, x: f64, y: f64, t: f64) -> FloorSample {
        let mut s = FloorSample {
            mu: self.nominal,
            slope_accel: [0.0, 0.0],
        };
        for &k in self.bucket(x, y) {
            let z = &self.zones[k as usize];
            if !z.is_active(t) {
                continue;
            }
            if let Some(m) = z.mu_at(x, y) {
                s.mu = s.mu.min(m);
                if let Some(inc) = z.incline {
                    let a = 9.81 * inc.angle.sin();
                    s.slope_accel[0] += a * inc.direction.cos();
                    s.slope_accel[1] += a * inc.direction.sin();
                }
            }
        }
        s
    }

    /// Whether (x, y) lies in a zone active at `t` whose μ is below nominal (fault onset rule).
    pub fn slippery(&self, x: f64, y: f64, t: f64) -> bool {
        self.mu(x, y, t) < self.nominal
    }
}

/// Geometry of a vector zone from its spec; `None` for masks (built by the caller).
/// Errors name `key` (e.g. `floor.zone[0]`) in `file`.
pub fn vector_zone(
    spec: &ZoneSpec,
    file: &std::path::Path,
    key: &str,
) -> Result<Option<Zone>, ConfigError> {
    let need = |what: &str| {
        ConfigError::new(
            file,
            Some(&format!("{key}.{what}")),
            format!("is required for shape = \"{}\"", shape_name(spec.shape)),
        )
    };
    let (geometry, bbox) = match spec.shape {
        ZoneShape::Mask => return Ok(None),
        ZoneShape::Polygon => {
            let pts = spec.points.clone().ok_or_else(|| need("points"))?;
            let bbox = bbox_of(&pts);
            (ZoneGeometry::Polygon(pts), bbox)
        }
        ZoneShape::Circle => {
            let center = spec.center.ok_or_else(|| need("center"))?;
            let radius = spec.radius.ok_or_else(|| need("radius"))?;
            (
                ZoneGeometry::Circle { center, radius },
                [
                    center[0] - radius,
                    center[1] - radius,
                    center[0] + radius,
                    center[1] + radius,
                ],
            )
        }
        ZoneShape::Rect => {
            let min = spec.min.ok_or_else(|| need("min"))?;
            let max = spec.max.ok_or_else(|| need("max"))?;
            (
                ZoneGeometry::Rect { min, max },
                [min[0], min[1], max[0], max[1]],
            )
        }
    };
    let friction = spec.friction.ok_or_else(|| need("friction"))?;
    Ok(Some(Zone {
        name: spec.name.clone().unwrap_or_else(|| key.to_string()),
        friction,
        geometry,
        active: spec.active,
        incline: spec.incline,
        bbox,
    }))
}

pub fn shape_name(s: ZoneShape) -> &'static str {
    match s {
        ZoneShape::Polygon => "polygon",
        ZoneShape::Circle => "circle",
        ZoneShape::Rect => "rect",
        ZoneShape::Mask => "mask",
    }
}

pub fn bbox_of(pts: &[[f64; 2]]) -> [f64; 4] {
    pts.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zone(geometry: ZoneGeometry, friction: f64, bbox: [f64; 4]) -> Zone {
        Zone {
            name: "z".into(),
            friction,
            geometry,
            active: None,
            incline: None,
            bbox,
        }
    }

    #[test]
    fn lowest_mu_wins_and_windows_apply() {
        let a = zone(
            ZoneGeometry::Rect {
                min: [0.0, 0.0],
                max: [2.0, 2.0],
            },
            0.3,
            [0.0, 0.0, 2.0, 2.0],
        );
        let mut b = zone(
            ZoneGeometry::Circle {
                center: [2.0, 2.0],
                radius: 1.0,
            },
            0.1,
            [1.0, 1.0, 3.0, 3.0],
        );
        b.active = Some([5.0, 10.0]);
        let tri = zone(
            ZoneGeometry::Polygon(vec![[4.0, 0.0], [6.0, 0.0], [5.0, 2.0]]),
            0.05,
            [4.0, 0.0, 6.0, 2.0],
        );
        let f = FrictionField::new(0.8, vec![a, b, tri], [0.0, 0.0, 10.0, 10.0]);
        assert_eq!(f.mu(1.5, 1.5, 0.0), 0.3);
        assert_eq!(f.mu(1.5, 1.5, 6.0), 0.1);
        assert_eq!(f.mu(1.5, 1.5, 10.0), 0.3);
        assert_eq!(f.mu(5.0, 0.5, 0.0), 0.05);
        assert_eq!(f.mu(4.1, 1.9, 0.0), 0.8);
        assert_eq!(f.mu(8.0, 8.0, 0.0), 0.8);
        assert!(f.slippery(5.0, 0.5, 0.0));
        // Outside the indexed bounds still works (clamped buckets).
        assert_eq!(f.mu(-5.0, -5.0, 0.0), 0.8);
    }

    #[test]
    fn huge_maps_get_coarser_buckets_not_millions() {
        let z = zone(
            ZoneGeometry::Circle {
                center: [39_000.0, 20_000.0],
                radius: 2.0,
            },
            0.1,
            [38_998.0, 19_998.0, 39_002.0, 20_002.0],
        );
        let f = FrictionField::new(0.8, vec![z], [0.0, 0.0, 40_000.0, 24_000.0]);
        assert!(f.nx <= MAX_BUCKETS_SIDE && f.ny <= MAX_BUCKETS_SIDE);
        assert_eq!(f.mu(39_000.0, 20_000.0, 0.0), 0.1);
        assert_eq!(f.mu(39_003.0, 20_000.0, 0.0), 0.8);
    }

    #[test]
    fn incline_gives_downhill_acceleration() {
        let mut z = zone(
            ZoneGeometry::Rect {
                min: [0.0, 0.0],
                max: [1.0, 1.0],
            },
            0.8,
            [0.0, 0.0, 1.0, 1.0],
        );
        z.incline = Some(Incline {
            direction: std::f64::consts::FRAC_PI_2,
            angle: 0.1,
        });
        let f = FrictionField::new(0.8, vec![z], [0.0, 0.0, 2.0, 2.0]);
        let s = f.sample(0.5, 0.5, 0.0);
        assert!(s.slope_accel[0].abs() < 1e-12);
        assert!((s.slope_accel[1] - 9.81 * 0.1f64.sin()).abs() < 1e-12);
        assert_eq!(f.sample(1.5, 0.5, 0.0).slope_accel, [0.0, 0.0]);
    }

    #[test]
    fn polygon_area_and_containment() {
        let sq = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]];
        assert_eq!(polygon_area(&sq), 2.0);
        assert!(point_in_polygon(&sq, 1.0, 0.5));
        assert!(!point_in_polygon(&sq, 2.5, 0.5));
    }
}

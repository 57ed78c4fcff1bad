//! Narrow-passage nodes from the occupancy grid's distance transform.
//!
//! Why: a gap only a little wider than the robot is a sliver of free
//! configuration space (a 0.2 m wide strip for a 0.74 m gap and a 0.27 m
//! footprint), so a few hundred uniform samples rarely put a node in it, and
//! the roadmap — hence the path — goes round. The bridge test finds such
//! slivers only by chance too (two blocked points a random step apart whose
//! midpoint is free), and it runs only while start and goal are apart, not
//! when the roadmap is connected by a detour.
//!
//! The grid knows where the gaps are. An exact Euclidean distance transform
//! with the nearest blocked cell of every cell (Felzenszwalb & Huttenlocher
//! 2012; the map edge counts as blocked) gives, per free cell, its clearance
//! and the direction of its nearest obstacle. A cell is a *gap cell* when a
//! neighbour's nearest obstacle lies on the opposite side (angle at the cell
//! ≥ [`GAP_ANGLE`]): the cell is on the medial axis between two obstacles,
//! not near a single wall or in a concave corner (90°). The two obstacles
//! give the gap's width and its centre, midway between them. Gaps whose half
//! width exceeds the footprint by at most [`WIDE`] footprint radii get nodes
//! (the medial axis of corridors and doorways, as in MAPRM, Wilmarth, Amato &
//! Stiller 1999); narrowest first, spaced by the gap's half width less the
//! footprint (between [`SPACING`] and [`MAX_SPACING`] footprint radii), their
//! centres become roadmap nodes (a chain along a long corridor; in a short
//! doorway the node at its waist). Through a doorway barely wider than the
//! footprint no slanted edge is free, so [`passages_and_mask`] adds
//! [`FLANKS`]: nodes ahead and behind the waist along the passage, which
//! see it straight. [`super::prm::build`] adds them to the `samples` budget,
//! and checks each with the collider like any sample. The same transform
//! classifies every cell for the grid search ([`super::gridsearch`]). Its
//! second pass runs row by row and keeps three rows, so memory is ~5 bytes
//! per cell while it runs, and the cell classes keep 1.
//!
//! Known waste: free cells enclosed inside an obstacle's outline (shelves
//! drawn as rectangles) can get nodes too; they are unreachable but harmless.

use super::collision::{ClearanceGrid, F32_MARGIN};
use super::gridsearch::{BLOCKED, CellMask, FREE, HALF_MOVE, MAYBE, SAFE};
use crate::world::World;

/// Smallest angle between two nearest obstacles, seen from a gap cell, rad (135°).
pub const GAP_ANGLE: f64 = 2.356;
/// Gaps whose half width exceeds the footprint by at most this many footprint radii.
pub const WIDE: f64 = 8.0;
/// Least distance between two passage nodes, in footprint radii.
pub const SPACING: f64 = 2.0;
/// Most distance between passage nodes asked for, in footprint radii: a gap's
/// nodes are spaced by its half width less the footprint, between [`SPACING`]
/// and this (wide gaps need fewer nodes along them).
pub const MAX_SPACING: f64 = 6.0;
/// Gaps whose half width exceeds the footprint by at most this many footprint
/// radii get [`FLANKS`] (wider ones are entered at any angle).
pub const FLANK_WIDE: f64 = 2.0;

/// Cell coordinates of the nearest blocked cell; `NO_SITE` when there is none.
type Site = [u32; 2];
const NO_SITE: Site = [u32::MAX; 2];

const NONE: u32 = u32::MAX;

fn row_gap(a: u32, b: usize) -> u64 {
    (a as i64 - b as i64).unsigned_abs()
}

/// First pass of the exact distance transform (Felzenszwalb & Huttenlocher
/// 2012) of a `w × h` blocked mask: the nearest blocked row in each cell's
/// column (`NONE` if none), by two sweeps over whole rows (row-major order
/// keeps the memory access sequential).
fn column_sites(blocked: &[bool], w: usize, h: usize) -> Vec<u32> {
    let mut col_site = vec![NONE; w * h];
    let mut last = vec![NONE; w];
    for y in 0..h {
        let (row, out) = (
            &blocked[y * w..(y + 1) * w],
            &mut col_site[y * w..(y + 1) * w],
        );
        for ((l, &b), o) in last.iter_mut().zip(row).zip(out) {
            if b {
                *l = y as u32;
            }
            *o = *l;
        }
    }
    last.fill(NONE);
    for y in (0..h).rev() {
        let (row, out) = (
            &blocked[y * w..(y + 1) * w],
            &mut col_site[y * w..(y + 1) * w],
        );
        for ((l, &b), o) in last.iter_mut().zip(row).zip(out) {
            if b {
                *l = y as u32;
            }
            if *l != NONE && (*o == NONE || row_gap(*l, y) < row_gap(*o, y)) {
                *o = *l;
            }
        }
    }
    col_site
}

/// Second pass, one row at a time (so callers can keep only a few rows): the
/// lower envelope of the parabolas (x − q)² + f(q), f = squared column distance.
struct RowPass {
    f: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
    qs: Vec<usize>,
}

impl RowPass {
    fn new(w: usize) -> RowPass {
        RowPass {
            f: vec![f64::INFINITY; w],
            v: vec![0; w],
            z: vec![0.0; w + 1],
            qs: Vec::with_capacity(w),
        }
    }

    /// Squared distances (cells²) and nearest blocked cells of row `y` into `d2`, `site`.
    fn run(&mut self, col_site: &[u32], y: usize, d2: &mut [f64], site: &mut [Site]) {
        let w = d2.len();
        let row = &col_site[y * w..(y + 1) * w];
        let RowPass { f, v, z, qs } = self;
        qs.clear();
        for (q, &r) in row.iter().enumerate() {
            f[q] = if r == NONE {
                f64::INFINITY
            } else {
                (row_gap(r, y) as f64).powi(2)
            };
            if r != NONE {
                qs.push(q);
            }
        }
        if qs.is_empty() {
            d2.fill(f64::INFINITY);
            site.fill(NO_SITE);
            return;
        }
        let mut k = 0;
        v[0] = qs[0];
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for &q in &qs[1..] {
            // z[0] = −∞, so k never drops below 0.
            let s = loop {
                let p = v[k];
                let s =
                    ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
                if s <= z[k] {
                    k -= 1;
                } else {
                    break s;
                }
            };
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
        }
        let mut k = 0;
        for x in 0..w {
            while z[k + 1] < x as f64 {
                k += 1;
            }
            let q = v[k];
            let dx = x as f64 - q as f64;
            d2[x] = dx * dx + f[q];
            site[x] = [q as u32, row[q]];
        }
    }
}

/// The whole transform at once (for the test against brute force).
#[cfg(test)]
fn distance_transform(blocked: &[bool], w: usize, h: usize) -> (Vec<f64>, Vec<Site>) {
    let col_site = column_sites(blocked, w, h);
    let mut d2 = vec![f64::INFINITY; w * h];
    let mut site = vec![NO_SITE; w * h];
    let mut pass = RowPass::new(w);
    for y in 0..h {
        let r = y * w..(y + 1) * w;
        pass.run(&col_site, y, &mut d2[r.clone()], &mut site[r]);
    }
    (d2, site)
}

/// Narrow-passage node candidates for a footprint of radius `footprint` m on
/// `world`, narrowest first, at most `max` (deterministic; no random draws).
pub fn passage_nodes(world: &World, footprint: f64, max: usize) -> Vec<[f64; 2]> {
    scan(world, footprint, max, None, false)
}

/// [`passage_nodes`] with each node's [`FLANKS`] (nodes ahead and behind it
/// along the passage) and, from the same distance transform, the footprint's
/// cell classes ([`CellMask`]) for the grid search.
pub fn passages_and_mask(
    world: &World,
    footprint: f64,
    max: usize,
) -> (Vec<[f64; 2]>, CellMask, ClearanceGrid) {
    let g = &world.grid;
    let mut mask = CellMask {
        w: g.width,
        h: g.height,
        res: g.resolution,
        origin: g.origin,
        class: vec![BLOCKED; g.width * g.height],
    };
    let mut clear = ClearanceGrid {
        w: g.width,
        h: g.height,
        res: g.resolution,
        origin: g.origin,
        quarters: vec![0; g.width * g.height],
        upper: vec![0; g.width * g.height],
    };
    let nodes = scan(
        world,
        footprint,
        max,
        Some((&mut mask.class, &mut clear.quarters, &mut clear.upper)),
        true,
    );
    (nodes, mask, clear)
}

/// Half the diagonal of a cell, in cells.
const HALF_DIAG: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Classify a free cell from its squared distance `d2` (cells²) to the nearest
/// blocked cell centre at offset `rel` (cells), for a collider radius `rc` (cells).
fn classify(d2: f64, upper: f64, rc: f64, eps: f64) -> u8 {
    // The nearest blocked square is at least the centre distance less half a
    // diagonal away, and at most `upper`, the distance to the nearest centre's square.
    let lower = d2.sqrt() - HALF_DIAG;
    if upper <= rc {
        BLOCKED
    } else if lower > rc + HALF_MOVE + eps {
        SAFE
    } else if lower > rc + eps {
        FREE
    } else {
        MAYBE
    }
}

/// Distance (cells) from a cell centre to the blocked cell square whose centre is
/// at offset `rel`: an upper bound of the centre's clearance.
fn upper_distance(rel: [f64; 2]) -> f64 {
    // sqrt, not hypot (hypot was 15 % of the preprocessing): the offsets are
    // half-integers, so the sum is exact and sqrt rounds its root correctly
    // (hypot is within an ulp of it; a class could only change where the
    // collider's radius falls in that ulp).
    let (x, y) = ((rel[0].abs() - 0.5).max(0.0), (rel[1].abs() - 0.5).max(0.0));
    (x * x + y * y).sqrt()
}

fn scan(
    world: &World,
    footprint: f64,
    max: usize,
    mut class: Option<(&mut Vec<u8>, &mut Vec<u8>, &mut Vec<u8>)>,
    flanks: bool,
) -> Vec<[f64; 2]> {
    let g = &world.grid;
    let (gw, gh) = (g.width, g.height);
    if gw == 0 || gh == 0 || !footprint.is_finite() || footprint <= 0.0 {
        return Vec::new();
    }
    if max == 0 && class.is_none() {
        return Vec::new();
    }
    // Padded by one blocked cell on every side: the map edge is an obstacle.
    let (w, h) = (gw + 2, gh + 2);
    let mut blocked = vec![true; w * h];
    for j in 0..gh {
        for i in 0..gw {
            blocked[(j + 1) * w + i + 1] = world.blocked_cell(i, j);
        }
    }
    let col_site = column_sites(&blocked, w, h);
    let res = g.resolution;
    // Clearance window in cells (centre to the nearest blocked cell's centre;
    // the collider decides what is really free).
    let lo = footprint / res;
    let hi = footprint * (1.0 + WIDE) / res + 0.5;
    let cos2 = GAP_ANGLE.cos().powi(2);
    // The collider's radius in cells, and a margin for its f32 arithmetic.
    let rc = (footprint + F32_MARGIN) / res;
    let eps = F32_MARGIN / res;
    // Rows y − 1, y, y + 1 of the transform, in slots (y mod 3).
    let mut d2 = vec![vec![f64::INFINITY; w]; 3];
    let mut site = vec![vec![NO_SITE; w]; 3];
    let mut pass = RowPass::new(w);
    // (squared gap width in cells², node position in padded cells).
    // (squared gap width, node position, obstacle-to-obstacle vector), cells.
    let mut cand: Vec<(f64, [f64; 2], [f64; 2])> = Vec::new();
    for yn in 0..h {
        pass.run(&col_site, yn, &mut d2[yn % 3], &mut site[yn % 3]);
        if yn < 2 {
            continue;
        }
        let y = yn - 1;
        // The nearest obstacle of cell (xx, yy), relative to cell (x, y).
        let rel = |s: Site, x: usize, y: usize| [s[0] as f64 - x as f64, s[1] as f64 - y as f64];
        for x in 1..w - 1 {
            let dc = d2[y % 3][x];
            let sc = site[y % 3][x];
            if let Some((cl, q, up)) = class.as_mut()
                && !blocked[y * w + x]
            {
                let k = (y - 1) * gw + x - 1;
                if sc == NO_SITE {
                    up[k] = u8::MAX;
                } else {
                    let r = rel(sc, x, y);
                    let upper = upper_distance(r);
                    cl[k] = classify(dc, upper, rc, eps);
                    // Bounds of the centre's clearance, in quarter cells: the lower
                    // floored, the upper rounded up (255: unknown).
                    q[k] = (4.0 * (dc.sqrt() - HALF_DIAG)).clamp(0.0, 255.0) as u8;
                    // Rounded up by hand: `ceil` is a libm call without SSE4.1 (4 % here).
                    let u4 = 4.0 * upper;
                    up[k] = if u4 < 254.0 {
                        let t = u4 as u8;
                        t + u8::from(f64::from(t) < u4)
                    } else {
                        u8::MAX
                    };
                }
            }
            if max == 0 || blocked[y * w + x] || !(dc > lo * lo && dc <= hi * hi) {
                continue;
            }
            let a = rel(sc, x, y);
            let la2 = a[0] * a[0] + a[1] * a[1];
            // Angle ≥ GAP_ANGLE (obtuse): a·b < 0 and (a·b)² ≥ cos²·|a|²·|b|².
            let opposite = [(1isize, 0isize), (1, 1), (0, 1), (-1, 1)]
                .iter()
                .flat_map(|&(dx, dy)| [(dx, dy), (-dx, -dy)])
                .find_map(|(dx, dy)| {
                    let sn = site[(y as isize + dy) as usize % 3][(x as isize + dx) as usize];
                    // The cell's own obstacle is never opposite it (a·a > 0).
                    if sn == NO_SITE || sn == sc {
                        return None;
                    }
                    let b = rel(sn, x, y);
                    let dot = a[0] * b[0] + a[1] * b[1];
                    (dot < 0.0 && dot * dot >= cos2 * la2 * (b[0] * b[0] + b[1] * b[1]))
                        .then_some(sn)
                });
            // The node goes midway between the two obstacles (on the medial axis,
            // up to the cells' size); the gap's width ranks it.
            if let Some(o) = opposite {
                let (s, o) = ([sc[0] as f64, sc[1] as f64], [o[0] as f64, o[1] as f64]);
                let width2 = (s[0] - o[0]).powi(2) + (s[1] - o[1]).powi(2);
                if width2 > 4.0 * lo * lo && width2 <= 4.0 * hi * hi {
                    cand.push((
                        width2,
                        [0.5 * (s[0] + o[0]), 0.5 * (s[1] + o[1])],
                        [o[0] - s[0], o[1] - s[1]],
                    ));
                }
            }
        }
    }
    cand.sort_by(|a, b| {
        a.0.total_cmp(&b.0)
            .then(a.1[1].total_cmp(&b.1[1]))
            .then(a.1[0].total_cmp(&b.1[0]))
    });
    // Narrowest first, spaced by the gap's width (a bucket grid of the largest
    // spacing finds the neighbours).
    let fp_cells = footprint / res;
    let spacing_of = |width2: f64| {
        (0.5 * width2.sqrt() - fp_cells).clamp(SPACING * fp_cells, MAX_SPACING * fp_cells)
    };
    let bucket = (MAX_SPACING * fp_cells).max(1.0);
    let (bw, bh) = (
        (w as f64 / bucket).ceil() as usize + 1,
        (h as f64 / bucket).ceil() as usize + 1,
    );
    let mut buckets: Vec<Vec<[f64; 2]>> = vec![Vec::new(); bw * bh];
    let mut out = Vec::new();
    let flank_width2 = (2.0 * (1.0 + FLANK_WIDE) * fp_cells).powi(2);
    let to_world = |p: [f64; 2]| {
        // Padded cell (x, y) is grid cell (x − 1, y − 1): its centre is at
        // origin + (x − 1 + 0.5)·res.
        [
            g.origin[0] + (p[0] - 0.5) * res,
            g.origin[1] + (p[1] - 0.5) * res,
        ]
    };
    for &(width2, p, across) in &cand {
        if out.len() >= max {
            break;
        }
        let spacing = spacing_of(width2);
        let (bx, by) = ((p[0] / bucket) as usize, (p[1] / bucket) as usize);
        let near = (bx.saturating_sub(1)..=(bx + 1).min(bw - 1)).any(|i| {
            (by.saturating_sub(1)..=(by + 1).min(bh - 1)).any(|j| {
                buckets[j * bw + i]
                    .iter()
                    .any(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < spacing)
            })
        });
        if near {
            continue;
        }
        buckets[by * bw + bx].push(p);
        out.push(to_world(p));
        // Flanks: along the passage (across the obstacle-to-obstacle line) on
        // both sides, so that the waist node has neighbours it can see
        // straight through a doorway too tight for any slanted edge.
        let l = across[0].hypot(across[1]);
        if flanks && l > 0.0 && width2 <= flank_width2 {
            let along = [-across[1] / l, across[0] / l];
            for d in FLANKS {
                for sgn in [1.0, -1.0] {
                    let k = sgn * d * footprint / res;
                    out.push(to_world([p[0] + k * along[0], p[1] + k * along[1]]));
                }
            }
        }
    }
    out
}

/// Distances of the flank nodes from a passage node, in footprint radii.
pub const FLANKS: [f64; 2] = [1.5, 3.0];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_transform_matches_brute_force() {
        let (w, h) = (23usize, 17usize);
        let blocked: Vec<bool> = (0..w * h)
            .map(|k| (k * 7919 + k / 5) % 13 == 0 || k % w == 0)
            .collect();
        let (d2, site) = distance_transform(&blocked, w, h);
        for k in 0..w * h {
            let (x, y) = ((k % w) as f64, (k / w) as f64);
            let best = (0..w * h)
                .filter(|&b| blocked[b])
                .map(|b| ((b % w) as f64 - x).powi(2) + ((b / w) as f64 - y).powi(2))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(d2[k], best, "cell {k}");
            let s = site[k];
            assert!(blocked[s[1] as usize * w + s[0] as usize]);
            let ds = (s[0] as f64 - x).powi(2) + (s[1] as f64 - y).powi(2);
            assert_eq!(ds, best, "site of cell {k}");
        }
    }
}

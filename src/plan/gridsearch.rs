//! Grid search on the footprint's cell classes: the planner's last resort and
//! its proof of "no path".
//!
//! Why: a roadmap of a few hundred samples can miss a passage on a map it has
//! never seen (a doorway a little wider than the robot, one among hundreds on
//! a large map), and growing it blindly neither guarantees a path nor tells
//! when none exists. The occupancy grid can answer both. The distance
//! transform that finds the narrow passages ([`super::passages`]) also gives
//! every cell a class for the footprint (`robot.radius + planner.clearance`,
//! plus the collider's f32 margin) from the distance of its centre to the
//! nearest blocked cell square (the map edge counts as blocked):
//!
//! - [`BLOCKED`]: the footprint at the centre overlaps a blocked square;
//! - [`MAYBE`]: within half a cell diagonal of touching: the collider decides;
//! - [`FREE`]: the footprint at the centre is free;
//! - [`SAFE`]: free with half the longest move (a knight move, √5/2 cells)
//!   to spare, so (the distance to the obstacles being 1-Lipschitz) the
//!   footprint swept between two neighbouring `SAFE` centres is free too.
//!
//! [`search`] is A* (Hart, Nilsson & Raphael 1968) over cell centres,
//! 16-connected (knight moves too, as a passage a little wider than the
//! footprint leaves a sliver of free centres that may lie at any angle),
//! Euclidean step costs and heuristic. A step between two `SAFE`
//! cells needs no collision check (except against keep-out circles and
//! `[planner] avoid` zones, which the grid does not know); any other step is
//! checked with [`Collider::segment_free`], so every segment of the result
//! keeps the footprint exactly as the roadmap's edges do. Start and goal join
//! the lattice through the free cells around them (straight checked links).
//! The cell path is then reduced to the vertices where line of sight breaks,
//! ready for the taut pulling the roadmap routes get.
//!
//! Memory: one byte per cell kept with the map's preprocessing; during a
//! search five more (an `f32` cost and a `u8` parent direction per cell).

use super::collision::Collider;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// The footprint at the cell centre overlaps an obstacle or the map edge.
pub const BLOCKED: u8 = 0;
/// The footprint at the centre is free.
pub const FREE: u8 = 1;
/// Free with [`HALF_MOVE`] cells to spare: steps between two such cells are free.
pub const SAFE: u8 = 2;
/// Borderline at cell resolution: the collider decides.
pub const MAYBE: u8 = 3;

/// Cell classes of one map for one footprint (row-major, row 0 at the bottom).
#[derive(Debug, Clone)]
pub struct CellMask {
    pub w: usize,
    pub h: usize,
    /// Cell size, m.
    pub res: f64,
    /// World position of cell (0, 0)'s lower-left corner.
    pub origin: [f64; 2],
    pub class: Vec<u8>,
}

/// Neighbour offsets and their lengths in cells (16-connected: knight moves
/// too, so slivers of free space at any angle keep connected centres); the
/// index is the parent direction.
const MOVES: [(isize, isize, f64); 16] = {
    const R2: f64 = std::f64::consts::SQRT_2;
    const R5: f64 = 2.236_067_977_499_79;
    [
        (1, 0, 1.0),
        (-1, 0, 1.0),
        (0, 1, 1.0),
        (0, -1, 1.0),
        (1, 1, R2),
        (-1, 1, R2),
        (1, -1, R2),
        (-1, -1, R2),
        (2, 1, R5),
        (1, 2, R5),
        (-1, 2, R5),
        (-2, 1, R5),
        (-2, -1, R5),
        (-1, -2, R5),
        (1, -2, R5),
        (2, -1, R5),
    ]
};
/// Half the longest move, in cells: the spare clearance of a [`SAFE`] cell.
pub const HALF_MOVE: f64 = 1.118_033_988_749_895;
const NO_PARENT: u8 = u8::MAX;
/// Parent marker of the cells linked straight to the start point.
const FROM_START: u8 = 16;
/// How far around start and goal (in cells) lattice links are tried.
const LINK_REACH: isize = 2;

#[derive(PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f).then_with(|| o.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl CellMask {
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.class.len()
    }

    /// Whether the mask has no cells.
    pub fn is_empty(&self) -> bool {
        self.class.is_empty()
    }

    /// Centre of cell index `k`.
    pub fn center(&self, k: usize) -> [f64; 2] {
        let (i, j) = (k % self.w, k / self.w);
        [
            self.origin[0] + (i as f64 + 0.5) * self.res,
            self.origin[1] + (j as f64 + 0.5) * self.res,
        ]
    }

    fn cell_of(&self, p: [f64; 2]) -> Option<(isize, isize)> {
        let i = ((p[0] - self.origin[0]) / self.res).floor();
        let j = ((p[1] - self.origin[1]) / self.res).floor();
        (i.is_finite() && j.is_finite()).then_some((i as isize, j as isize))
    }

    fn index(&self, i: isize, j: isize) -> Option<usize> {
        (i >= 0 && j >= 0 && (i as usize) < self.w && (j as usize) < self.h)
            .then(|| j as usize * self.w + i as usize)
    }

    /// Free cells whose centre `p` links to with a free straight segment.
    fn links(&self, col: &Collider, p: [f64; 2]) -> Vec<(usize, f64)> {
        let Some((ci, cj)) = self.cell_of(p) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for dj in -LINK_REACH..=LINK_REACH {
            for di in -LINK_REACH..=LINK_REACH {
                let Some(k) = self.index(ci + di, cj + dj) else {
                    continue;
                };
                if self.class[k] == BLOCKED {
                    continue;
                }
                let c = self.center(k);
                if col.segment_free(p, c) {
                    out.push((k, dist(p, c)));
                }
            }
        }
        out
    }
}

/// Outcome of [`search`].
#[derive(Debug, Clone, PartialEq)]
pub enum GridResult {
    /// A free polyline `from → to` (line-of-sight vertices of the cell path).
    Path(Vec<[f64; 2]>),
    /// `from` and `to` are not connected on the lattice for this footprint.
    Disconnected,
    /// `from` or `to` has no free cell to link to (it hugs a wall at cell resolution).
    Unlinked,
}

/// Shortest 16-connected cell path `from → to` for `col`'s footprint, as a
/// free polyline; `trust_safe`: steps between two [`SAFE`] cells skip the
/// obstacle check (false when `col` has obstacles the mask does not know,
/// such as `[planner] avoid` zones). Keep-out circles are always checked.
/// Deterministic (ties broken by cell index).
pub fn search(
    mask: &CellMask,
    col: &Collider,
    from: [f64; 2],
    to: [f64; 2],
    trust_safe: bool,
) -> GridResult {
    if col.segment_free(from, to) {
        return GridResult::Path(vec![from, to]);
    }
    let starts = mask.links(col, from);
    let goals = mask.links(col, to);
    if starts.is_empty() || goals.is_empty() {
        return GridResult::Unlinked;
    }
    let n = mask.len();
    let mut g = vec![f32::INFINITY; n];
    let mut parent = vec![NO_PARENT; n];
    // Goal-linked cells: cost of their straight link to `to` (others: NaN).
    let mut goal_cost: Vec<(usize, f64)> = goals;
    goal_cost.sort_by_key(|a| a.0);
    let link_to_goal = |k: usize| {
        goal_cost
            .binary_search_by_key(&k, |a| a.0)
            .ok()
            .map(|i| goal_cost[i].1)
    };
    let mut open = BinaryHeap::new();
    for &(k, c) in &starts {
        if (c as f32) < g[k] {
            g[k] = c as f32;
            parent[k] = FROM_START;
            open.push(Open {
                f: c + dist(mask.center(k), to),
                cell: k,
            });
        }
    }
    let step_free = |a: usize, b: usize, pa: [f64; 2], pb: [f64; 2]| {
        let (ca, cb) = (mask.class[a], mask.class[b]);
        if trust_safe && ca == SAFE && cb == SAFE {
            col.keep_out_segment_free(pa, pb)
        } else {
            col.segment_free(pa, pb)
        }
    };
    let mut closed = vec![false; n];
    let mut reached = None;
    while let Some(Open { cell, .. }) = open.pop() {
        if closed[cell] {
            continue;
        }
        closed[cell] = true;
        let pc = mask.center(cell);
        // f of a goal-linked cell is its exact total (its heuristic is the straight
        // link), so the first one popped ends the search. (Comparing the total
        // with f would miss it by the f32 rounding of the stored cost.)
        if link_to_goal(cell).is_some() {
            reached = Some(cell);
            break;
        }
        let (i, j) = ((cell % mask.w) as isize, (cell / mask.w) as isize);
        for (d, &(di, dj, len)) in MOVES.iter().enumerate() {
            let Some(m) = mask.index(i + di, j + dj) else {
                continue;
            };
            if closed[m] || mask.class[m] == BLOCKED {
                continue;
            }
            let ng = f64::from(g[cell]) + len * mask.res;
            if (ng as f32) >= g[m] {
                continue;
            }
            let pm = mask.center(m);
            if !step_free(cell, m, pc, pm) {
                continue;
            }
            g[m] = ng as f32;
            parent[m] = d as u8;
            open.push(Open {
                f: ng + dist(pm, to),
                cell: m,
            });
        }
    }
    drop(closed);
    let Some(last) = reached else {
        return GridResult::Disconnected;
    };
    // Walk back through the parent directions.
    let mut cells = vec![last];
    let mut c = last;
    while parent[c] != FROM_START {
        let (di, dj, _) = MOVES[parent[c] as usize];
        let (i, j) = ((c % mask.w) as isize - di, (c / mask.w) as isize - dj);
        c = j as usize * mask.w + i as usize;
        cells.push(c);
    }
    cells.reverse();
    let mut pts = Vec::with_capacity(cells.len() + 2);
    pts.push(from);
    pts.extend(cells.iter().map(|&k| mask.center(k)));
    pts.push(to);
    GridResult::Path(line_of_sight(col, &pts))
}

/// Keep the vertices of a free polyline where line of sight from the last kept one breaks.
fn line_of_sight(col: &Collider, pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i + 1 < pts.len() {
        let mut j = i + 1;
        while j + 1 < pts.len() && col.segment_free(pts[i], pts[j + 1]) {
            j += 1;
        }
        out.push(pts[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mask for rectangles on a `w × h` grid of `res` m (exact classes, by the collider).
    fn mask_for(col: &Collider, w: usize, h: usize, res: f64) -> CellMask {
        let mut m = CellMask {
            w,
            h,
            res,
            origin: [0.0, 0.0],
            class: vec![BLOCKED; w * h],
        };
        for k in 0..w * h {
            if col.point_free(m.center(k)) {
                m.class[k] = MAYBE;
            }
        }
        m
    }

    #[test]
    fn finds_a_path_through_a_gap_and_proves_a_wall_closed() {
        // A wall at x ∈ [4, 5] with a 0.8 m gap at y ∈ [6, 6.8].
        let rects = [[4.0, 0.0, 5.0, 6.0], [4.0, 6.8, 5.0, 10.0]];
        let col = Collider::from_rects(&rects, [0.0, 0.0, 10.0, 10.0], 0.3);
        let m = mask_for(&col, 100, 100, 0.1);
        let GridResult::Path(p) = search(&m, &col, [1.0, 1.0], [9.0, 1.0], true) else {
            panic!("no path");
        };
        for w in p.windows(2) {
            assert!(col.segment_free(w[0], w[1]), "{p:?}");
        }
        assert!(p.iter().any(|q| q[1] > 6.0 && q[1] < 6.8), "{p:?}");
        // Too wide a footprint for the gap: disconnected.
        let fat = col.with_radius(0.45);
        let m = mask_for(&fat, 100, 100, 0.1);
        assert_eq!(
            search(&m, &fat, [1.0, 1.0], [9.0, 1.0], true),
            GridResult::Disconnected
        );
    }
}

//! Pulling a path taut against the footprint-inflated obstacles.
//!
//! The shortest path for a disc among obstacles is straight segments joined
//! by arcs of the footprint radius around obstacle corners. The any-angle
//! search ([`super::astar::lazy_theta_star`]) already gives straight hops
//! between roadmap nodes; what remains is that those nodes float at some
//! distance from the corners they wrap. After a greedy skip of vertices whose
//! neighbours see each other, each round here
//!
//! 1. pulls each vertex towards the chord between its neighbours, as far as
//!    both new segments stay free (bisection on the move): a vertex moved
//!    towards the nearest point of the chord never lengthens the path, as the
//!    sum of distances to two points is convex along that line and least on
//!    the chord; then drops vertices that became redundant;
//! 2. cuts every interior vertex V into two points on its segments, a quarter
//!    of each segment from V (or an eighth, …, until the chord between them is
//!    free): corner cutting, converging to the tangent-arc shape under the pulls.
//!
//! Before the last rounds, a shortest path over the taut path's points where
//! any visible later point may follow (a DAG in path order) takes shortcuts
//! that cross to the other side of an obstacle, which the local pulls cannot.
//!
//! Every segment written is checked with [`Collider::segment_free`], so the
//! taut path keeps exactly the footprint + clearance the roadmap edges had.

use super::collision::Collider;
use super::smooth::densify;

/// Pull-and-cut rounds.
const ROUNDS: usize = 6;
/// Where a corner is cut, as a fraction of each adjacent segment.
const CUT: f64 = 0.25;
/// Cut fractions tried per corner: CUT, CUT/2, …
const CUT_TRIES: usize = 4;
/// Bisection steps of a pull.
const PULL_STEPS: usize = 7;
/// Spacing of the points the first skip may jump to, m.
const DENSE: f64 = 1.0;
/// Spacing of the points of the any-pair shortcut step, m (its cost grows with
/// the square of the point count).
const VIS_DENSE: f64 = 2.0;

fn lerp(a: [f64; 2], b: [f64; 2], t: f64) -> [f64; 2] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The point of segment `a b` nearest to `p`.
fn nearest_on(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    if l2 == 0.0 {
        return a;
    }
    let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
    lerp(a, b, t)
}

/// Pull `path` (whose segments are free for `col`) taut; same end points, never longer.
pub fn pull_taut(col: &Collider, path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let p = pull_rounds(col, &drop_redundant(col, &densify(path, DENSE)));
    // Any-pair shortcuts over the taut path's points may cut across an obstacle
    // (a change of side the local pulls cannot make); pull again after.
    let v = visibility_shortcut(col, &densify(&p, VIS_DENSE));
    if path_len(&v) < path_len(&p) - 1e-9 {
        pull_rounds(col, &v)
    } else {
        p
    }
}

fn path_len(p: &[[f64; 2]]) -> f64 {
    p.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// Shortest path over `p`'s points where any later point that is visible may
/// follow (a DAG in path order): per point, candidates best-first, the first
/// visible one wins, so few segments are checked.
fn visibility_shortcut(col: &Collider, p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = p.len();
    if n < 3 {
        return p.to_vec();
    }
    let mut best = vec![0.0f64; n];
    let mut from = vec![0usize; n];
    let mut cand: Vec<(f64, usize)> = Vec::with_capacity(n);
    for j in 1..n {
        // Through the previous point is always free.
        best[j] = best[j - 1] + dist(p[j - 1], p[j]);
        from[j] = j - 1;
        cand.clear();
        cand.extend(
            (0..j - 1)
                .map(|i| (best[i] + dist(p[i], p[j]), i))
                .filter(|c| c.0 < best[j] - 1e-9),
        );
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let Some(&(c, i)) = cand.iter().find(|c| col.segment_free(p[c.1], p[j])) {
            best[j] = c;
            from[j] = i;
        }
    }
    let mut out = vec![p[n - 1]];
    let mut j = n - 1;
    while j > 0 {
        j = from[j];
        out.push(p[j]);
    }
    out.reverse();
    out
}

/// The pull / drop / cut rounds.
fn pull_rounds(col: &Collider, p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = p.to_vec();
    for round in 0..ROUNDS {
        if p.len() < 3 {
            break;
        }
        pull(col, &mut p);
        p = drop_redundant(col, &p);
        if round + 1 < ROUNDS {
            p = cut_corners(col, &p);
        }
    }
    p
}

/// Replace each interior vertex V by the points a quarter of each segment away,
/// where the chord between them is free.
fn cut_corners(col: &Collider, p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(2 * p.len());
    out.push(p[0]);
    for i in 1..p.len() - 1 {
        let (a, v, b) = (p[i - 1], p[i], p[i + 1]);
        // A vertex past the corner it wraps needs a closer cut: halve until free.
        let cut = (0..CUT_TRIES).map(|k| CUT / (1 << k) as f64).find_map(|f| {
            let (t1, t2) = (lerp(v, a, f), lerp(v, b, f));
            col.segment_free(t1, t2).then_some([t1, t2])
        });
        match cut {
            Some(c) => out.extend(c),
            None => out.push(v),
        }
    }
    out.push(p[p.len() - 1]);
    out
}

/// Move each interior vertex towards the chord of its neighbours while both segments stay free.
fn pull(col: &Collider, p: &mut [[f64; 2]]) {
    for i in 1..p.len() - 1 {
        let (a, v, b) = (p[i - 1], p[i], p[i + 1]);
        let target = nearest_on(a, b, v);
        if dist(v, target) < 1e-4 {
            continue;
        }
        let ok = |q: [f64; 2]| col.segment_free(a, q) && col.segment_free(q, b);
        if ok(target) {
            p[i] = target;
            continue;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..PULL_STEPS {
            let mid = 0.5 * (lo + hi);
            if ok(lerp(v, target, mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        if lo > 0.0 {
            p[i] = lerp(v, target, lo);
        }
    }
}

/// Greedy forward skip: from each kept vertex, go on while the next-but-one is visible.
fn drop_redundant(col: &Collider, p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if p.len() <= 2 {
        return p.to_vec();
    }
    let mut out = vec![p[0]];
    let mut i = 0;
    while i < p.len() - 1 {
        let mut j = i + 1;
        while j + 1 < p.len() && col.segment_free(p[i], p[j + 1]) {
            j += 1;
        }
        out.push(p[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::path_length;

    #[test]
    fn wraps_a_box_corner_nearly_as_tight_as_tangent_and_arc() {
        // Box [4, 0]–[6, 4] in a 10 × 10 room, footprint 0.25: from (1, 1) to (9, 1)
        // the path goes over the box. Start from a loose detour through (5, 8).
        let col = Collider::from_rects(&[[4.0, 0.0, 6.0, 4.0]], [0.0, 0.0, 10.0, 10.0], 0.25);
        let loose = [[1.0, 1.0], [5.0, 8.0], [9.0, 1.0]];
        for w in loose.windows(2) {
            assert!(col.segment_free(w[0], w[1]));
        }
        let t = pull_taut(&col, &loose);
        for w in t.windows(2) {
            assert!(col.segment_free(w[0], w[1]), "{t:?}");
        }
        assert_eq!((t[0], t[t.len() - 1]), (loose[0], loose[2]));
        // Exact: tangents from the ends to circles of radius r around (4, 4) and (6, 4),
        // the arcs around them and the 2 m top side.
        let r = col.radius();
        let tangent = |p: [f64; 2], c: [f64; 2]| {
            let d = dist(p, c);
            ((d * d - r * r).sqrt(), d)
        };
        let (l1, d1) = tangent([1.0, 1.0], [4.0, 4.0]);
        // Angle turned around the corner: from the tangent direction to +x.
        let (cx, cy) = (3.0f64, 3.0f64);
        let phi = cy.atan2(cx) + (r / d1).asin(); // heading of the tangent line
        let exact = 2.0 * (l1 + r * phi) + 2.0;
        let len = path_length(&t);
        println!(
            "taut {len:.4} m, exact {exact:.4} m, loose {:.4}",
            path_length(&loose)
        );
        assert!(len >= exact - 1e-6, "{len} < {exact}");
        assert!(len <= exact * 1.006, "{len} vs {exact}");
    }
}

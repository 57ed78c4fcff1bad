//! Polygon sanity for slip zones: enough distinct vertices, a non-zero area,
//! and no edge crossing or touching another (a simple polygon), so the
//! even-odd containment test of `world::friction` means what the author drew.

/// Why a polygon is not simple, in words for an error message.
pub fn problem(p: &[[f64; 2]]) -> Option<String> {
    let n = p.len();
    if n < 3 {
        return Some(format!("needs at least 3 points, got {n}"));
    }
    if let Some(i) = p
        .iter()
        .position(|q| !(q[0].is_finite() && q[1].is_finite()))
    {
        return Some(format!("point {i} is not a finite number"));
    }
    if n > MAX_POINTS {
        return Some(format!("has {n} points, over the limit of {MAX_POINTS}"));
    }
    for i in 0..n {
        let j = (i + 1) % n;
        if p[i] == p[j] {
            return Some(if j == 0 {
                format!(
                    "the last point repeats the first ({}, {}); polygons close themselves",
                    p[i][0], p[i][1]
                )
            } else {
                format!("points {i} and {j} are the same ({}, {})", p[i][0], p[i][1])
            });
        }
    }
    if collinear(p) {
        return Some(format!(
            "is degenerate (zero area): all {n} points lie on one line"
        ));
    }
    let edge = |i: usize| (p[i], p[(i + 1) % n]);
    for i in 0..n {
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let (a, b) = edge(i);
            let (c, d) = edge(j);
            let bad = if adjacent {
                // Adjacent edges share a vertex; they only conflict when they fold back on each other.
                let (shared, u, v) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                orient(shared, u, v) == 0.0 && dot(sub(u, shared), sub(v, shared)) > 0.0
            } else {
                segments_touch(a, b, c, d)
            };
            if bad {
                return Some(format!(
                    "is self-intersecting: edge {i} ({}, {})→({}, {}) meets edge {j} ({}, {})→({}, {})",
                    a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]
                ));
            }
        }
    }
    if crate::world::friction::polygon_area(p) == 0.0 {
        return Some("is degenerate (zero area)".into());
    }
    None
}

/// Whether every point lies on the line through the first point and the one
/// farthest from it (to a relative 1e-9 of that distance).
fn collinear(p: &[[f64; 2]]) -> bool {
    let a = p[0];
    let d2 = |q: &[f64; 2]| (q[0] - a[0]).powi(2) + (q[1] - a[1]).powi(2);
    let Some(b) = p.iter().max_by(|x, y| d2(x).total_cmp(&d2(y))) else {
        return true;
    };
    let len2 = d2(b);
    len2 == 0.0 || p.iter().all(|&q| orient(a, *b, q).abs() <= 1e-9 * len2)
}

/// Most vertices accepted (the check is quadratic).
pub const MAX_POINTS: usize = 4096;

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Twice the signed area of triangle (a, b, c).
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether collinear point `c` lies within the bounding box of segment a–b.
fn within(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> bool {
    c[0] >= a[0].min(b[0])
        && c[0] <= a[0].max(b[0])
        && c[1] >= a[1].min(b[1])
        && c[1] <= a[1].max(b[1])
}

/// Whether closed segments a–b and c–d share a point.
fn segments_touch(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let d1 = orient(c, d, a);
    let d2 = orient(c, d, b);
    let d3 = orient(a, b, c);
    let d4 = orient(a, b, d);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && within(c, d, a))
        || (d2 == 0.0 && within(c, d, b))
        || (d3 == 0.0 && within(a, b, c))
        || (d4 == 0.0 && within(a, b, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simple_and_broken_polygons() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(problem(&square), None);
        let bowtie = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(problem(&bowtie).unwrap().contains("self-intersecting"));
        assert!(problem(&square[..2]).unwrap().contains("at least 3"));
        let closed = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]];
        assert!(problem(&closed).unwrap().contains("repeats the first"));
        // A spike folding back along an edge.
        let spike = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        assert!(problem(&spike).is_some());
        let flat = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        assert!(problem(&flat).unwrap().contains("degenerate (zero area)"));
        let diagonal = [[0.0, 0.0], [3.0, 3.0], [1.0, 1.0], [2.0, 2.0]];
        assert!(
            problem(&diagonal)
                .unwrap()
                .contains("degenerate (zero area)")
        );
        // A concave (L-shaped) polygon is fine.
        let l = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        assert_eq!(problem(&l), None);
        // A vertex touching a non-adjacent edge.
        let touch = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.0], [0.0, 2.0]];
        assert!(problem(&touch).is_some());
    }
}

//! Collision-checked rounding of sharp path corners.
//!
//! A corner V with turn angle Δ (between [`SMOOTH_MAX`] and [`MAX_TURN`]) is
//! replaced by a circular arc of radius ρ tangent to both segments at
//! T₁ = V − d·u₁ and T₂ = V + d·u₂ (d = ρ·tan(|Δ|/2)), written as short
//! chords whose turn angles are at most 0.3 rad, so the trajectory then
//! rounds them on the fly instead of stopping. The arc and its chords lie in
//! the triangle T₁VT₂. Claim: if the footprint capsules of T₁V, VT₂ (parts
//! of checked segments) and T₁T₂ are free and the triangle's inradius is
//! below the footprint radius r, every footprint centred in the triangle is
//! free. (An obstacle point q within r of a triangle point p: if q is outside
//! the triangle, the nearest triangle point to q is on an edge, so that edge's
//! capsule is hit; if q is inside, an edge is within the inradius < r of q.)
//! Candidates start at ρ = [`RHO_TARGET`] (and d ≤ 0.45 of each adjacent
//! segment) and halve until the check passes or ρ < [`RHO_MIN`] (then the
//! corner stays, and the robot turns in place there).

use super::collision::Collider;
use super::trajectory::SMOOTH_MAX;
use crate::model::wrap_angle;

/// Corners sharper than this stay (in-place turn), rad.
pub const MAX_TURN: f64 = 2.0;
/// First arc radius tried, m.
pub const RHO_TARGET: f64 = 1.0;
/// Smallest arc radius worth using, m.
pub const RHO_MIN: f64 = 0.15;
/// Largest turn per chord of a written arc, rad.
const CHORD_TURN: f64 = 0.3;

/// Round the corners of `path` where the footprint allows.
pub fn round_corners(col: &Collider, path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = path.len();
    if n < 3 {
        return path.to_vec();
    }
    let r = col.radius();
    let seg = |i: usize| {
        let (p, q) = (path[i], path[i + 1]);
        let l = (q[0] - p[0]).hypot(q[1] - p[1]);
        ((q[1] - p[1]).atan2(q[0] - p[0]), l)
    };
    let mut out = vec![path[0]];
    for (i, &v) in path.iter().enumerate().take(n - 1).skip(1) {
        let (h1, l1) = seg(i - 1);
        let (h2, l2) = seg(i);
        let dth = wrap_angle(h2 - h1);
        let half = 0.5 * dth.abs();
        if dth.abs() <= SMOOTH_MAX || dth.abs() > MAX_TURN || l1 < 1e-9 || l2 < 1e-9 {
            out.push(v);
            continue;
        }
        let (u1, u2) = ([h1.cos(), h1.sin()], [h2.cos(), h2.sin()]);
        let mut d = (RHO_TARGET * half.tan()).min(0.45 * l1).min(0.45 * l2);
        let mut placed = false;
        while d / half.tan() >= RHO_MIN {
            let t1 = [v[0] - d * u1[0], v[1] - d * u1[1]];
            let t2 = [v[0] + d * u2[0], v[1] + d * u2[1]];
            // Isosceles triangle: legs d, apex angle π − |Δ|, base 2d·cos(|Δ|/2).
            let base = 2.0 * d * half.cos();
            let inradius = 0.5 * d * d * dth.abs().sin() / (d + 0.5 * base);
            if inradius < r && col.segment_free(t1, t2) {
                let rho = d / half.tan();
                let sign = dth.signum();
                // Centre: left normal of u1 times sign.
                let c = [t1[0] - sign * rho * u1[1], t1[1] + sign * rho * u1[0]];
                let m = (dth.abs() / CHORD_TURN).ceil().max(1.0) as usize;
                out.push(t1);
                for k in 1..m {
                    let h = h1 + sign * dth.abs() * k as f64 / m as f64;
                    out.push([c[0] + sign * rho * h.sin(), c[1] - sign * rho * h.cos()]);
                }
                out.push(t2);
                placed = true;
                break;
            }
            d *= 0.5;
        }
        if !placed {
            out.push(v);
        }
    }
    out.push(path[n - 1]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_a_free_corner_and_keeps_a_tight_one() {
        let free = Collider::from_rects(&[], [0.0, 0.0, 10.0, 10.0], 0.25);
        let path = [[1.0, 1.0], [5.0, 1.0], [5.0, 5.0]];
        let r = round_corners(&free, &path);
        assert!(r.len() > 4, "{r:?}");
        for w in r.windows(3) {
            let h1 = (w[1][1] - w[0][1]).atan2(w[1][0] - w[0][0]);
            let h2 = (w[2][1] - w[1][1]).atan2(w[2][0] - w[1][0]);
            assert!(wrap_angle(h2 - h1).abs() <= SMOOTH_MAX);
        }
        // An obstacle hugging the inside of the corner: the chord is blocked.
        let tight = Collider::from_rects(&[[3.0, 1.3, 4.7, 3.0]], [0.0, 0.0, 10.0, 10.0], 0.25);
        assert!(tight.segment_free([1.0, 1.0], [5.0, 1.0]));
        assert!(tight.segment_free([5.0, 1.0], [5.0, 5.0]));
        let r = round_corners(&tight, &path);
        for w in r.windows(2) {
            assert!(tight.segment_free(w[0], w[1]));
        }
    }
}

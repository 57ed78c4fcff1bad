//! Shortcut smoothing of a roadmap path (the planner's post-processing before
//! [`super::taut`], which replaced it because shortcuts over one path never
//! change the side of an obstacle it passes; [`densify`] is still used).
//!
//! Greedy visibility shortcut: from each kept waypoint jump to the farthest
//! later waypoint that the swept footprint reaches collision-free, over the
//! path densified to ≤ 0.5 m spacing (so shortcuts may start and end inside a
//! roadmap edge), twice. Fewer
//! vertices also means fewer in-place turns for the trajectory. Every
//! shortcut is checked with [`Collider::segment_free`], so the smoothed path
//! is exactly as safe as the roadmap edges.

use super::collision::Collider;

/// Farthest-visible shortcutting.
pub fn shortcut(col: &Collider, path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let mut out = vec![path[0]];
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 && !col.segment_free(path[i], path[j]) {
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    out
}

/// The former smoothing: shortcut twice over the densified path.
pub fn smooth(col: &Collider, path: &[[f64; 2]]) -> Vec<[f64; 2]> {
    // Shortcut between points *along* the segments too (every ≤ 0.5 m), so
    // corners are cut where the free space allows rather than at roadmap nodes.
    let s = shortcut(col, &densify(path, 0.5));
    // A second pass can only remove more vertices (fewer in-place turns).
    shortcut(col, &s)
}

/// Insert points so no segment is longer than `step`.
pub fn densify(path: &[[f64; 2]], step: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(path.len());
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / step).ceil().max(1.0) as usize;
        for i in 0..n {
            let t = i as f64 / n as f64;
            out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
        }
    }
    out.extend(path.last());
    out
}

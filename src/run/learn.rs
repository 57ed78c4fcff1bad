//! Feeding a detection back into planning: where did the floor fail us?
//!
//! When a fault is declared, the robot knows (from its own estimates, never
//! the ground truth) where it was while the detector's evidence built up. That
//! stretch becomes a circular slip zone in `learned_zones.toml`, in the
//! slip-zone file format, with a friction estimate; listing the file in
//! `[planner] avoid` makes the next run's roadmap route around it.

use super::trace::TraceRow;
use crate::sim::G;
use crate::world::{Zone, ZoneGeometry};
use std::fmt::Write;

/// Extra margin around the evidence stretch, m.
const MARGIN: f64 = 0.25;
/// Steps of evidence looked back at, at most.
const LOOKBACK: usize = 20;

/// A slippery patch inferred from a detection.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedZone {
    pub center: [f64; 2],
    pub radius: f64,
    /// Upper bound on μ: the largest horizontal acceleration the floor gave the robot
    /// while the evidence built up, over g (at least 0.01).
    pub friction: f64,
    pub detected_s: f64,
    pub class: Option<String>,
}

/// The zone learned from a detection at step `detection` (1-based), if any.
/// `robot_radius` widens the zone so that the footprint, not only the centre, avoids it.
pub fn learn(
    rows: &[TraceRow],
    detection: usize,
    dt: f64,
    robot_radius: f64,
    class: Option<String>,
) -> Option<LearnedZone> {
    let end = detection.min(rows.len());
    if end == 0 {
        return None;
    }
    // Evidence: the steps since the detector's score last stood at zero.
    let mut start = end - 1;
    while start > 0 && end - start < LOOKBACK && rows[start - 1].score > 0.0 {
        start -= 1;
    }
    let pts: Vec<[f64; 2]> = rows[start..end]
        .iter()
        .map(|r| [r.est[0], r.est[1]])
        .collect();
    let n = pts.len() as f64;
    let center = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let spread = pts
        .iter()
        .map(|p| (p[0] - center[0]).hypot(p[1] - center[1]))
        .fold(0.0, f64::max);
    // Accelerations by second differences of the estimate over the stretch and the step before.
    let from = start.saturating_sub(2);
    let accel = rows[from..end]
        .windows(3)
        .map(|w| {
            let ax = (w[2].est[0] - 2.0 * w[1].est[0] + w[0].est[0]) / (dt * dt);
            let ay = (w[2].est[1] - 2.0 * w[1].est[1] + w[0].est[1]) / (dt * dt);
            ax.hypot(ay)
        })
        .fold(0.0, f64::max);
    Some(LearnedZone {
        center,
        radius: spread + robot_radius + MARGIN,
        friction: (accel / G).max(0.01),
        detected_s: detection as f64 * dt,
        class,
    })
}

/// The slip-zone file text: the zones the run already avoided (so learning accumulates
/// over runs) and the newly learned ones.
pub fn zone_file(scenario: &str, known: &[Zone], zones: &[LearnedZone]) -> String {
    let mut s = format!(
        "# Slip zones learned by slipwatch from run \"{scenario}\".\n# List this file in [planner] avoid to plan around them, or in [floor] zones to simulate them.\n"
    );
    let pts = |p: &[[f64; 2]]| {
        p.iter()
            .map(|q| format!("[{}, {}]", q[0], q[1]))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for z in known {
        let geometry = match &z.geometry {
            ZoneGeometry::Circle { center, radius } => {
                format!(
                    "shape = \"circle\"\ncenter = [{}, {}]\nradius = {radius}",
                    center[0], center[1]
                )
            }
            ZoneGeometry::Rect { min, max } => {
                format!(
                    "shape = \"rect\"\nmin = [{}, {}]\nmax = [{}, {}]",
                    min[0], min[1], max[0], max[1]
                )
            }
            ZoneGeometry::Polygon(p) => format!("shape = \"polygon\"\npoints = [{}]", pts(p)),
            ZoneGeometry::Mask { .. } => continue,
        };
        let _ = write!(
            s,
            "\n[[zone]]\nname = {:?}\n{geometry}\nfriction = {}\n",
            z.name, z.friction
        );
    }
    for z in zones {
        let _ = write!(
            s,
            "\n[[zone]]\nname = \"learned at {:.1} s{}\"\nshape = \"circle\"\ncenter = [{:.3}, {:.3}]\nradius = {:.3}\nfriction = {:.3}\n",
            z.detected_s,
            z.class
                .as_deref()
                .map_or(String::new(), |c| format!(": {c}")),
            z.center[0],
            z.center[1],
            z.radius,
            z.friction
        );
    }
    s
}

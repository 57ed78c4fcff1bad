//! Feeding a detection back into planning: where did the floor fail us?
//!
//! When a fault is declared, the robot knows (from its camera's poses where it
//! found the robot, else its own estimates; never the ground truth) where it was
//! while the detector's evidence built up. The camera comes first because the
//! estimate is what a slide corrupts: it follows the spinning wheels until the
//! filter re-locks, so a robot stuck on ice would learn a patch where its encoders
//! said it went, not where it stood. That
//! stretch becomes a circular slip zone in `learned_zones.toml`, in the
//! slip-zone file format, with a friction estimate; listing the file in
//! `[planner] avoid` makes the next run's roadmap route around it.

use super::trace::TraceRow;
use crate::scenario::{ZoneFile, ZoneShape, ZoneSpec};
use crate::sim::G;
use crate::world::{Zone, ZoneGeometry};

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
/// The zone is floor, not footprint: it covers where the wheels touched (the centre's
/// path widened by `half_axle`), and a planner that avoids it adds its own footprint
/// (`robot.radius + planner.clearance`), so the robot's size is not counted twice.
pub fn learn(
    rows: &[TraceRow],
    detection: usize,
    dt: f64,
    half_axle: f64,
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
    let seen = |r: &TraceRow| r.meas.map_or([r.est[0], r.est[1]], |m| [m[0], m[1]]);
    let pts: Vec<[f64; 2]> = rows[start..end].iter().map(seen).collect();
    let n = pts.len() as f64;
    let center = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let spread = pts
        .iter()
        .map(|p| (p[0] - center[0]).hypot(p[1] - center[1]))
        .fold(0.0, f64::max);
    // Accelerations by second differences of the same positions over the stretch and the
    // step before.
    let from = start.saturating_sub(2);
    let at: Vec<[f64; 2]> = rows[from..end].iter().map(seen).collect();
    let accel = at
        .windows(3)
        .map(|w| {
            let ax = (w[2][0] - 2.0 * w[1][0] + w[0][0]) / (dt * dt);
            let ay = (w[2][1] - 2.0 * w[1][1] + w[0][1]) / (dt * dt);
            ax.hypot(ay)
        })
        .fold(0.0, f64::max);
    Some(LearnedZone {
        center,
        radius: spread + half_axle + MARGIN,
        friction: (accel / G).max(0.01),
        detected_s: detection as f64 * dt,
        class,
    })
}

/// The slip-zone file text: the zones the run already avoided (so learning accumulates
/// over runs) and the newly learned ones. Written by the TOML serializer, so no name can
/// break out of its string (a scenario or zone name with a newline stays one value).
pub fn zone_file(scenario: &str, known: &[Zone], zones: &[LearnedZone]) -> String {
    let spec = |name: String, shape: ZoneShape, friction: f64| ZoneSpec {
        name: Some(name),
        friction: Some(friction),
        shape,
        ..ZoneSpec::default()
    };
    let mut file = ZoneFile::default();
    for z in known {
        let s = match &z.geometry {
            ZoneGeometry::Circle { center, radius } => ZoneSpec {
                center: Some(*center),
                radius: Some(*radius),
                ..spec(z.name.clone(), ZoneShape::Circle, z.friction)
            },
            ZoneGeometry::Rect { min, max } => ZoneSpec {
                min: Some(*min),
                max: Some(*max),
                ..spec(z.name.clone(), ZoneShape::Rect, z.friction)
            },
            ZoneGeometry::Polygon(p) => ZoneSpec {
                points: Some(p.clone()),
                ..spec(z.name.clone(), ZoneShape::Polygon, z.friction)
            },
            ZoneGeometry::Mask { .. } => continue,
        };
        file.zone.push(s);
    }
    // Millimetres are plenty; fewer digits keep the file readable.
    let mm = |v: f64| (v * 1000.0).round() / 1000.0;
    for z in zones {
        let class = z
            .class
            .as_deref()
            .map_or(String::new(), |c| format!(": {c}"));
        let name = format!("learned at {:.1} s{class}", z.detected_s);
        file.zone.push(ZoneSpec {
            center: Some([mm(z.center[0]), mm(z.center[1])]),
            radius: Some(mm(z.radius)),
            ..spec(name, ZoneShape::Circle, mm(z.friction))
        });
    }
    // The comment names the run as a one-line escaped string (TOML's serializer would
    // write a name with a newline as a multi-line string, breaking out of the comment).
    let quoted = serde_json::to_string(scenario).unwrap_or_default();
    // Plain numbers, strings and arrays always serialize; were it ever to fail, the
    // file would still be a valid (empty) zone file rather than a torn one.
    let body = toml::to_string(&file).unwrap_or_default();
    format!(
        "# Slip zones learned by slipwatch from run {quoted}.\n\
         # List this file in [planner] avoid to plan around them, or in [floor] zones to simulate them.\n\n{body}"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{ZoneFile, parse_toml};
    use std::path::Path;

    #[test]
    fn names_cannot_inject_zones() {
        let evil = "x\"\n\n[[zone]]\nshape = \"circle\"\ncenter = [0.0, 0.0]\nradius = 99.0\nfriction = 0.0\n#";
        let known = Zone {
            name: evil.to_string(),
            friction: 0.2,
            geometry: ZoneGeometry::Rect {
                min: [1.0, 1.0],
                max: [2.0, 3.0],
            },
            active: None,
            incline: None,
            bbox: [1.0, 1.0, 2.0, 3.0],
        };
        let learned = LearnedZone {
            center: [4.12345, 5.0],
            radius: 0.5,
            friction: 0.03,
            detected_s: 12.34,
            class: Some("slip\n[[zone]]".into()),
        };
        let text = zone_file(evil, &[known], &[learned]);
        let zf: ZoneFile = parse_toml(Path::new("learned_zones.toml"), &text).unwrap();
        assert_eq!(zf.zone.len(), 2, "{text}");
        assert_eq!(zf.zone[0].name.as_deref(), Some(evil));
        assert_eq!(zf.zone[0].max, Some([2.0, 3.0]));
        assert_eq!(zf.zone[1].center, Some([4.123, 5.0]));
        assert_eq!(
            zf.zone[1].name.as_deref(),
            Some("learned at 12.3 s: slip\n[[zone]]")
        );
        assert!(text.starts_with("# Slip zones learned by slipwatch from run \"x\\\"\\n"));
    }
}

//! `learned_zones.toml`: the slip map's slippery cells as a slip-zone file.
//!
//! There is one learner, the run's [`SlipMap`] (the supervisor feeds it grip and slip
//! evidence at the wheels; the replan plans around it). The zone file is a view of it:
//! each 4-connected region of cells learned slippery becomes rectangles that cover
//! exactly its cells (runs of cells along a row, merged with the identical runs of the
//! rows above), with the region's μ bound as friction. Listing the file in
//! `[planner] avoid` keeps a later run out of the same cells the robot planned around
//! (the planner adds its own footprint), and `[floor] zones` simulates them.

use super::slipmap::SlipMap;
use crate::scenario::{ZoneFile, ZoneShape, ZoneSpec};
use crate::world::{Zone, ZoneGeometry};
use std::collections::{BTreeMap, BTreeSet};

/// One rectangle of a region of cells learned slippery.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnedZone {
    pub min: [f64; 2],
    pub max: [f64; 2],
    /// The region's upper bound on μ: the smallest of its cells' bounds (at least 0.005).
    pub friction: f64,
    /// The region it belongs to (0, 1, … in the map's cell order).
    pub region: usize,
}

/// The slippery cells of `map` as rectangles, region by region (see the module docs).
pub fn learn(map: &SlipMap) -> Vec<LearnedZone> {
    let cells: BTreeSet<(i64, i64)> = map.slippery_keys().into_iter().collect();
    let mut seen = BTreeSet::new();
    let mut out = Vec::new();
    let mut id = 0;
    for &k0 in &cells {
        if !seen.insert(k0) {
            continue;
        }
        // The 4-connected region of k0.
        let mut region = vec![k0];
        let mut todo = vec![k0];
        while let Some((i, j)) = todo.pop() {
            for n in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] {
                if cells.contains(&n) && seen.insert(n) {
                    region.push(n);
                    todo.push(n);
                }
            }
        }
        region.sort_unstable_by_key(|&(i, j)| (j, i));
        let mu = region
            .iter()
            .filter_map(|&k| map.cell_at(k))
            .map(|c| c.mu_hi)
            .fold(f64::INFINITY, f64::min);
        let friction = if mu.is_finite() { mu.max(0.005) } else { 0.005 };
        // Runs of cells along each row: (row, first column, last column).
        let mut runs: Vec<(i64, i64, i64)> = Vec::new();
        for &(i, j) in &region {
            match runs.last_mut() {
                Some(r) if r.0 == j && r.2 + 1 == i => r.2 = i,
                _ => runs.push((j, i, i)),
            }
        }
        // Stack identical runs of consecutive rows: (first column, last column) → open
        // rectangle (first row, last row).
        let mut open: BTreeMap<(i64, i64), (i64, i64)> = BTreeMap::new();
        let mut rects: Vec<(i64, i64, i64, i64)> = Vec::new();
        for (j, a, b) in runs {
            if let Some(r) = open.get_mut(&(a, b))
                && r.1 + 1 == j
            {
                r.1 = j;
                continue;
            }
            if let Some((r0, r1)) = open.insert((a, b), (j, j)) {
                rects.push((a, b, r0, r1));
            }
        }
        rects.extend(open.into_iter().map(|((a, b), (r0, r1))| (a, b, r0, r1)));
        rects.sort_unstable_by_key(|&(a, _, r0, _)| (r0, a));
        for (a, b, r0, r1) in rects {
            let lo = map.cell_min((a, r0));
            let hi = map.cell_min((b + 1, r1 + 1));
            out.push(LearnedZone {
                min: lo,
                max: hi,
                friction,
                region: id,
            });
        }
        id += 1;
    }
    out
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
        let name = format!("learned slippery region {}", z.region);
        file.zone.push(ZoneSpec {
            min: Some([mm(z.min[0]), mm(z.min[1])]),
            max: Some([mm(z.max[0]), mm(z.max[1])]),
            ..spec(name, ZoneShape::Rect, mm(z.friction))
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
         # The cells its slip map learned slippery, as rectangles (friction: the region's μ bound).\n\
         # List this file in [planner] avoid to plan around them, or in [floor] zones to simulate them.\n\n{body}"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{ZoneFile, parse_toml};
    use std::path::Path;

    #[test]
    fn regions_become_rectangles_covering_exactly_their_cells() {
        let mut m = SlipMap::new([0.0, 0.0], 0.2, 0.5);
        // An L of cells (3 along the bottom, 2 up the left) and a lone cell apart.
        for p in [
            [0.1, 0.1],
            [0.3, 0.1],
            [0.5, 0.1],
            [0.1, 0.3],
            [0.1, 0.5],
            [2.1, 2.1],
        ] {
            m.slip(p, 0.02);
        }
        m.slip([2.1, 2.1], 0.01);
        let z = learn(&m);
        let area: f64 = z
            .iter()
            .map(|z| (z.max[0] - z.min[0]) * (z.max[1] - z.min[1]))
            .sum();
        assert!((area - 6.0 * 0.04).abs() < 1e-9, "{z:?}");
        assert_eq!(z.iter().map(|z| z.region).max(), Some(1));
        for c in m.slippery_cells() {
            let n = z
                .iter()
                .filter(|z| {
                    (z.min[0]..z.max[0]).contains(&c[0]) && (z.min[1]..z.max[1]).contains(&c[1])
                })
                .count();
            assert_eq!(n, 1, "{c:?} in {z:?}");
        }
        let lone = z.iter().find(|z| z.min == [2.0, 2.0]).unwrap();
        assert_eq!(lone.friction, 0.01);
        assert!(
            z.iter()
                .filter(|z| z.region != lone.region)
                .all(|z| z.friction == 0.02)
        );
    }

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
            min: [4.12345, 5.0],
            max: [4.5, 5.2],
            friction: 0.03,
            region: 0,
        };
        let text = zone_file(evil, &[known], &[learned]);
        let zf: ZoneFile = parse_toml(Path::new("learned_zones.toml"), &text).unwrap();
        assert_eq!(zf.zone.len(), 2, "{text}");
        assert_eq!(zf.zone[0].name.as_deref(), Some(evil));
        assert_eq!(zf.zone[0].max, Some([2.0, 3.0]));
        assert_eq!(zf.zone[1].min, Some([4.123, 5.0]));
        assert_eq!(
            zf.zone[1].name.as_deref(),
            Some("learned slippery region 0")
        );
        assert!(text.starts_with("# Slip zones learned by slipwatch from run \"x\\\"\\n"));
    }
}

//! The world: occupancy grid, friction field and slip zones.
//!
//! [`World::build`] turns a parsed scenario into everything static the
//! other stages need: the grid (from a map_server YAML or the inline form)
//! and the friction field (nominal μ plus zones from files and inline
//! tables). It checks only what it must to build; `scenario::validate`
//! checks the rest and explains.

pub mod friction;
pub mod grid;
pub mod map;
pub mod nav2_mask;

pub use friction::{FloorSample, FrictionField, MaskGrid, Zone, ZoneGeometry};
pub use grid::{Cell, CellRect, OccupancyGrid};

use crate::scenario::{
    ConfigError, LoadedScenario, Source, UnknownAs, ZoneFile, ZoneShape, ZoneSpec, parse_toml,
};
#[cfg(test)]
use std::path::Path;
use std::path::PathBuf;

/// Where a zone was written: file, key path, source text (for line numbers).
#[derive(Debug, Clone)]
pub struct ZoneOrigin {
    pub file: PathBuf,
    pub key: String,
    /// The file's text, shared by all its zones (for error locations).
    pub text: std::sync::Arc<str>,
}

/// Static world of a scenario.
#[derive(Debug, Clone)]
pub struct World {
    pub grid: OccupancyGrid,
    pub unknown: UnknownAs,
    pub friction: FrictionField,
    /// Zones the planner must keep out of (`planner.avoid`); not part of the floor.
    pub avoid: Vec<Zone>,
    /// The saved slip map a run starts from (`planner.slip_map`), as map_server reads
    /// it in `raw` mode (values 0…100: P(slippery) in percent).
    pub slip_map: Option<OccupancyGrid>,
}

impl World {
    /// Build the world of a scenario: load its map and zones.
    pub fn build(ls: &LoadedScenario) -> Result<World, ConfigError> {
        let s = &ls.scenario;
        let params =
            map::map_params(&s.map, &ls.source, &ls.file).map_err(|e| e.located(&ls.text))?;
        let grid = map::load_grid(&ls.source, &params)?;
        Self::with_grid(ls, grid)
    }

    /// As [`World::build`] with the scenario's map already loaded (validation loads it
    /// first for its placement checks; decoding a large map twice is wasted work).
    pub fn with_grid(ls: &LoadedScenario, grid: OccupancyGrid) -> Result<World, ConfigError> {
        let s = &ls.scenario;
        let mut specs: Vec<(ZoneSpec, ZoneOrigin, Source)> = Vec::new();
        let scenario_text: std::sync::Arc<str> = ls.text.as_str().into();
        for (k, z) in s.floor.zone.iter().enumerate() {
            let origin = ZoneOrigin {
                file: ls.file.clone(),
                key: format!("floor.zone[{k}]"),
                text: scenario_text.clone(),
            };
            specs.push((z.clone(), origin, ls.source.clone()));
        }
        for (k, rel) in s.floor.zones.iter().enumerate() {
            specs.extend(read_zone_file(ls, rel, &format!("floor.zones[{k}]"))?);
        }
        let mut zones = Vec::with_capacity(specs.len());
        for (spec, origin, src) in specs {
            zones.push(build_zone(&spec, &origin, &src).map_err(|e| e.located(&origin.text))?);
        }
        let friction = FrictionField::new(s.floor.friction, zones, grid.bounds());
        let mut avoid = Vec::new();
        for (k, rel) in s.planner.avoid.iter().enumerate() {
            let key = format!("planner.avoid[{k}]");
            if nav2_mask::is_mask_yaml(rel) {
                avoid.extend(nav2_mask::avoid_from_yaml(&ls.source, rel, &ls.file, &key)?);
                continue;
            }
            for (spec, origin, src) in read_zone_file(ls, rel, &key)? {
                let zone = build_zone(&spec, &origin, &src).map_err(|e| e.located(&origin.text))?;
                if spec.shape != ZoneShape::Mask {
                    avoid.push(zone);
                    continue;
                }
                // The planner keeps out of the mask's slippery cells, as rectangles.
                let rects = nav2_mask::avoid_rects(&zone, s.floor.friction);
                if rects.is_empty() {
                    let k = format!("{}.yaml", origin.key);
                    return Err(ConfigError::new(
                        &origin.file,
                        Some(&k),
                        format!(
                            "no cell of this mask has μ below floor.friction ({}): nothing \
                             for the planner to keep out of",
                            s.floor.friction
                        ),
                    )
                    .located(&origin.text));
                }
                avoid.extend(rects);
            }
        }
        let slip_map = match &s.planner.slip_map {
            Some(rel) => {
                let listed = |mut e: ConfigError| {
                    e.message = format!(
                        "{} (listed in {} key planner.slip_map)",
                        e.message,
                        ls.file.display()
                    );
                    e
                };
                let p = map::read_yaml(&ls.source, rel).map_err(listed)?;
                if p.mode != crate::scenario::MapMode::Raw {
                    return Err(listed(ConfigError::new(
                        ls.source.display(rel),
                        Some("mode"),
                        "a slip map is read in mode: raw (as slipwatch writes slip_map.yaml)",
                    )));
                }
                Some(map::load_grid(&ls.source, &p)?)
            }
            None => None,
        };
        Ok(World {
            grid,
            unknown: s.map.unknown,
            friction,
            avoid,
            slip_map,
        })
    }

    /// Whether cell (i, j) blocks motion.
    pub fn blocked_cell(&self, i: usize, j: usize) -> bool {
        self.grid.blocked(i, j, self.unknown)
    }

    /// Whether world point (x, y) is blocked (outside the map counts as blocked).
    pub fn blocked_at(&self, x: f64, y: f64) -> bool {
        self.grid
            .world_to_cell(x, y)
            .is_none_or(|(i, j)| self.blocked_cell(i, j))
    }

    /// Blocked cells merged into world rectangles `[min_x, min_y, max_x, max_y]`.
    pub fn obstacle_rects(&self) -> Vec<[f64; 4]> {
        self.grid
            .blocked_rects(self.unknown)
            .iter()
            .map(|r| self.grid.rect_world(r))
            .collect()
    }

    /// Distance to the nearest blocked cell or map edge, capped at `max`.
    pub fn clearance(&self, x: f64, y: f64, max: f64) -> f64 {
        self.grid.obstacle_distance(x, y, max, self.unknown)
    }
}

/// The zones of slip-zone file `rel`, listed in the scenario under `key`.
fn read_zone_file(
    ls: &LoadedScenario,
    rel: &std::path::Path,
    key: &str,
) -> Result<Vec<(ZoneSpec, ZoneOrigin, Source)>, ConfigError> {
    let shown = ls.source.display(rel);
    let text = ls.source.read_text(rel).map_err(|mut e| {
        e.message = format!("{} (listed in {} key {key})", e.message, ls.file.display());
        e
    })?;
    let zf: ZoneFile = parse_toml(&shown, &text)?;
    let text: std::sync::Arc<str> = text.into();
    let src = ls.source.join(rel);
    Ok(zf
        .zone
        .into_iter()
        .enumerate()
        .map(|(i, z)| {
            let origin = ZoneOrigin {
                file: shown.clone(),
                key: format!("zone[{i}]"),
                text: text.clone(),
            };
            (z, origin, src.clone())
        })
        .collect())
}

/// Load a slip-zone file on its own (for `slipwatch check zones.toml`): every zone as
/// written and as built, with where it was written.
pub fn load_zone_file(
    path: &std::path::Path,
) -> Result<Vec<(ZoneSpec, Zone, ZoneOrigin)>, ConfigError> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let src = Source::Dir(dir.to_path_buf());
    let rel = std::path::Path::new(path.file_name().unwrap_or_default());
    let text = src.read_text(rel)?;
    let zf: ZoneFile = parse_toml(path, &text)?;
    crate::scenario::schema::check_format_version(zf.format_version)
        .map_err(|why| ConfigError::new(path, Some("format_version"), why).located(&text))?;
    let text: std::sync::Arc<str> = text.into();
    zf.zone
        .into_iter()
        .enumerate()
        .map(|(i, spec)| {
            let origin = ZoneOrigin {
                file: path.to_path_buf(),
                key: format!("zone[{i}]"),
                text: text.clone(),
            };
            let zone = build_zone(&spec, &origin, &src).map_err(|e| e.located(&text))?;
            Ok((spec, zone, origin))
        })
        .collect()
}

fn build_zone(spec: &ZoneSpec, origin: &ZoneOrigin, src: &Source) -> Result<Zone, ConfigError> {
    if let Some((k, msg)) = nav2_mask::key_problems(spec).into_iter().next() {
        let key = format!("{}.{k}", origin.key);
        return Err(ConfigError::new(&origin.file, Some(&key), msg));
    }
    if let Some(z) = friction::vector_zone(spec, &origin.file, &origin.key)? {
        return Ok(z);
    }
    debug_assert_eq!(spec.shape, ZoneShape::Mask);
    // The mask image is read by the map rules (mode, thresholds, negate, channel mean,
    // alpha), the zone's own mode and thresholds in place of its YAML's.
    let grid = nav2_mask::mask_grid(spec, &origin.file, &origin.key, src)?;
    let (w, h) = (grid.width, grid.height);
    let bbox = [
        grid.origin[0],
        grid.origin[1],
        grid.origin[0] + w as f64 * grid.resolution,
        grid.origin[1] + h as f64 * grid.resolution,
    ];
    // The zone's μ as reports show it: the lowest its keys give (for a speed mask without
    // a threshold, the lowest of its cells).
    let friction = match (spec.friction_black, spec.friction_white, spec.friction) {
        (Some(b), Some(w), _) => b.min(w),
        (_, _, Some(f)) => f,
        _ => grid
            .mu
            .iter()
            .filter(|m| m.is_finite())
            .fold(spec.friction_full.unwrap_or(0.0), |a, &m| {
                a.min(f64::from(m))
            }),
    };
    Ok(Zone {
        name: spec.name.clone().unwrap_or_else(|| origin.key.clone()),
        friction,
        geometry: ZoneGeometry::Mask { grid },
        active: spec.active,
        incline: spec.incline,
        bbox,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_world_builds() {
        let ls = LoadedScenario::embedded_default();
        let w = World::build(&ls).expect("default world");
        assert_eq!((w.grid.width, w.grid.height), (400, 240));
        assert_eq!(w.friction.zones.len(), 1);
        assert!(w.friction.mu(17.0, 1.5, 0.0) < 0.1);
        assert_eq!(w.friction.mu(17.0, 7.5, 0.0), 0.8);
        assert!(!w.blocked_at(1.0, 1.0));
        assert!(w.blocked_at(3.4, 5.0)); // a shelf
        assert!(w.obstacle_rects().len() < 20);
    }

    #[test]
    fn office_world_builds_with_mask_zone() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/office.toml");
        let ls = LoadedScenario::from_path(&path).unwrap();
        let w = World::build(&ls).unwrap();
        assert_eq!(w.friction.zones.len(), 3);
        assert!((w.friction.mu(7.0, 3.0, 0.0) - 0.04).abs() < 1e-6);
        // Grey 128 in `mode: scale` with thresholds 1 / 0: occ = 127/255 → rint(49.8) = 50.
        assert!((w.friction.mu(8.7, 3.0, 0.0) - (0.8 - 0.76 * 0.5)).abs() < 1e-6);
        assert_eq!(w.friction.mu(1.0, 1.0, 0.0), 0.8);
        assert!(w.friction.sample(2.0, 4.0, 0.0).slope_accel[0] < 0.0);
    }
}

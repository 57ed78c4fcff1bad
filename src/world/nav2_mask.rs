//! Nav2 costmap-filter masks: learned zones written as keepout and speed masks, and
//! such masks read back as slip zones (`shape = "mask"`, `filter = "keepout" | "speed"`)
//! or as areas the planner keeps out of (`[planner] avoid`).
//!
//! A Nav2 filter mask is a map_server map (YAML + image) aligned with the navigation map,
//! paired with a `CostmapFilterInfo` (type, `base`, `multiplier`) that says how a cell's
//! value `v` (0…100, −1 unknown, after map_server's pixel rules) is read:
//! - **keepout** (filter-info type 0): `v = 100` (occupied) is lethal, a keep-out cell.
//!   slipwatch writes it in `mode: trinary` with map_server's default thresholds: a black
//!   pixel (occ 1 > 0.65) is 100, a white one (occ 0 < 0.25) is 0 (free).
//! - **speed** (type 1, percent): the limit is `base + multiplier · v` percent of the
//!   robot's top speed; `v = 0` (and −1) means no limit, and so does a limit outside
//!   (0, 100]. slipwatch writes `mode: scale` with `occupied_thresh: 1.0` and
//!   `free_thresh: 0.0`, where map_server reads a pixel of shade `s` as `v = rint(100 · (1 −
//!   s))` exactly (no cell is clipped to 0 or 100 by the thresholds), with [`SPEED_BASE`]
//!   = 100 and [`SPEED_MULTIPLIER`] = −1: `limit = 100 − v`, so slower floor is darker.
//!
//! **The speed rule** ([`speed_limit_percent`]): on floor of friction μ the robot may go at
//! `sqrt(μ / μ_nominal)` of its top speed. Both things friction bounds scale that way: a
//! stop from speed `u` takes `u² / (2 μ g)`, and a turn of radius `r` holds while `u² / r ≤
//! μ g`; keeping the stopping distance and the turning radius the robot has on nominal
//! floor gives `u ∝ sqrt(μ)`. The percent is rounded and kept in 1…99, so every zone cell is
//! marked (a limit of 100 % would read as value 0, no limit) and none reads as 0 % (Nav2's
//! "no limit" as well).
//!
//! The masks cover the scenario's map cell for cell (same size, resolution and origin);
//! a cell belongs to the learned zones when its centre lies inside one of them.

use super::friction::{MaskGrid, Zone, ZoneGeometry};
use super::grid::{OCCUPIED, OccupancyGrid};
use super::map::{self, MapYamlOut};
use crate::scenario::{ConfigError, MapMode, MaskFilter, Source, UnknownAs, ZoneShape, ZoneSpec};
use std::path::Path;

/// File names of the learned masks in a run's folder.
pub const KEEPOUT_YAML: &str = "learned_keepout.yaml";
pub const KEEPOUT_PGM: &str = "learned_keepout.pgm";
pub const SPEED_YAML: &str = "learned_speed.yaml";
pub const SPEED_PGM: &str = "learned_speed.pgm";
/// The filter-info `base` and `multiplier` of the speed masks slipwatch writes (type 1,
/// percent): limit % = base + multiplier · value.
pub const SPEED_BASE: f64 = 100.0;
pub const SPEED_MULTIPLIER: f64 = -1.0;
/// Range of the speed limit written for a zone cell, percent.
pub const MIN_LIMIT_PERCENT: u8 = 1;
pub const MAX_LIMIT_PERCENT: u8 = 99;
/// map_server thresholds of the masks written: keepout (map_server's defaults) and speed
/// (the identity: v = rint(100 · occ)).
const KEEPOUT_THRESH: (f64, f64) = (0.65, 0.25);
const SPEED_THRESH: (f64, f64) = (1.0, 0.0);

/// The speed limit, percent of top speed, on floor of friction `mu` where the floor's
/// nominal friction is `nominal` (see the module docs).
pub fn speed_limit_percent(mu: f64, nominal: f64) -> u8 {
    let fraction = if nominal > 0.0 && mu.is_finite() {
        (mu.max(0.0) / nominal).sqrt()
    } else {
        1.0
    };
    (100.0 * fraction)
        .round()
        .clamp(f64::from(MIN_LIMIT_PERCENT), f64::from(MAX_LIMIT_PERCENT)) as u8
}

/// μ of a cell whose speed limit is `percent` under the inverse of the speed rule, with
/// `full` the μ of a 100 % limit.
pub fn mu_from_percent(percent: f64, full: f64) -> f64 {
    full * (percent / 100.0).powi(2)
}

/// Per cell of `grid` (row-major, row 0 at the bottom): the lowest μ of the `zones`
/// whose area holds the cell's centre, `None` where no zone does. Time windows are not
/// looked at (a mask has none).
pub fn zone_cells(grid: &OccupancyGrid, zones: &[Zone]) -> Vec<Option<f64>> {
    let mut cells = vec![None; grid.width * grid.height];
    let res = grid.resolution;
    for z in zones {
        // Only the cells whose centres can lie in the zone's box.
        let span = |lo: f64, hi: f64, o: f64, n: usize| {
            let a = ((lo - o) / res - 0.5).ceil().max(0.0) as usize;
            let b = (((hi - o) / res - 0.5).floor() + 1.0).clamp(0.0, n as f64) as usize;
            a..b.max(a)
        };
        let is = span(z.bbox[0], z.bbox[2], grid.origin[0], grid.width);
        for j in span(z.bbox[1], z.bbox[3], grid.origin[1], grid.height) {
            for i in is.clone() {
                let c = grid.cell_center(i, j);
                if let Some(mu) = z.mu_at(c[0], c[1]) {
                    let cell = &mut cells[j * grid.width + i];
                    *cell = Some(cell.map_or(mu, |m: f64| m.min(mu)));
                }
            }
        }
    }
    cells
}

/// The four files of the learned masks: `(keepout yaml, keepout pgm, speed yaml, speed pgm)`.
pub struct MaskFiles {
    pub keepout_yaml: String,
    pub keepout_pgm: Vec<u8>,
    pub speed_yaml: String,
    pub speed_pgm: Vec<u8>,
}

/// The keepout and speed masks of `cells` (from [`zone_cells`]) over `grid`, on floor of
/// nominal friction `nominal`.
pub fn mask_files(
    grid: &OccupancyGrid,
    cells: &[Option<f64>],
    nominal: f64,
) -> Result<MaskFiles, String> {
    let (w, h) = (grid.width as u32, grid.height as u32);
    let mut keepout = image::GrayImage::from_pixel(w, h, image::Luma([255]));
    let mut speed = keepout.clone();
    for (k, mu) in cells.iter().enumerate() {
        let Some(mu) = mu else { continue };
        let (i, j) = ((k % grid.width) as u32, (k / grid.width) as u32);
        // Image row 0 is the top of the map (max y).
        let row = h - 1 - j;
        keepout.put_pixel(i, row, image::Luma([0]));
        speed.put_pixel(
            i,
            row,
            image::Luma([speed_pixel(speed_limit_percent(*mu, nominal))]),
        );
    }
    let yaml = |image: &str, mode: MapMode, (occ, free): (f64, f64)| MapYamlOut {
        image: image.to_string(),
        mode,
        resolution: grid.resolution,
        origin: [grid.origin[0], grid.origin[1], 0.0],
        negate: 0,
        occupied_thresh: occ,
        free_thresh: free,
    };
    let keepout_yaml = yaml(KEEPOUT_PGM, MapMode::Trinary, KEEPOUT_THRESH).to_text(&[
        "Nav2 keepout mask of the slip zones slipwatch learned (black = keep out).",
        "Serve it with a map_server filter-mask server and a costmap_filter_info_server",
        "of type 0 (base 0, multiplier 1); slipwatch reads it as [planner] avoid.",
    ])?;
    let speed_info = format!(
        "of type 1 (percent), base {SPEED_BASE}, multiplier {SPEED_MULTIPLIER}: \
         limit % = 100 - value, value 0 = no limit."
    );
    let speed_yaml = yaml(SPEED_PGM, MapMode::Scale, SPEED_THRESH).to_text(&[
        "Nav2 speed mask of the slip zones slipwatch learned: limit = sqrt(mu / mu_nominal).",
        "Serve it with a map_server filter-mask server and a costmap_filter_info_server",
        &speed_info,
    ])?;
    Ok(MaskFiles {
        keepout_yaml,
        keepout_pgm: map::encode_pgm(&keepout)?,
        speed_yaml,
        speed_pgm: map::encode_pgm(&speed)?,
    })
}

/// The pixel of a speed-mask cell limited to `limit` percent: value `v = (limit − base) /
/// multiplier`, shade `1 − v / 100` (map_server reads it back as `rint(100 · (1 − shade))`).
fn speed_pixel(limit: u8) -> u8 {
    let v = (f64::from(limit) - SPEED_BASE) / SPEED_MULTIPLIER;
    (255.0 * (1.0 - v / 100.0)).round().clamp(0.0, 255.0) as u8
}

/// Write the learned masks of the zones in `zone_text` (the `learned_zones.toml` just
/// written, so the masks hold exactly its zones) over `grid` into `dir`, atomically.
pub fn write_learned(
    dir: &Path,
    grid: &OccupancyGrid,
    nominal: f64,
    zone_text: &str,
) -> std::io::Result<()> {
    let file: crate::scenario::ZoneFile =
        toml::from_str(zone_text).map_err(std::io::Error::other)?;
    let mut zones = Vec::new();
    for (i, spec) in file.zone.iter().enumerate() {
        let key = format!("zone[{i}]");
        let zone = super::friction::vector_zone(spec, Path::new("learned_zones.toml"), &key)
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        zones.extend(zone);
    }
    let files =
        mask_files(grid, &zone_cells(grid, &zones), nominal).map_err(std::io::Error::other)?;
    crate::io::write_atomic(&dir.join(KEEPOUT_PGM), &files.keepout_pgm)?;
    crate::io::write_atomic(&dir.join(KEEPOUT_YAML), files.keepout_yaml.as_bytes())?;
    crate::io::write_atomic(&dir.join(SPEED_PGM), &files.speed_pgm)?;
    crate::io::write_atomic(&dir.join(SPEED_YAML), files.speed_yaml.as_bytes())
}

/// The mask keys a zone spec holds that its shape and filter do not take, or lacks that
/// they need, or whose values are out of range: `(key, message)` pairs (keys relative to
/// the zone).
pub fn key_problems(spec: &ZoneSpec) -> Vec<(&'static str, String)> {
    let mut out = Vec::new();
    let mask_only = [
        ("filter", spec.filter.is_some()),
        ("mode", spec.mode.is_some()),
        ("occupied_thresh", spec.occupied_thresh.is_some()),
        ("free_thresh", spec.free_thresh.is_some()),
        ("base", spec.base.is_some()),
        ("multiplier", spec.multiplier.is_some()),
        ("speed_below", spec.speed_below.is_some()),
        ("friction_full", spec.friction_full.is_some()),
    ];
    if spec.shape != ZoneShape::Mask {
        for (k, set) in mask_only {
            if set {
                out.push((
                    k,
                    format!(
                        "does not belong to shape = \"{}\" (only mask zones take it)",
                        super::friction::shape_name(spec.shape)
                    ),
                ));
            }
        }
        return out;
    }
    let filter = spec.filter.unwrap_or_default();
    let name = filter_name(filter);
    let speed_threshold = spec.speed_below.is_some();
    // (key, set, needed by this filter, taken by this filter)
    let keys = [
        (
            "friction",
            spec.friction.is_some(),
            match filter {
                MaskFilter::Friction => (false, false),
                MaskFilter::Keepout => (true, true),
                MaskFilter::Speed => (speed_threshold, speed_threshold),
            },
        ),
        (
            "friction_black",
            spec.friction_black.is_some(),
            (
                filter == MaskFilter::Friction,
                filter == MaskFilter::Friction,
            ),
        ),
        (
            "friction_white",
            spec.friction_white.is_some(),
            (
                filter == MaskFilter::Friction,
                filter == MaskFilter::Friction,
            ),
        ),
        (
            "base",
            spec.base.is_some(),
            (false, filter == MaskFilter::Speed),
        ),
        (
            "multiplier",
            spec.multiplier.is_some(),
            (false, filter == MaskFilter::Speed),
        ),
        (
            "speed_below",
            speed_threshold,
            (false, filter == MaskFilter::Speed),
        ),
        (
            "friction_full",
            spec.friction_full.is_some(),
            (
                filter == MaskFilter::Speed && !speed_threshold,
                filter == MaskFilter::Speed && !speed_threshold,
            ),
        ),
    ];
    for (k, set, (needed, taken)) in keys {
        if set && !taken {
            let why = match (filter, k) {
                (MaskFilter::Speed, "friction") => {
                    "does not belong to a speed mask without speed_below (μ comes from \
                     friction_full · (limit / 100)²)"
                        .to_string()
                }
                (MaskFilter::Speed, "friction_full") => {
                    "does not belong with speed_below (cells below it are floor of μ `friction`)"
                        .to_string()
                }
                _ => format!("does not belong to a mask zone with filter = \"{name}\""),
            };
            out.push((k, why));
        } else if !set && needed {
            let why = match (filter, k) {
                (MaskFilter::Speed, "friction_full") => {
                    "is required for filter = \"speed\" (or give speed_below and friction)"
                        .to_string()
                }
                _ => format!("is required for a mask zone with filter = \"{name}\""),
            };
            out.push((k, why));
        }
    }
    let num = crate::scenario::validate::num;
    for (k, v) in [
        ("occupied_thresh", spec.occupied_thresh),
        ("free_thresh", spec.free_thresh),
    ] {
        if let Some(v) = v
            && !(0.0..=1.0).contains(&v)
        {
            out.push((k, format!("must be in [0, 1], got {}", num(v))));
        }
    }
    if let (Some(o), Some(f)) = (spec.occupied_thresh, spec.free_thresh)
        && f > o
    {
        out.push((
            "free_thresh",
            format!(
                "must not exceed occupied_thresh ({}), got {}",
                num(o),
                num(f)
            ),
        ));
    }
    if let Some(b) = spec.base
        && !b.is_finite()
    {
        out.push(("base", "must be a finite number".to_string()));
    }
    if let Some(m) = spec.multiplier
        && !(m.is_finite() && m != 0.0)
    {
        out.push((
            "multiplier",
            format!("must be a finite number other than 0, got {}", num(m)),
        ));
    }
    if let Some(p) = spec.speed_below
        && !(p > 0.0 && p <= 100.0)
    {
        out.push((
            "speed_below",
            format!("must be a percent in (0, 100], got {}", num(p)),
        ));
    }
    if let Some(f) = spec.friction_full
        && !(f.is_finite() && f >= 0.0)
    {
        out.push((
            "friction_full",
            format!("friction must be ≥ 0, got {}", num(f)),
        ));
    }
    out
}

/// The name of a mask filter as written in zone files.
pub fn filter_name(f: MaskFilter) -> &'static str {
    match f {
        MaskFilter::Friction => "friction",
        MaskFilter::Keepout => "keepout",
        MaskFilter::Speed => "speed",
    }
}

/// The μ grid of a mask zone (`spec.shape == Mask`, keys checked by [`key_problems`]):
/// its YAML read under map_server's rules with the zone's own `mode` and thresholds in
/// place of the YAML's, each cell's value turned into μ as `filter` says. Errors name
/// `file` and `key` (the zone's key path).
pub fn mask_grid(
    spec: &ZoneSpec,
    file: &Path,
    key: &str,
    src: &Source,
) -> Result<MaskGrid, ConfigError> {
    let at = |k: &str| format!("{key}.{k}");
    if let Some((k, msg)) = key_problems(spec).into_iter().next() {
        return Err(ConfigError::new(file, Some(&at(k)), msg));
    }
    let yaml = spec.yaml.as_ref().ok_or_else(|| {
        ConfigError::new(file, Some(&at("yaml")), "is required for shape = \"mask\"")
    })?;
    let mut p = map::read_yaml(src, yaml)?;
    if let Some(m) = spec.mode {
        p.mode = m;
    }
    p.occupied_thresh = spec.occupied_thresh.unwrap_or(p.occupied_thresh);
    p.free_thresh = spec.free_thresh.unwrap_or(p.free_thresh);
    if p.free_thresh > p.occupied_thresh {
        return Err(ConfigError::new(
            file,
            Some(&at("free_thresh")),
            format!(
                "the mask would be read with free_thresh {} above occupied_thresh {} \
                 (one comes from {})",
                p.free_thresh,
                p.occupied_thresh,
                src.display(yaml).display()
            ),
        ));
    }
    let img = map::decode_image(src, &p.image)?;
    let occ = map::grid_from_image(&img, &p);
    let from = |f: &dyn Fn(i8) -> f32| MaskGrid {
        width: occ.width,
        height: occ.height,
        resolution: occ.resolution,
        origin: occ.origin,
        mu: occ.values.iter().map(|&v| f(v)).collect(),
    };
    // Validation has checked the keys this filter needs; 0 stands in for a missing one.
    let friction = spec.friction.unwrap_or(0.0) as f32;
    Ok(match spec.filter.unwrap_or_default() {
        MaskFilter::Friction => MaskGrid::from_occupancy(
            &occ,
            spec.friction_black.unwrap_or(0.0),
            spec.friction_white.unwrap_or(0.0),
        ),
        MaskFilter::Keepout => from(&|v| if v == OCCUPIED { friction } else { f32::NAN }),
        MaskFilter::Speed => {
            let base = spec.base.unwrap_or(SPEED_BASE);
            let mult = spec.multiplier.unwrap_or(SPEED_MULTIPLIER);
            from(&|v| match speed_limit(v, base, mult) {
                None => f32::NAN,
                Some(pct) => match (spec.speed_below, spec.friction_full) {
                    (Some(below), _) if pct < below => friction,
                    (Some(_), _) => f32::NAN,
                    (None, full) => mu_from_percent(pct, full.unwrap_or(0.0)) as f32,
                },
            })
        }
    })
}

/// The speed limit, percent, Nav2's SpeedFilter takes from mask value `v`: none for
/// `v` 0 (no limit) or −1 (unknown), nor for a limit outside (0, 100) (Nav2 reads one
/// outside (0, 100] as no limit; 100 % limits nothing).
fn speed_limit(v: i8, base: f64, multiplier: f64) -> Option<f64> {
    if v <= 0 {
        return None;
    }
    let pct = base + multiplier * f64::from(v);
    (pct > 0.0 && pct < 100.0).then_some(pct)
}

/// The cells of mask zone `zone` whose μ is below `nominal`, as axis-aligned rectangle
/// zones the planner keeps out of (the planner takes vector zones; neighbouring cells
/// are merged). Empty for other zones.
pub fn avoid_rects(zone: &Zone, nominal: f64) -> Vec<Zone> {
    let ZoneGeometry::Mask { grid } = &zone.geometry else {
        return Vec::new();
    };
    let mut occ = OccupancyGrid::filled(grid.width, grid.height, grid.resolution, grid.origin, 0);
    for (k, mu) in grid.mu.iter().enumerate() {
        if f64::from(*mu) < nominal {
            occ.values[k] = OCCUPIED;
        }
    }
    occ.blocked_rects(UnknownAs::Free)
        .iter()
        .map(|r| {
            let b = occ.rect_world(r);
            Zone {
                name: zone.name.clone(),
                friction: zone.friction,
                geometry: ZoneGeometry::Rect {
                    min: [b[0], b[1]],
                    max: [b[2], b[3]],
                },
                active: zone.active,
                incline: None,
                bbox: b,
            }
        })
        .collect()
}

/// Whether a `[planner] avoid` entry names a mask YAML (rather than a slip-zone file).
pub fn is_mask_yaml(rel: &Path) -> bool {
    rel.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml"))
}

/// The keep-out rectangles of a Nav2 keepout mask listed directly in `[planner] avoid`
/// (as `key`): the cells map_server reads as occupied (100) under the YAML's own mode
/// and thresholds. A mask with no such cell is an error (a speed mask, or an inverted
/// image, would otherwise be silently ignored).
pub fn avoid_from_yaml(
    src: &Source,
    rel: &Path,
    listed_in: &Path,
    key: &str,
) -> Result<Vec<Zone>, ConfigError> {
    let listed = |mut e: ConfigError| {
        e.message = format!(
            "{} (listed in {} key {key})",
            e.message,
            listed_in.display()
        );
        e
    };
    let shown = src.display(rel);
    let p = map::read_yaml(src, rel).map_err(listed)?;
    let img = map::decode_image(src, &p.image).map_err(listed)?;
    let occ = map::grid_from_image(&img, &p);
    let grid = MaskGrid {
        width: occ.width,
        height: occ.height,
        resolution: occ.resolution,
        origin: occ.origin,
        mu: occ
            .values
            .iter()
            .map(|&v| if v == OCCUPIED { 0.0 } else { f32::NAN })
            .collect(),
    };
    let zone = Zone {
        name: shown.display().to_string(),
        friction: 0.0,
        bbox: [0.0; 4],
        geometry: ZoneGeometry::Mask { grid },
        active: None,
        incline: None,
    };
    let rects = avoid_rects(&zone, f64::INFINITY);
    if rects.is_empty() {
        let mode = match p.mode {
            MapMode::Trinary => "trinary",
            MapMode::Scale => "scale",
            MapMode::Raw => "raw",
        };
        return Err(listed(ConfigError::new(
            &shown,
            None,
            format!(
                "no cell of this mask is occupied (value 100) under map_server's rules \
                 (mode: {mode}, occupied_thresh {}): nothing to keep out of. A keepout mask \
                 marks keep-out cells black; for a speed mask list a zone file with \
                 shape = \"mask\", filter = \"speed\" instead",
                p.occupied_thresh
            ),
        )));
    }
    Ok(rects)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::map::MapParams;

    #[test]
    fn speed_pixels_round_trip_through_map_server_scale_mode() {
        let p = MapParams {
            image: Default::default(),
            resolution: 0.05,
            origin: [0.0; 3],
            negate: false,
            occupied_thresh: SPEED_THRESH.0,
            free_thresh: SPEED_THRESH.1,
            mode: MapMode::Scale,
        };
        let mut img = image::GrayImage::new(101, 1);
        for limit in MIN_LIMIT_PERCENT..=MAX_LIMIT_PERCENT {
            img.put_pixel(u32::from(limit), 0, image::Luma([speed_pixel(limit)]));
        }
        img.put_pixel(0, 0, image::Luma([255]));
        let g = map::grid_from_image(&image::DynamicImage::ImageLuma8(img), &p);
        assert_eq!(g.value(0, 0), 0, "white is no limit");
        for limit in MIN_LIMIT_PERCENT..=MAX_LIMIT_PERCENT {
            let v = g.value(usize::from(limit), 0);
            assert_eq!(
                speed_limit(v, SPEED_BASE, SPEED_MULTIPLIER),
                Some(f64::from(limit))
            );
        }
    }

    #[test]
    fn the_speed_rule_keeps_stopping_distance() {
        assert_eq!(speed_limit_percent(0.8, 0.8), MAX_LIMIT_PERCENT);
        assert_eq!(speed_limit_percent(0.2, 0.8), 50);
        assert_eq!(speed_limit_percent(0.0, 0.8), MIN_LIMIT_PERCENT);
        assert_eq!(speed_limit_percent(2.0, 0.8), MAX_LIMIT_PERCENT);
        // u² / (2 μ g) is the same at the limited speed on the slippery floor.
        let u = f64::from(speed_limit_percent(0.05, 0.8)) / 100.0;
        assert!((u * u / 0.05 - 1.0 / 0.8).abs() / (1.0 / 0.8) < 0.02);
        assert!((mu_from_percent(50.0, 0.8) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn zone_cells_take_centres_and_the_lowest_mu() {
        let g = OccupancyGrid::filled(10, 10, 0.1, [1.0, 2.0], 0);
        let a = Zone::circle("a".into(), [1.5, 2.5], 0.2, 0.1);
        // b holds only the four centres 0.07 m from its centre.
        let b = Zone::circle("b".into(), [1.5, 2.5], 0.08, 0.05);
        let cells = zone_cells(&g, &[a.clone(), b]);
        let count = cells.iter().filter(|c| c.is_some()).count();
        // Centres within 0.2 of (1.5, 2.5): offsets ±0.05, ±0.15 → 12 of 16 (corners out).
        assert_eq!(count, 12);
        assert_eq!(cells[4 * 10 + 4], Some(0.05));
        assert_eq!(cells[4 * 10 + 3], Some(0.1));
        let far = Zone::circle("far".into(), [50.0, 50.0], 1.0, 0.1);
        assert!(zone_cells(&g, &[far]).iter().all(Option::is_none));
        assert_eq!(
            zone_cells(&g, &[a]).iter().filter(|c| c.is_some()).count(),
            12
        );
    }
}

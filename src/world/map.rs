//! ROS map_server maps: the YAML description and the image it points at.
//!
//! Semantics follow the ROS 2 map_server (`nav2_map_server/src/map_io.cpp`),
//! which made the Nav2 maps: `image` is relative to the YAML; a pixel's shade
//! is the mean of its colour channels (in `trinary` mode an alpha channel is
//! averaged in as one more channel) scaled to [0, 1], and its occupancy
//! `occ = 1 − shade` (`occ = shade` with `negate`). `trinary`: `occ >
//! occupied_thresh` is occupied (100), `occ < free_thresh` free (0), anything
//! else unknown (−1). `scale`: a pixel that is not fully opaque is unknown,
//! otherwise the same thresholds apply and in-between values become
//! `rint(100 · (occ − free) / (occupied − free))`. `raw`: the value
//! `round(255 · shade)` is the occupancy if it is in 0…100, else unknown
//! (`negate` is ignored, as in map_server). Image row 0 is the top of the map (max y).

use super::grid::{OccupancyGrid, UNKNOWN};
use crate::scenario::{ConfigError, MapMode, MapSpec, Source};
use image::{DynamicImage, ImageReader, Limits};
use serde::Deserialize;
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// Largest map image accepted: side in pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// Largest map image accepted: decoded bytes.
pub const MAX_IMAGE_ALLOC: u64 = 512 << 20;
/// Largest image file accepted on disk, bytes.
pub const MAX_IMAGE_FILE: u64 = 256 << 20;

/// A map_server YAML file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapYaml {
    pub image: PathBuf,
    pub resolution: f64,
    pub origin: Vec<f64>,
    #[serde(default)]
    pub negate: BoolOrInt,
    #[serde(default = "d_occ")]
    pub occupied_thresh: f64,
    #[serde(default = "d_free")]
    pub free_thresh: f64,
    #[serde(default)]
    pub mode: Option<MapMode>,
}
fn d_occ() -> f64 {
    0.65
}
fn d_free() -> f64 {
    0.25
}

/// map_server writes `negate: 0`; people write `negate: false`.
#[derive(Debug, Clone, Copy, Deserialize, Default)]
#[serde(untagged)]
pub enum BoolOrInt {
    Bool(bool),
    Int(i64),
    #[default]
    #[serde(skip)]
    Unset,
}
impl BoolOrInt {
    fn get(self) -> bool {
        match self {
            BoolOrInt::Bool(b) => b,
            BoolOrInt::Int(i) => i != 0,
            BoolOrInt::Unset => false,
        }
    }
}

/// Everything needed to turn an image into a grid.
#[derive(Debug, Clone)]
pub struct MapParams {
    pub image: PathBuf,
    pub resolution: f64,
    pub origin: [f64; 3],
    pub negate: bool,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    pub mode: MapMode,
}

/// Parse a map_server YAML (`rel` under `src`); the image path comes back relative to `src`.
pub fn read_yaml(src: &Source, rel: &Path) -> Result<MapParams, ConfigError> {
    let shown = src.display(rel);
    let text = src.read_text(rel)?;
    parse_map_yaml(&shown, &text, rel.parent().unwrap_or(Path::new("")))
}

/// Parse and check map_server YAML `text` (shown as `shown` in errors); the
/// image path comes back joined to `dir`.
pub fn parse_map_yaml(shown: &Path, text: &str, dir: &Path) -> Result<MapParams, ConfigError> {
    let y: MapYaml = parse_yaml(text).map_err(|e| yaml_error(shown, text, &e))?;
    if y.origin.len() != 3 {
        return Err(ConfigError::new(
            shown,
            Some("origin"),
            format!("must be [x, y, yaw], got {} numbers", y.origin.len()),
        )
        .located_yaml(text, "origin"));
    }
    let p = MapParams {
        image: dir.join(&y.image),
        resolution: y.resolution,
        origin: [y.origin[0], y.origin[1], y.origin[2]],
        negate: y.negate.get(),
        occupied_thresh: y.occupied_thresh,
        free_thresh: y.free_thresh,
        mode: y.mode.unwrap_or_default(),
    };
    check_params(&p, shown).map_err(|e| {
        let key = e.key.clone().unwrap_or_default();
        e.located_yaml(text, &key)
    })?;
    Ok(p)
}

fn parse_yaml(text: &str) -> Result<MapYaml, serde_saphyr::Error> {
    let options = serde_saphyr::Options {
        with_snippet: false,
        ..Default::default()
    };
    serde_saphyr::from_str_with_options(text, options)
}

/// A one-line error for a YAML parse failure, with its line and column and,
/// when the message names a field (`unknown field `x``), that key, else the
/// top-level key written on the error's line.
fn yaml_error(shown: &Path, text: &str, e: &serde_saphyr::Error) -> ConfigError {
    let full = e.to_string();
    let msg = full
        .rsplit_once(" at line ")
        .map_or(full.as_str(), |(m, _)| m)
        .trim();
    let mut err = ConfigError::new(shown, None, format!("invalid map YAML: {msg}"));
    if let Some(loc) = e.location() {
        err = err.at(loc.line() as usize, loc.column() as usize);
    }
    if let Some(key) = msg.split('`').nth(1)
        && (msg.starts_with("unknown field") || msg.starts_with("missing field"))
    {
        err.key = Some(key.to_string());
    }
    if err.key.is_none()
        && let Some(line) = err.line
        && let Some((key, _)) = text
            .lines()
            .nth(line.saturating_sub(1))
            .and_then(|l| l.split_once(':'))
        && !key.is_empty()
        && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    {
        err.key = Some(key.to_string());
    }
    err
}

impl ConfigError {
    /// Attach the line of a top-level YAML key.
    fn located_yaml(mut self, text: &str, key: &str) -> Self {
        if let Some(i) = text
            .lines()
            .position(|l| l.trim_start().starts_with(&format!("{key}:")))
        {
            self.line = Some(i + 1);
        }
        self
    }
}

fn check_params(p: &MapParams, file: &Path) -> Result<(), ConfigError> {
    let bad = |key: &str, msg: String| Err(ConfigError::new(file, Some(key), msg));
    if !(p.resolution.is_finite() && p.resolution > 0.0) {
        return bad(
            "resolution",
            format!("must be > 0 m per cell, got {}", p.resolution),
        );
    }
    if p.origin.iter().any(|v| !v.is_finite()) {
        return bad("origin", "must be finite numbers".into());
    }
    if p.origin[2].abs() > 1e-9 {
        return bad(
            "origin",
            format!(
                "a rotated map (yaw = {}) is not supported; rotate the image instead",
                p.origin[2]
            ),
        );
    }
    if !(0.0..=1.0).contains(&p.occupied_thresh) {
        return bad(
            "occupied_thresh",
            format!("must be in [0, 1], got {}", p.occupied_thresh),
        );
    }
    if !(0.0..=1.0).contains(&p.free_thresh) || p.free_thresh > p.occupied_thresh {
        return bad(
            "free_thresh",
            format!("must be in [0, occupied_thresh], got {}", p.free_thresh),
        );
    }
    Ok(())
}

/// The map parameters a scenario's `[map]` table gives (YAML or inline form).
pub fn map_params(spec: &MapSpec, src: &Source, file: &Path) -> Result<MapParams, ConfigError> {
    match (&spec.yaml, &spec.image) {
        (Some(_), Some(_)) => Err(ConfigError::new(
            file,
            Some("map.image"),
            "give either map.yaml or map.image, not both",
        )),
        (None, None) => Err(ConfigError::new(
            file,
            Some("map"),
            "needs `yaml` (a map_server YAML) or `image` + `resolution`",
        )),
        (Some(y), None) => {
            for (k, set) in [
                ("resolution", spec.resolution.is_some()),
                ("origin", spec.origin.is_some()),
                ("negate", spec.negate.is_some()),
                ("occupied_thresh", spec.occupied_thresh.is_some()),
                ("free_thresh", spec.free_thresh.is_some()),
                ("mode", spec.mode.is_some()),
            ] {
                if set {
                    return Err(ConfigError::new(
                        file,
                        Some(&format!("map.{k}")),
                        "belongs in the map YAML when map.yaml is given",
                    ));
                }
            }
            read_yaml(src, y)
        }
        (None, Some(img)) => {
            let Some(resolution) = spec.resolution else {
                return Err(ConfigError::new(
                    file,
                    Some("map.resolution"),
                    "is required with map.image",
                ));
            };
            let p = MapParams {
                image: img.clone(),
                resolution,
                origin: spec.origin.unwrap_or([0.0; 3]),
                negate: spec.negate.unwrap_or(false),
                occupied_thresh: spec.occupied_thresh.unwrap_or(0.65),
                free_thresh: spec.free_thresh.unwrap_or(0.25),
                mode: spec.mode.unwrap_or_default(),
            };
            check_params(&p, file).map_err(|mut e| {
                e.file = file.to_path_buf();
                e.key = e.key.map(|k| format!("map.{k}"));
                e
            })?;
            Ok(p)
        }
    }
}

/// Decode an image with size limits, so a hostile file cannot exhaust memory.
/// The header is read first so an oversized image gets a clear message.
pub fn decode_image(src: &Source, rel: &Path) -> Result<DynamicImage, ConfigError> {
    let shown = src.display(rel);
    let bytes = src.read(rel, MAX_IMAGE_FILE)?;
    decode_image_bytes(&shown, &bytes)
}

/// [`decode_image`] on bytes already read; `shown` names the file in errors.
pub fn decode_image_bytes(shown: &Path, bytes: &[u8]) -> Result<DynamicImage, ConfigError> {
    let reader = || {
        ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| ConfigError::new(shown, None, format!("cannot read image: {e}")))
    };
    if reader()?.format().is_none() {
        return Err(ConfigError::new(
            shown,
            None,
            "not a PGM/PPM or PNG image (unrecognised header)",
        ));
    }
    let (w, h) = reader()?
        .into_dimensions()
        .map_err(|e| ConfigError::new(shown, None, format!("cannot decode image header: {e}")))?;
    if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(ConfigError::new(
            shown,
            None,
            format!("image is {w} × {h} pixels, over the limit of {MAX_IMAGE_SIDE} pixels a side"),
        ));
    }
    if w == 0 || h == 0 {
        return Err(ConfigError::new(
            shown,
            None,
            format!("image is empty ({w} × {h} pixels)"),
        ));
    }
    let mut reader = reader()?;
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_IMAGE_ALLOC);
    reader.limits(limits);
    reader
        .decode()
        .map_err(|e| ConfigError::new(shown, None, format!("cannot decode image: {e}")))
}

/// Load the occupancy grid `p` describes.
pub fn load_grid(src: &Source, p: &MapParams) -> Result<OccupancyGrid, ConfigError> {
    let img = decode_image(src, &p.image)?;
    let shown = src.display(&p.image);
    if img.width() == 0 || img.height() == 0 {
        return Err(ConfigError::new(&shown, None, "image is empty"));
    }
    Ok(grid_from_image(&img, p))
}

/// Apply map_server's pixel rules (see the module docs) to a decoded image.
pub fn grid_from_image(img: &DynamicImage, p: &MapParams) -> OccupancyGrid {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut g = OccupancyGrid::filled(w, h, p.resolution, [p.origin[0], p.origin[1]], UNKNOWN);
    let has_alpha = img.color().has_alpha();
    let mut put = |px: u32, py: u32, sum: f64, n: f64, alpha: u8| {
        let shade = sum / n / 255.0;
        let j = h - 1 - py as usize;
        g.set(px as usize, j, cell_value(shade, alpha, p));
    };
    match img {
        DynamicImage::ImageLuma8(l) => {
            for (px, py, v) in l.enumerate_pixels() {
                put(px, py, v.0[0] as f64, 1.0, 255);
            }
        }
        _ => {
            let rgba = img.to_rgba8();
            for (px, py, v) in rgba.enumerate_pixels() {
                let [r, gr, b, a] = v.0;
                let mut sum = r as f64 + gr as f64 + b as f64;
                let mut n = 3.0;
                if has_alpha && p.mode == MapMode::Trinary {
                    sum += a as f64;
                    n += 1.0;
                }
                put(px, py, sum, n, a);
            }
        }
    }
    g
}

/// map_server's value of one pixel of brightness `shade` ∈ [0, 1] and opacity `alpha`.
fn cell_value(shade: f64, alpha: u8, p: &MapParams) -> i8 {
    let occ = if p.negate { shade } else { 1.0 - shade };
    match p.mode {
        MapMode::Trinary => {
            if p.occupied_thresh < occ {
                100
            } else if occ < p.free_thresh {
                0
            } else {
                UNKNOWN
            }
        }
        MapMode::Scale => {
            if alpha != 255 {
                UNKNOWN
            } else if p.occupied_thresh < occ {
                100
            } else if occ < p.free_thresh {
                0
            } else {
                let r = (occ - p.free_thresh) / (p.occupied_thresh - p.free_thresh) * 100.0;
                // NaN (equal thresholds) casts to 0.
                r.round_ties_even().clamp(0.0, 100.0) as i8
            }
        }
        MapMode::Raw => {
            let v = (shade * 255.0).round();
            if (0.0..=100.0).contains(&v) {
                v as i8
            } else {
                UNKNOWN
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma};

    fn params(mode: MapMode, negate: bool) -> MapParams {
        MapParams {
            image: PathBuf::new(),
            resolution: 0.1,
            origin: [1.0, 2.0, 0.0],
            negate,
            occupied_thresh: 0.65,
            free_thresh: 0.25,
            mode,
        }
    }

    #[test]
    fn trinary_scale_raw_and_negate() {
        // Top row: black, mid grey, white; bottom row: 50 (raw), 205, 254.
        let mut img = GrayImage::new(3, 2);
        for (i, v) in [0u8, 128, 255].iter().enumerate() {
            img.put_pixel(i as u32, 0, Luma([*v]));
        }
        for (i, v) in [50u8, 205, 254].iter().enumerate() {
            img.put_pixel(i as u32, 1, Luma([*v]));
        }
        let img = DynamicImage::ImageLuma8(img);
        let g = grid_from_image(&img, &params(MapMode::Trinary, false));
        // Image row 0 is the top: grid row 1.
        assert_eq!([g.value(0, 1), g.value(1, 1), g.value(2, 1)], [100, -1, 0]);
        assert_eq!(g.value(0, 0), 100); // p = 0.80
        assert_eq!(g.value(1, 0), 0); // p = 0.196
        let s = grid_from_image(&img, &params(MapMode::Scale, false));
        // occ = 127/255 = 0.498: rint(100 · (0.498 − 0.25) / 0.4) = 62.
        assert_eq!(s.value(1, 1), 62);
        assert_eq!([s.value(0, 1), s.value(2, 1)], [100, 0]);
        let r = grid_from_image(&img, &params(MapMode::Raw, false));
        assert_eq!([r.value(0, 0), r.value(2, 0), r.value(0, 1)], [50, -1, 0]);
        let n = grid_from_image(&img, &params(MapMode::Trinary, true));
        assert_eq!([n.value(0, 1), n.value(2, 1)], [0, 100]);
        assert_eq!(g.world_to_cell(1.05, 2.15), Some((0, 1)));
    }
}

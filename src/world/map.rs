//! ROS map_server maps: the YAML description and the image it points at.
//!
//! Semantics follow map_server: `image` is relative to the YAML; a pixel's
//! occupancy probability is `p = (255 − v) / 255` (`p = v / 255` with
//! `negate`); in `trinary` mode `p > occupied_thresh` is occupied (100),
//! `p < free_thresh` free (0), anything else unknown (−1); `scale` keeps the
//! in-between values as 1…99; `raw` takes the pixel value as the occupancy
//! (values over 100 are unknown). A fully transparent pixel is unknown.
//! Image row 0 is the top of the map (max y).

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
    let y: MapYaml = serde_saphyr::from_str(&text)
        .map_err(|e| ConfigError::new(&shown, None, format!("invalid map YAML: {e}")))?;
    if y.origin.len() != 3 {
        return Err(ConfigError::new(
            &shown,
            Some("origin"),
            format!("must be [x, y, yaw], got {} numbers", y.origin.len()),
        )
        .located_yaml(&text, "origin"));
    }
    let dir = rel.parent().unwrap_or(Path::new(""));
    let p = MapParams {
        image: dir.join(&y.image),
        resolution: y.resolution,
        origin: [y.origin[0], y.origin[1], y.origin[2]],
        negate: y.negate.get(),
        occupied_thresh: y.occupied_thresh,
        free_thresh: y.free_thresh,
        mode: y.mode.unwrap_or_default(),
    };
    check_params(&p, &shown).map_err(|e| {
        let key = e.key.clone().unwrap_or_default();
        e.located_yaml(&text, &key)
    })?;
    Ok(p)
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
pub fn decode_image(src: &Source, rel: &Path) -> Result<DynamicImage, ConfigError> {
    let shown = src.display(rel);
    let bytes = src.read(rel, MAX_IMAGE_FILE)?;
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| ConfigError::new(&shown, None, format!("cannot read image: {e}")))?;
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_IMAGE_ALLOC);
    reader.limits(limits);
    if reader.format().is_none() {
        return Err(ConfigError::new(&shown, None, "not a PGM/PPM or PNG image"));
    }
    reader
        .decode()
        .map_err(|e| ConfigError::new(&shown, None, format!("cannot decode image: {e}")))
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

/// Apply map_server's pixel rules to a decoded image.
pub fn grid_from_image(img: &DynamicImage, p: &MapParams) -> OccupancyGrid {
    let la = img.to_luma_alpha8();
    let has_alpha = img.color().has_alpha();
    let (w, h) = (la.width() as usize, la.height() as usize);
    let mut g = OccupancyGrid::filled(w, h, p.resolution, [p.origin[0], p.origin[1]], UNKNOWN);
    for (px, py, pixel) in la.enumerate_pixels() {
        let [v, a] = pixel.0;
        let j = h - 1 - py as usize;
        let value = if p.mode == MapMode::Raw {
            if v > 100 { UNKNOWN } else { v as i8 }
        } else if has_alpha && a == 0 {
            UNKNOWN
        } else {
            let occ = if p.negate {
                v as f64 / 255.0
            } else {
                (255.0 - v as f64) / 255.0
            };
            if occ > p.occupied_thresh {
                100
            } else if occ < p.free_thresh {
                0
            } else if p.mode == MapMode::Scale {
                let s = (occ - p.free_thresh) / (p.occupied_thresh - p.free_thresh);
                (1.0 + 98.0 * s).round().clamp(1.0, 99.0) as i8
            } else {
                UNKNOWN
            }
        };
        g.set(px as usize, j, value);
    }
    g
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
        assert!((1..=99).contains(&s.value(1, 1)), "{}", s.value(1, 1));
        let r = grid_from_image(&img, &params(MapMode::Raw, false));
        assert_eq!([r.value(0, 0), r.value(2, 0), r.value(0, 1)], [50, -1, 0]);
        let n = grid_from_image(&img, &params(MapMode::Trinary, true));
        assert_eq!([n.value(0, 1), n.value(2, 1)], [0, 100]);
        assert_eq!(g.world_to_cell(1.05, 2.15), Some((0, 1)));
    }
}

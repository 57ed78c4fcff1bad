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
//! Images of 16 bits per channel are thresholded at their full depth (a shade
//! of 0.3499 stays below 0.35); PGM/PPM, PNG, BMP and JPEG are read.
//!
//! The YAML is read as map_server reads it: keys it does not know (`map_id`,
//! `frame_id`, `height_min` … written by other tools) are ignored, with a
//! warning at their line; `negate` may be an integer or a YAML boolean, quoted
//! or not (`0`, `"1"`, `true`, `"no"`), as yaml-cpp converts it. An origin yaw
//! below [`MAX_IGNORED_YAW`] is float noise from the tool that saved the map and
//! is treated as 0 with a warning; a real rotation is refused.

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

/// Largest map origin coordinate, m: beyond it poses in the step loop lose the
/// millimetres the detector works with (seen as false alarms at 10⁸ m; fine at 10⁷,
/// which still holds UTM coordinates).
pub const MAX_ORIGIN: f64 = 1e7;
/// Largest origin yaw treated as 0 (with a warning), rad. Tools that save maps leave
/// float noise of 1e-6…1e-8 rad; a deliberate rotation is a degree (0.017 rad) or more.
/// At 1e-3 rad the far corner of a 50 m map moves 5 cm, one cell of a 0.05 m map.
pub const MAX_IGNORED_YAW: f64 = 1e-3;

/// The keys map_server reads; any other key is ignored with a warning.
pub const MAP_YAML_KEYS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

/// A map_server YAML file.
#[derive(Debug, Clone, Deserialize)]
pub struct MapYaml {
    #[serde(default)]
    pub image: Option<PathBuf>,
    pub resolution: f64,
    pub origin: Vec<f64>,
    #[serde(default)]
    pub negate: Negate,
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

/// What `negate` takes, in messages (also how its errors are told apart: the parser
/// does not locate errors raised by a custom visitor).
const NEGATE_EXPECTED: &str = "0, 1, true or false";

/// `negate` as map_server reads it (yaml-cpp `as<int>`, else `as<bool>`): map_server
/// writes `negate: 0`, people write `false`, some tools quote either.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Negate(pub bool);

impl Negate {
    fn get(self) -> bool {
        self.0
    }

    /// yaml-cpp's conversions of a scalar's text.
    fn parse(text: &str) -> Option<bool> {
        if let Ok(i) = text.trim().parse::<i64>() {
            return Some(i != 0);
        }
        match text {
            "y" | "Y" | "yes" | "Yes" | "YES" | "true" | "True" | "TRUE" | "on" | "On" | "ON" => {
                Some(true)
            }
            "n" | "N" | "no" | "No" | "NO" | "false" | "False" | "FALSE" | "off" | "Off"
            | "OFF" => Some(false),
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for Negate {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{Error, Unexpected, Visitor};
        struct V;
        impl Visitor<'_> for V {
            type Value = Negate;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(NEGATE_EXPECTED)
            }
            fn visit_bool<E: Error>(self, v: bool) -> Result<Negate, E> {
                Ok(Negate(v))
            }
            fn visit_i64<E: Error>(self, v: i64) -> Result<Negate, E> {
                Ok(Negate(v != 0))
            }
            fn visit_u64<E: Error>(self, v: u64) -> Result<Negate, E> {
                Ok(Negate(v != 0))
            }
            fn visit_str<E: Error>(self, v: &str) -> Result<Negate, E> {
                Negate::parse(v)
                    .map(Negate)
                    .ok_or_else(|| E::invalid_value(Unexpected::Str(v), &self))
            }
        }
        d.deserialize_any(V)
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
    read_yaml_warn(src, rel).map(|(p, _)| p)
}

/// [`read_yaml`] with its warnings (ignored keys, ignored tiny yaw).
pub fn read_yaml_warn(
    src: &Source,
    rel: &Path,
) -> Result<(MapParams, Vec<ConfigError>), ConfigError> {
    let shown = src.display(rel);
    let text = src.read_text(rel)?;
    parse_map_yaml_warn(&shown, &text, rel.parent().unwrap_or(Path::new("")))
}

/// Parse and check map_server YAML `text` (shown as `shown` in errors); the
/// image path comes back joined to `dir`.
pub fn parse_map_yaml(shown: &Path, text: &str, dir: &Path) -> Result<MapParams, ConfigError> {
    parse_map_yaml_warn(shown, text, dir).map(|(p, _)| p)
}

/// [`parse_map_yaml`] with its warnings, each naming the file, key and line.
pub fn parse_map_yaml_warn(
    shown: &Path,
    text: &str,
    dir: &Path,
) -> Result<(MapParams, Vec<ConfigError>), ConfigError> {
    let y: MapYaml = parse_yaml(text).map_err(|e| yaml_error(shown, text, &e))?;
    let mut warnings: Vec<ConfigError> = unknown_keys(text)
        .into_iter()
        .map(|k| {
            ConfigError::new(
                shown,
                Some(&k),
                "unknown key, ignored (map_server ignores it too)",
            )
            .located_yaml(text, &k)
        })
        .collect();
    let Some(image) = y.image.filter(|i| !i.as_os_str().is_empty()) else {
        return Err(ConfigError::new(
            shown,
            Some("image"),
            "is required: the map image file, relative to this YAML",
        )
        .located_yaml(text, "image"));
    };
    if y.origin.len() != 3 {
        return Err(ConfigError::new(
            shown,
            Some("origin"),
            format!("must be [x, y, yaw], got {} numbers", y.origin.len()),
        )
        .located_yaml(text, "origin"));
    }
    let mut p = MapParams {
        image: dir.join(&image),
        resolution: y.resolution,
        origin: [y.origin[0], y.origin[1], y.origin[2]],
        negate: y.negate.get(),
        occupied_thresh: y.occupied_thresh,
        free_thresh: y.free_thresh,
        mode: y.mode.unwrap_or_default(),
    };
    let locate = |e: ConfigError| {
        let key = e.key.clone().unwrap_or_default();
        e.located_yaml(text, &key)
    };
    if let Some(w) = check_params(&mut p, shown).map_err(locate)? {
        warnings.push(locate(w));
    }
    warnings.sort_by_key(|w| w.line);
    Ok((p, warnings))
}

/// Whether two keys are one edit (or one swap of neighbours) apart.
fn similar(a: &str, b: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    if a.len() == b.len() {
        let diff: Vec<usize> = (0..a.len()).filter(|&i| a[i] != b[i]).collect();
        return match diff[..] {
            [] | [_] => true,
            [i, j] => j == i + 1 && a[i] == b[j] && a[j] == b[i],
            _ => false,
        };
    }
    let (short, long) = if a.len() < b.len() {
        (&a, &b)
    } else {
        (&b, &a)
    };
    long.len() == short.len() + 1
        && (0..long.len()).any(|k| {
            let mut l = long.clone();
            l.remove(k);
            l == *short
        })
}

/// Top-level keys of a YAML mapping that map_server does not read.
fn unknown_keys(text: &str) -> Vec<String> {
    let keys: std::collections::BTreeMap<String, serde::de::IgnoredAny> =
        serde_saphyr::from_str(text).unwrap_or_default();
    keys.into_keys()
        .filter(|k| !MAP_YAML_KEYS.contains(&k.as_str()))
        .collect()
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
    let msg = crate::scenario::plain_message(msg);
    let msg = msg.as_str();
    let mut err = ConfigError::new(shown, None, format!("invalid map YAML: {msg}"));
    if let Some(loc) = e.location() {
        err = err.at(loc.line() as usize, loc.column() as usize);
    }
    if msg.contains(NEGATE_EXPECTED) {
        err.key = Some("negate".into());
        err.line = None;
        err.col = None;
        err = err.located_yaml(text, "negate");
    }
    if let Some(key) = msg.split('`').nth(1)
        && (msg.starts_with("unknown field") || msg.starts_with("missing field"))
    {
        err.key = Some(key.to_string());
        if msg.starts_with("missing field") {
            // The parser reports a missing key at the start of the mapping; point at
            // a misspelling of it instead, if there is one.
            err.line = None;
            err.col = None;
            if let Some(typo) = unknown_keys(text).into_iter().find(|k| similar(k, key)) {
                err.message = format!(
                    "{} (`{typo}` is not a map_server key: a typo?)",
                    err.message
                );
                err = err.located_yaml(text, &typo);
            }
        }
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
    /// Attach the line of a top-level YAML key (plain, or quoted with `"` or `'`).
    fn located_yaml(mut self, text: &str, key: &str) -> Self {
        let forms = [
            format!("{key}:"),
            format!("\"{key}\":"),
            format!("'{key}':"),
        ];
        if let Some(i) = text.lines().position(|l| {
            let t = l.trim_start();
            forms.iter().any(|f| t.starts_with(f.as_str()))
        }) {
            self.line = Some(i + 1);
        }
        self
    }
}

/// Check map parameters; a tiny yaw is set to 0 and comes back as a warning.
fn check_params(p: &mut MapParams, file: &Path) -> Result<Option<ConfigError>, ConfigError> {
    let bad = |key: &str, msg: String| Err(ConfigError::new(file, Some(key), msg));
    let num = crate::scenario::validate::num;
    if !(p.resolution.is_finite() && p.resolution > 0.0) {
        return bad(
            "resolution",
            format!("must be > 0 m per cell, got {}", num(p.resolution)),
        );
    }
    if p.origin.iter().any(|v| !v.is_finite()) {
        return bad("origin", "must be finite numbers".into());
    }
    if p.origin[..2].iter().any(|v| v.abs() > MAX_ORIGIN) {
        return bad(
            "origin",
            format!(
                "[{}, {}] is farther than {} m from 0: the simulation loses precision there; \
                 shift the map's origin (its coordinates are local to the map)",
                num(p.origin[0]),
                num(p.origin[1]),
                num(MAX_ORIGIN)
            ),
        );
    }
    let yaw = p.origin[2];
    if yaw.abs() >= MAX_IGNORED_YAW {
        return bad(
            "origin",
            format!(
                "a rotated map (yaw = {} rad) is not supported; rotate the image instead \
                 (a yaw below {MAX_IGNORED_YAW} rad is ignored)",
                num(yaw)
            ),
        );
    }
    if !(0.0..=1.0).contains(&p.occupied_thresh) {
        return bad(
            "occupied_thresh",
            format!("must be in [0, 1], got {}", num(p.occupied_thresh)),
        );
    }
    if !(0.0..=1.0).contains(&p.free_thresh) || p.free_thresh > p.occupied_thresh {
        return bad(
            "free_thresh",
            format!(
                "must be in [0, occupied_thresh], got {}",
                num(p.free_thresh)
            ),
        );
    }
    if yaw != 0.0 {
        p.origin[2] = 0.0;
        return Ok(Some(ConfigError::new(
            file,
            Some("origin"),
            format!(
                "yaw {} rad is treated as 0 (below {MAX_IGNORED_YAW} rad; rotated maps are not supported)",
                num(yaw)
            ),
        )));
    }
    Ok(None)
}

/// The map parameters a scenario's `[map]` table gives (YAML or inline form).
pub fn map_params(spec: &MapSpec, src: &Source, file: &Path) -> Result<MapParams, ConfigError> {
    map_params_warn(spec, src, file).map(|(p, _)| p)
}

/// [`map_params`] with the warnings of the map YAML or the inline keys.
pub fn map_params_warn(
    spec: &MapSpec,
    src: &Source,
    file: &Path,
) -> Result<(MapParams, Vec<ConfigError>), ConfigError> {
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
            read_yaml_warn(src, y)
        }
        (None, Some(img)) => {
            let Some(resolution) = spec.resolution else {
                return Err(ConfigError::new(
                    file,
                    Some("map.resolution"),
                    "is required with map.image",
                ));
            };
            let mut p = MapParams {
                image: img.clone(),
                resolution,
                origin: spec.origin.unwrap_or([0.0; 3]),
                negate: spec.negate.unwrap_or(false),
                occupied_thresh: spec.occupied_thresh.unwrap_or(0.65),
                free_thresh: spec.free_thresh.unwrap_or(0.25),
                mode: spec.mode.unwrap_or_default(),
            };
            let inline = |mut e: ConfigError| {
                e.file = file.to_path_buf();
                e.key = e.key.map(|k| format!("map.{k}"));
                e
            };
            let warning = check_params(&mut p, file).map_err(inline)?;
            Ok((p, warning.map(inline).into_iter().collect()))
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
            "not a PGM/PPM, PNG, BMP or JPEG image (unrecognised header)",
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

/// A map_server YAML as slipwatch writes it (the slip map, the Nav2 masks): the keys
/// map_server reads, in the order its own map_saver writes them.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MapYamlOut {
    pub image: String,
    pub mode: MapMode,
    pub resolution: f64,
    pub origin: [f64; 3],
    pub negate: u8,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
}

impl MapYamlOut {
    /// The YAML text (serde), after the comment lines `header` (each given without `#`).
    pub fn to_text(&self, header: &[&str]) -> Result<String, String> {
        let body = serde_saphyr::to_string(self).map_err(|e| e.to_string())?;
        let mut text = String::new();
        for line in header {
            text += "# ";
            text += line;
            text += "\n";
        }
        Ok(text + &body)
    }
}

/// An 8-bit grey image as binary PGM (P5), the format map_server's tools write
/// (`GrayImage::save` would write PAM, which map_server does not read).
pub fn encode_pgm(img: &image::GrayImage) -> Result<Vec<u8>, String> {
    use image::codecs::pnm::{PnmEncoder, PnmSubtype, SampleEncoding};
    let mut pgm = Vec::new();
    PnmEncoder::new(&mut pgm)
        .with_subtype(PnmSubtype::Graymap(SampleEncoding::Binary))
        .encode(
            img.as_raw().as_slice(),
            img.width(),
            img.height(),
            image::ExtendedColorType::L8,
        )
        .map_err(|e| e.to_string())?;
    Ok(pgm)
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
    let mean_alpha = has_alpha && p.mode == MapMode::Trinary;
    // (r, g, b, a) of one pixel over the full value `max` → cell value.
    let mut put = |px: u32, py: u32, [r, gr, b, a]: [f64; 4], max: f64| {
        let (sum, n) = if mean_alpha {
            (r + gr + b + a, 4.0)
        } else {
            (r + gr + b, 3.0)
        };
        let j = h - 1 - py as usize;
        g.set(px as usize, j, cell_value(sum / n / max, a == max, p));
    };
    match img {
        DynamicImage::ImageLuma8(l) => {
            for (px, py, v) in l.enumerate_pixels() {
                let v = v.0[0] as f64;
                put(px, py, [v, v, v, 255.0], 255.0);
            }
        }
        _ if img.color().bytes_per_pixel() / img.color().channel_count() > 1 => {
            // 16-bit (and float) channels: threshold at full depth, not cut to 8 bits.
            let rgba = img.to_rgba16();
            for (px, py, v) in rgba.enumerate_pixels() {
                put(px, py, v.0.map(f64::from), 65535.0);
            }
        }
        _ => {
            let rgba = img.to_rgba8();
            for (px, py, v) in rgba.enumerate_pixels() {
                put(px, py, v.0.map(f64::from), 255.0);
            }
        }
    }
    g
}

/// map_server's value of one pixel of brightness `shade` ∈ [0, 1], fully `opaque` or not.
fn cell_value(shade: f64, opaque: bool, p: &MapParams) -> i8 {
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
            if !opaque {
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

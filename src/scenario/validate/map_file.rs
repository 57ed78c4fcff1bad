//! `slipwatch check` on files that are not scenarios: a map_server YAML is
//! read and summarised the way a scenario's map is; an image is named for
//! what it is instead of being parsed as TOML.

use super::{num, print_warnings};
use crate::scenario::{ConfigError, MapMode, Source};
use crate::world::map;
use std::io::Read;
use std::path::{Path, PathBuf};

/// What a file given to `check` is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Kind {
    /// A scenario or a slip-zone file (or something unreadable: the TOML path reports it).
    Toml,
    MapYaml,
    /// An image (`"a PNG image"`), by its first bytes.
    Image(&'static str),
}

/// Tell a map YAML or an image from TOML by extension and first bytes.
pub fn kind(path: &Path) -> Kind {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    if matches!(ext.as_deref(), Some("yaml" | "yml")) {
        return Kind::MapYaml;
    }
    if ext.as_deref() == Some("toml") {
        return Kind::Toml;
    }
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    let head = &head[..n];
    let image = if head.starts_with(b"\x89PNG") {
        Some("a PNG image")
    } else if head.starts_with(b"\xff\xd8\xff") {
        Some("a JPEG image")
    } else if head.starts_with(b"BM") && n >= 14 {
        Some("a BMP image")
    } else if n >= 3
        && head[0] == b'P'
        && (b'1'..=b'7').contains(&head[1])
        && head[2].is_ascii_whitespace()
    {
        Some("a PNM (PGM/PPM) image")
    } else {
        None
    };
    if let Some(what) = image {
        return Kind::Image(what);
    }
    // No telling extension: a text that is not TOML but a YAML mapping with map keys.
    let text = std::fs::read_to_string(path).unwrap_or_default();
    if text.len() as u64 <= crate::scenario::MAX_TEXT_BYTES
        && text.parse::<toml::Table>().is_err()
        && map::parse_map_yaml(path, &text, Path::new("")).is_ok()
    {
        return Kind::MapYaml;
    }
    Kind::Toml
}

/// `slipwatch check map.yaml`: read the YAML and its image by map_server's rules
/// and summarise the grid; warnings go to stderr.
pub fn check_map_yaml(path: &Path) -> Result<String, Vec<ConfigError>> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let src = Source::Dir(dir);
    let rel = Path::new(path.file_name().unwrap_or_default());
    let (p, warnings) = map::read_yaml_warn(&src, rel).map_err(|e| vec![e])?;
    let img = map::decode_image(&src, &p.image).map_err(|mut e| {
        e.message = format!(
            "{} (the image named by key `image` of {})",
            e.message,
            path.display()
        );
        vec![e]
    })?;
    print_warnings(&warnings);
    let g = map::grid_from_image(&img, &p);
    let (free, occupied, unknown) = g.counts();
    let cells = g.values.len().max(1) as f64;
    let pct = |n: usize| 100.0 * n as f64 / cells;
    let c = img.color();
    let mode = match p.mode {
        MapMode::Trinary => "trinary",
        MapMode::Scale => "scale",
        MapMode::Raw => "raw",
    };
    Ok(format!(
        "{}: ok, map_server map\n  image   {} ({} × {} px, {} channel{} of {} bits)\n  \
         map     {} × {} cells of {} m ({:.2} × {:.2} m), origin ({}, {})\n  \
         rules   mode {mode}, negate {}, occupied_thresh {}, free_thresh {}\n          \
         free {:.1} %, occupied {:.1} %, unknown {:.1} %{}",
        path.display(),
        src.display(&p.image).display(),
        img.width(),
        img.height(),
        c.channel_count(),
        if c.channel_count() == 1 { "" } else { "s" },
        c.bits_per_pixel() / c.channel_count() as u16,
        g.width,
        g.height,
        num(g.resolution),
        g.width_m(),
        g.height_m(),
        num(g.origin[0]),
        num(g.origin[1]),
        p.negate,
        num(p.occupied_thresh),
        num(p.free_thresh),
        pct(free),
        pct(occupied),
        pct(unknown),
        if warnings.is_empty() {
            String::new()
        } else {
            format!(
                "\n          {} warning{} (above)",
                warnings.len(),
                if warnings.len() == 1 { "" } else { "s" }
            )
        }
    ))
}

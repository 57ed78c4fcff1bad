//! Occupancy maps against ROS map_server semantics.
//!
//! The expected cell values are computed here independently of the library:
//! a small P5 parser plus the map_server rule written out again, with the
//! thresholds copied by hand from each YAML. The four real Nav2 maps are used
//! when present (`../shared/maps/nav2` beside the repo, as on CI, or
//! `$SLIPWATCH_SHARED/maps/nav2`); those tests print a line and skip otherwise.
//! Image-limit and pixel-rule tests run everywhere.

use crate::common::{nav2_maps, root};
use image::{DynamicImage, ImageEncoder, Rgba, RgbaImage};
use slipwatch::scenario::{MapMode, Source};
use slipwatch::world::map::{self, MapParams};
use std::path::{Path, PathBuf};

macro_rules! need_nav2 {
    () => {
        match nav2_maps() {
            Some(d) => d,
            None => {
                slipwatch::shared_data::report_skip(module_path!());
                return;
            }
        }
    };
}

/// A binary PGM (P5, maxval ≤ 255): (width, height, pixels top row first).
fn parse_p5(bytes: &[u8]) -> (usize, usize, Vec<u8>) {
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        if bytes[i] == b'#' {
            while bytes[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        let s = i;
        while !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8(bytes[s..i].to_vec()).unwrap());
    }
    i += 1; // the single whitespace byte after maxval
    assert_eq!(fields[0], "P5");
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    assert_eq!(fields[3], "255");
    (w, h, bytes[i..i + w * h].to_vec())
}

/// map_server (nav2 map_io) for an opaque grey pixel `v`, negate = 0.
fn rule(v: u8, mode: &str, occupied: f64, free: f64) -> i8 {
    let shade = v as f64 / 255.0;
    let occ = 1.0 - shade;
    match mode {
        "trinary" if occ > occupied => 100,
        "trinary" if occ < free => 0,
        "trinary" => -1,
        "scale" if occ > occupied => 100,
        "scale" if occ < free => 0,
        "scale" => ((occ - free) / (occupied - free) * 100.0).round_ties_even() as i8,
        _ => unreachable!(),
    }
}

struct Expect {
    name: &'static str,
    size: (usize, usize),
    resolution: f64,
    origin: [f64; 2],
    mode: &'static str,
    occupied: f64,
    free: f64,
    /// (image column, image row, expected cell value) looked at by hand.
    pixels: &'static [(usize, usize, i8)],
}

const NAV2: &[Expect] = &[
    Expect {
        name: "depot",
        size: (604, 307),
        resolution: 0.05,
        origin: [0.0, 0.0],
        mode: "trinary",
        occupied: 0.65,
        free: 0.25,
        // 205 is free here: occ = 50/255 = 0.196 < free_thresh 0.25.
        pixels: &[
            (157, 0, 100),
            (226, 0, 0),
            (302, 153, 0),
            (602, 153, 100),
            (0, 0, 0),
        ],
    },
    Expect {
        name: "depot_speed",
        size: (604, 307),
        resolution: 0.05,
        origin: [0.0, 0.0],
        mode: "scale",
        occupied: 1.0,
        free: 0.0,
        // scale with thresholds 1/0: rint(100 · occ). 254 → 0, 205 → 20,
        // 191 → 25, 127 → 50, 0 → 100 (occ = 1 is not > 1, so rint(100)).
        pixels: &[
            (226, 0, 0),
            (0, 0, 20),
            (315, 38, 25),
            (287, 166, 50),
            (157, 0, 100),
        ],
    },
    Expect {
        name: "tb3_sandbox",
        size: (384, 384),
        resolution: 0.05,
        origin: [-10.0, -10.0],
        mode: "trinary",
        occupied: 0.65,
        free: 0.196,
        // 205 is unknown: occ = 0.19608 > free_thresh 0.196.
        pixels: &[
            (0, 0, -1),
            (178, 132, 100),
            (180, 133, 0),
            (192, 192, 0),
            (150, 150, -1),
        ],
    },
    Expect {
        name: "warehouse",
        size: (1006, 1674),
        resolution: 0.03,
        origin: [-15.1, -25.0],
        mode: "trinary",
        occupied: 0.65,
        free: 0.1,
        pixels: &[
            (0, 0, -1),
            (9, 0, 100),
            (10, 0, 0),
            (293, 3, 0),
            (100, 1300, 0),
            (4, 837, 100),
        ],
    },
];

#[test]
fn nav2_maps_match_map_server_rules() {
    let dir = need_nav2!();
    let src = Source::Dir(dir.clone());
    for e in NAV2 {
        let yaml = format!("{}.yaml", e.name);
        let p = map::read_yaml(&src, Path::new(&yaml)).unwrap_or_else(|err| panic!("{err}"));
        assert_eq!(p.resolution, e.resolution, "{}", e.name);
        assert_eq!([p.origin[0], p.origin[1]], e.origin, "{}", e.name);
        let grid = map::load_grid(&src, &p).unwrap_or_else(|err| panic!("{err}"));
        assert_eq!((grid.width, grid.height), e.size, "{}", e.name);
        assert_eq!(grid.origin, e.origin);

        // Independent expectation, cell by cell (image row 0 is the top).
        let (w, h, px) = parse_p5(&std::fs::read(dir.join(format!("{}.pgm", e.name))).unwrap());
        assert_eq!((w, h), e.size);
        let mut expected = vec![0i8; w * h];
        for r in 0..h {
            for c in 0..w {
                expected[(h - 1 - r) * w + c] = rule(px[r * w + c], e.mode, e.occupied, e.free);
            }
        }
        let mismatches = (0..w * h)
            .filter(|&k| grid.values[k] != expected[k])
            .count();
        assert_eq!(mismatches, 0, "{}: {mismatches} cells differ", e.name);
        let count = |f: &dyn Fn(i8) -> bool| expected.iter().filter(|v| f(**v)).count();
        let want = (
            count(&|v| (0..100).contains(&v)),
            count(&|v| v == 100),
            count(&|v| v < 0),
        );
        assert_eq!(grid.counts(), want, "{}", e.name);
        println!("{}: free/occupied/unknown = {:?}", e.name, want);

        // Pixels looked at by hand, through world coordinates of their centres.
        for &(c, r, v) in e.pixels {
            let x = e.origin[0] + (c as f64 + 0.5) * e.resolution;
            let y = e.origin[1] + ((h - 1 - r) as f64 + 0.5) * e.resolution;
            let (i, j) = grid.world_to_cell(x, y).unwrap();
            assert_eq!((i, j), (c, h - 1 - r));
            assert_eq!(grid.value(i, j), v, "{} pixel ({c}, {r})", e.name);
        }
    }
}

#[test]
fn nav2_counts_by_hand() {
    // Histograms of the PGMs (254 free, 205 grey, 0 black, 255 white; depot_speed
    // adds 191 and 127), counted once with an independent script.
    let dir = need_nav2!();
    let src = Source::Dir(dir);
    let counts = |name: &str| {
        let p = map::read_yaml(&src, Path::new(&format!("{name}.yaml"))).unwrap();
        map::load_grid(&src, &p).unwrap().counts()
    };
    // depot: 170587 × 254 and 8894 × 205 free, 5947 × 0 occupied.
    assert_eq!(counts("depot"), (170587 + 8894, 5947, 0));
    // tb3_sandbox: 7903 × 254 free, 870 × 0 occupied, 138683 × 205 unknown.
    assert_eq!(counts("tb3_sandbox"), (7903, 870, 138683));
    // warehouse: 1318485 × 254 + 103807 × 255 free, 30951 × 0, 230801 × 205 unknown.
    assert_eq!(counts("warehouse"), (1318485 + 103807, 30951, 230801));
    // depot_speed (scale): everything but the 3735 black pixels is a value < 100.
    assert_eq!(counts("depot_speed"), (185428 - 3735, 3735, 0));
}

#[test]
fn repo_warehouse_map_matches_independent_parse() {
    let src = Source::Dir(root().join("maps"));
    let p = map::read_yaml(&src, Path::new("shelves.yaml")).unwrap();
    let grid = map::load_grid(&src, &p).unwrap();
    let (w, h, px) = parse_p5(&std::fs::read(root().join("maps/shelves.pgm")).unwrap());
    assert_eq!((grid.width, grid.height), (w, h));
    for r in 0..h {
        for c in 0..w {
            assert_eq!(
                grid.value(c, h - 1 - r),
                rule(px[r * w + c], "trinary", 0.65, 0.25),
                "pixel ({c}, {r})"
            );
        }
    }
}

fn params(mode: MapMode) -> MapParams {
    MapParams {
        image: PathBuf::new(),
        resolution: 1.0,
        origin: [0.0, 0.0, 0.0],
        negate: false,
        occupied_thresh: 0.65,
        free_thresh: 0.25,
        mode,
    }
}

fn png(img: &RgbaImage) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            img,
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgba8,
        )
        .unwrap();
    out
}

#[test]
fn colour_and_alpha_follow_map_server() {
    // map_server averages R, G, B (not luminance); trinary averages alpha in too;
    // scale makes any non-opaque pixel unknown.
    let mut img = RgbaImage::new(4, 1);
    img.put_pixel(0, 0, Rgba([0, 255, 0, 255])); // trinary: mean(0,255,0,255) → occ 0.5 → unknown
    img.put_pixel(1, 0, Rgba([254, 254, 254, 0])); // trinary: mean(254,254,254,0) → occ 0.253 → unknown
    img.put_pixel(2, 0, Rgba([254, 254, 254, 128])); // trinary: occ 0.128 → free; scale: unknown
    img.put_pixel(3, 0, Rgba([255, 255, 255, 255]));
    let bytes = png(&img);
    let decoded = map::decode_image_bytes(Path::new("mem.png"), &bytes).unwrap();
    let t = map::grid_from_image(&decoded, &params(MapMode::Trinary));
    assert_eq!(
        [t.value(0, 0), t.value(1, 0), t.value(2, 0), t.value(3, 0)],
        [-1, -1, 0, 0]
    );
    let s = map::grid_from_image(&decoded, &params(MapMode::Scale));
    assert_eq!(
        [s.value(0, 0), s.value(1, 0), s.value(2, 0), s.value(3, 0)],
        [100, -1, -1, 0]
    );
    // Without alpha, green (0,255,0) has mean 85: occ 0.667 → occupied (its
    // luminance, 182, would have made it unknown).
    let green = DynamicImage::ImageRgb8(image::RgbImage::from_pixel(1, 1, image::Rgb([0, 255, 0])));
    assert_eq!(
        map::grid_from_image(&green, &params(MapMode::Trinary)).value(0, 0),
        100
    );
    // Grey (77,77,77): occ 0.698 → occupied in both; raw takes round(255·shade) if ≤ 100.
    let grey = DynamicImage::ImageRgba8(RgbaImage::from_pixel(1, 1, Rgba([77, 77, 77, 255])));
    assert_eq!(
        map::grid_from_image(&grey, &params(MapMode::Raw)).value(0, 0),
        77
    );
    let light = DynamicImage::ImageRgba8(RgbaImage::from_pixel(1, 1, Rgba([101, 101, 101, 255])));
    assert_eq!(
        map::grid_from_image(&light, &params(MapMode::Raw)).value(0, 0),
        -1
    );
}

/// A PNG whose IHDR claims `w × h`, with a token IDAT (the header is what counts).
fn png_header(w: u32, h: u32) -> Vec<u8> {
    fn crc32(data: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    for (kind, data) in [
        (&b"IHDR"[..], &ihdr[..]),
        (b"IDAT", &[0x78, 0x9c, 0x03, 0x00]),
        (b"IEND", &[]),
    ] {
        let mut chunk = kind.to_vec();
        chunk.extend_from_slice(data);
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        out.extend_from_slice(&chunk);
        out.extend_from_slice(&crc32(&chunk).to_be_bytes());
    }
    out
}

#[test]
fn images_over_the_limits_are_refused_clearly() {
    let pgm = b"P5\n100000 100000\n255\n\xfe\xfe\xfe".to_vec();
    let e = map::decode_image_bytes(Path::new("huge.pgm"), &pgm).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("huge.pgm: "), "{msg}");
    assert!(
        msg.contains("100000 × 100000") && msg.contains("over the limit"),
        "{msg}"
    );

    let e =
        map::decode_image_bytes(Path::new("huge.png"), &png_header(100_000, 100_000)).unwrap_err();
    assert!(e.to_string().contains("over the limit"), "{e}");

    // Within the side limit but over the memory limit: 16000² RGB = 768 MB.
    let ppm = b"P6\n16000 16000\n255\n\x00\x00\x00".to_vec();
    let e = map::decode_image_bytes(Path::new("big.ppm"), &ppm).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with("big.ppm: cannot decode image"), "{msg}");
    assert!(msg.to_lowercase().contains("limit"), "{msg}");

    // The same through a file on disk and the public loader.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("huge.pgm"), &pgm).unwrap();
    let src = Source::Dir(dir.path().to_path_buf());
    let e = map::decode_image(&src, Path::new("huge.pgm")).unwrap_err();
    assert!(
        e.file.ends_with("huge.pgm") && e.message.contains("over the limit"),
        "{e}"
    );

    let e = map::decode_image_bytes(Path::new("empty.pgm"), b"P5\n0 4\n255\n").unwrap_err();
    assert!(e.to_string().contains("empty.pgm"), "{e}");
}

/// Issue 12 item 11: a 16-bit image is thresholded at its full depth. Shades 0.3499 and
/// 0.3501 straddle occupied_thresh 0.65 (occ = 0.6501 / 0.6499); cut to 8 bits both
/// become 89/255 and read occupied (66.7 % instead of 33.3 %).
#[test]
fn sixteen_bit_images_keep_their_depth() {
    let shades = [0.3499f64, 0.3501, 1.0];
    let mut img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(3, 1);
    for (i, s) in shades.iter().enumerate() {
        img.put_pixel(i as u32, 0, image::Luma([(s * 65535.0).round() as u16]));
    }
    let mut bytes = std::io::Cursor::new(Vec::new());
    DynamicImage::ImageLuma16(img.clone())
        .write_to(&mut bytes, image::ImageFormat::Png)
        .unwrap();
    let bytes = bytes.into_inner();
    let decoded = map::decode_image_bytes(Path::new("deep.png"), &bytes).unwrap();
    assert_eq!(decoded.color(), image::ColorType::L16);
    let g = map::grid_from_image(&decoded, &params(MapMode::Trinary));
    assert_eq!([g.value(0, 0), g.value(1, 0), g.value(2, 0)], [100, -1, 0]);
    let (_, occupied, _) = g.counts();
    assert_eq!(occupied, 1, "one of three cells occupied (33.3 %)");
    // The same with an alpha channel and colour (RGBA16), and in scale mode.
    let rgba = DynamicImage::ImageLuma16(img).to_rgba16();
    let g = map::grid_from_image(&DynamicImage::ImageRgba16(rgba), &params(MapMode::Scale));
    assert_eq!(g.value(0, 0), 100);
    assert_eq!(g.value(1, 0), rule_scale(0.6499_f64.min(1.0 - 0.3501)));
}

/// map_server scale rule for an opaque pixel of occupancy `occ` (defaults 0.65 / 0.25).
fn rule_scale(occ: f64) -> i8 {
    ((occ - 0.25) / (0.65 - 0.25) * 100.0).round_ties_even() as i8
}

/// Item 11: BMP and JPEG maps are read (map_server reads them through GraphicsMagick).
#[test]
fn bmp_and_jpeg_maps_load() {
    let pgm = std::fs::read(root().join("maps/shelves.pgm")).unwrap();
    let reference = map::decode_image_bytes(Path::new("shelves.pgm"), &pgm).unwrap();
    let p = params(MapMode::Trinary);
    let want = map::grid_from_image(&reference, &p);
    let dir = tempfile::tempdir().unwrap();
    for (name, format) in [
        ("shelves.bmp", image::ImageFormat::Bmp),
        ("shelves.jpg", image::ImageFormat::Jpeg),
    ] {
        reference
            .to_rgb8()
            .save_with_format(dir.path().join(name), format)
            .unwrap();
        let yaml = format!(
            "image: {name}\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.25\n"
        );
        let yaml_name = format!("{name}.yaml");
        std::fs::write(dir.path().join(&yaml_name), yaml).unwrap();
        let src = Source::Dir(dir.path().to_path_buf());
        let mp = map::read_yaml(&src, Path::new(&yaml_name)).unwrap();
        let g = map::load_grid(&src, &mp).unwrap();
        assert_eq!((g.width, g.height), (want.width, want.height), "{name}");
        let same = g
            .values
            .iter()
            .zip(&want.values)
            .filter(|(a, b)| a == b)
            .count();
        let frac = same as f64 / want.values.len() as f64;
        // BMP is lossless; JPEG blurs edges of a black-and-white map by a pixel at most.
        let need = if format == image::ImageFormat::Bmp {
            1.0
        } else {
            0.98
        };
        assert!(frac >= need, "{name}: {:.4} of cells as in the PGM", frac);
    }
}

/// Item 10: `negate` as yaml-cpp converts it: integers and YAML booleans, quoted or not.
#[test]
fn negate_spellings_follow_map_server() {
    for (value, negated) in [
        ("0", false),
        ("1", true),
        ("\"0\"", false),
        ("\"1\"", true),
        ("true", true),
        ("false", false),
        ("\"true\"", true),
        ("'false'", false),
        ("yes", true),
        ("\"no\"", false),
        ("On", true),
        ("OFF", false),
        ("2", true),
    ] {
        let text = format!("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: {value}\n");
        let p = map::parse_map_yaml(Path::new("m.yaml"), &text, Path::new(""))
            .unwrap_or_else(|e| panic!("negate: {value}: {e}"));
        assert_eq!(p.negate, negated, "negate: {value}");
    }
    for value in ["maybe", "0.5", "\"\"", "[1]"] {
        let text = format!("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: {value}\n");
        let e = map::parse_map_yaml(Path::new("m.yaml"), &text, Path::new("")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("m.yaml:4: key `negate`"),
            "negate: {value}: {msg}"
        );
        assert!(!msg.contains("enum") && !msg.contains("Option<"), "{msg}");
    }
}

/// Item 11: mask zones follow the mask YAML's mode, thresholds and negate, with
/// map_server's channel mean and alpha; unknown mask cells leave the floor nominal.
#[test]
fn mask_zones_follow_map_server_rules() {
    use slipwatch::scenario::LoadedScenario;
    use slipwatch::world::World;
    let dir = tempfile::tempdir().unwrap();
    // The floor: an 8 × 8 m free map.
    let floor = RgbaImage::from_pixel(8, 8, Rgba([255, 255, 255, 255]));
    std::fs::write(dir.path().join("floor.png"), png(&floor)).unwrap();
    // The mask, 1 m cells; image row 0 is the top (y ∈ [1, 2]), row 1 is y ∈ [0, 1].
    let mut mask = RgbaImage::new(4, 2);
    mask.put_pixel(0, 1, Rgba([0, 0, 0, 255])); // black
    mask.put_pixel(1, 1, Rgba([255, 255, 255, 255])); // white
    mask.put_pixel(2, 1, Rgba([255, 0, 0, 255])); // red: channel mean 85 (luma 76)
    mask.put_pixel(3, 1, Rgba([128, 128, 128, 255])); // grey
    mask.put_pixel(0, 0, Rgba([255, 255, 255, 0])); // transparent white
    mask.put_pixel(1, 0, Rgba([0, 0, 0, 128])); // half-transparent black
    mask.put_pixel(2, 0, Rgba([0, 0, 0, 255]));
    mask.put_pixel(3, 0, Rgba([0, 0, 0, 255]));
    std::fs::write(dir.path().join("mask.png"), png(&mask)).unwrap();
    let (black, white, nominal) = (0.1, 0.7, 0.8);
    let mu = |yaml: &str| -> [f64; 6] {
        std::fs::write(dir.path().join("mask.yaml"), yaml).unwrap();
        let text = format!(
            "name = \"m\"\n[map]\nimage = \"floor.png\"\nresolution = 1.0\n\
             [task]\nstart = [6.5, 6.5, 0.0]\ngoal = [6.5, 4.5]\n\
             [floor]\nfriction = {nominal}\n[[floor.zone]]\nshape = \"mask\"\nyaml = \"mask.yaml\"\n\
             friction_black = {black}\nfriction_white = {white}\n"
        );
        let ls = LoadedScenario::from_text(
            dir.path().join("m.toml"),
            Source::Dir(dir.path().to_path_buf()),
            text,
        )
        .unwrap();
        let w = World::build(&ls).unwrap();
        let at = |x: f64, y: f64| w.friction.mu(x, y, 0.0);
        [
            at(0.5, 0.5),
            at(1.5, 0.5),
            at(2.5, 0.5),
            at(3.5, 0.5),
            at(0.5, 1.5),
            at(1.5, 1.5),
        ]
    };
    let lerp = |v: f64| white + (black - white) * v / 100.0;
    let close = |a: [f64; 6], b: [f64; 6]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6);
    let base = "resolution: 1.0\norigin: [0.0, 0.0, 0.0]\nimage: mask.png\n";
    // trinary (default thresholds 0.65 / 0.25) averages alpha in as a fourth channel:
    // red (255,0,0,255) → occ 0.5 and grey → occ 0.37: unknown; transparent white →
    // occ 0.25: unknown; (0,0,0,128) → occ 0.87: occupied.
    let t = mu(&format!("{base}mode: trinary\n"));
    assert!(
        close(t, [black, white, nominal, nominal, nominal, black]),
        "{t:?}"
    );
    // scale with thresholds 1 / 0: linear in occupancy (red by its channel mean 85, not
    // its luma 76); non-opaque pixels unknown.
    let s = mu(&format!(
        "{base}mode: scale\noccupied_thresh: 1.0\nfree_thresh: 0.0\n"
    ));
    let red = lerp((100.0f64 * (1.0 - 85.0 / 255.0)).round());
    let grey = lerp((100.0f64 * (1.0 - 128.0 / 255.0)).round());
    assert!(
        close(s, [black, white, red, grey, nominal, nominal]),
        "{s:?}"
    );
    // negate swaps black and white.
    let n = mu(&format!(
        "{base}mode: scale\noccupied_thresh: 1.0\nfree_thresh: 0.0\nnegate: 1\n"
    ));
    assert_eq!(
        [n[0], n[1]],
        [white, black].map(|v: f64| v as f32 as f64),
        "{n:?}"
    );
}

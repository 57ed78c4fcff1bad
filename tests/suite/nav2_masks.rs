//! Learned zones as Nav2 costmap-filter masks: a run that learns a zone writes
//! `learned_keepout.*` and `learned_speed.*`; the masks load under map_server's rules
//! (through slipwatch's loader and through the small reference reader below), re-import
//! as `mask` zones to exactly the learned zones' cells, and steer the planner when listed
//! in `[planner] avoid`. Bad masks are refused with errors naming file and key.

use crate::common::{root, slipwatch_in};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const NOMINAL: f64 = 0.8;

fn office_yaml() -> PathBuf {
    root().join("maps/office.yaml")
}

/// The office hall with a sheet of ice on the direct route (as tests/suite/learn.rs); `extra`
/// is appended (e.g. a `[planner]` table).
fn scenario(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let text = format!(
        "name = \"{name}\"\nseed = 3\nduration = 60.0\n\n[map]\nyaml = {:?}\n\n[task]\n\
         start = [1.0, 1.0, 0.0]\ngoal = [14.5, 4.0]\n\n[floor]\nfriction = {NOMINAL}\n\n\
         [[floor.zone]]\nname = \"ice\"\nshape = \"rect\"\nmin = [6.0, 0.5]\nmax = [8.0, 3.5]\n\
         friction = 0.0\n\n[detector]\nkind = \"cusum\"\n{extra}",
        office_yaml()
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// Run the ice scenario once: the folder with its learned zones and masks.
fn learning_run(dir: &Path) -> PathBuf {
    let sc = scenario(dir, "ice", "");
    let out = dir.join("out");
    let o = slipwatch_in(
        dir,
        &[
            "run",
            sc.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--frames",
            "none",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "learned_zones.toml",
        "learned_keepout.yaml",
        "learned_keepout.pgm",
        "learned_speed.yaml",
        "learned_speed.pgm",
    ] {
        assert!(out.join(f).is_file(), "a run that learns a zone writes {f}");
    }
    out
}

/// A map_server map as read by the reference reader.
#[derive(Debug, PartialEq)]
struct RefMap {
    width: usize,
    height: usize,
    resolution: f64,
    /// World position of the lower-left corner of the lower-left pixel.
    origin: [f64; 2],
    /// Row-major, row 0 at the bottom (min y).
    values: Vec<i8>,
}

#[derive(serde::Deserialize)]
struct RefYaml {
    image: String,
    resolution: f64,
    origin: Vec<f64>,
    #[serde(default)]
    negate: i64,
    occupied_thresh: f64,
    free_thresh: f64,
    #[serde(default = "trinary")]
    mode: String,
}

fn trinary() -> String {
    "trinary".into()
}

/// A reference reader following map_server's documented rules, written for this test
/// alone (8-bit grey images, which is what slipwatch writes): `image` relative to the
/// YAML; a pixel's shade s = value / 255 and occupancy p = 1 − s (p = s with `negate`);
/// `trinary`: p > occupied_thresh → 100, p < free_thresh → 0, else −1; `scale`: the same,
/// between the thresholds rint(100 · (p − free) / (occupied − free)); `raw`: the pixel
/// value itself when ≤ 100, else −1. `origin` is the pose of the lower-left pixel, so
/// image row 0 is the top row of the map.
fn reference_read(yaml: &Path) -> RefMap {
    let y: RefYaml = serde_saphyr::from_str(&std::fs::read_to_string(yaml).unwrap()).unwrap();
    let img = image::open(yaml.parent().unwrap().join(&y.image))
        .unwrap()
        .to_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut values = vec![0i8; w * h];
    for (px, py, pixel) in img.enumerate_pixels() {
        let raw = pixel.0[0];
        let s = f64::from(raw) / 255.0;
        let p = if y.negate != 0 { s } else { 1.0 - s };
        let v = match y.mode.as_str() {
            "trinary" | "scale" if p > y.occupied_thresh => 100,
            "trinary" | "scale" if p < y.free_thresh => 0,
            "trinary" => -1,
            "scale" => {
                (100.0 * (p - y.free_thresh) / (y.occupied_thresh - y.free_thresh)).round() as i8
            }
            "raw" if raw <= 100 => raw as i8,
            "raw" => -1,
            m => panic!("unknown mode {m}"),
        };
        values[(h - 1 - py as usize) * w + px as usize] = v;
    }
    RefMap {
        width: w,
        height: h,
        resolution: y.resolution,
        origin: [y.origin[0], y.origin[1]],
        values,
    }
}

/// The map slipwatch's own loader reads from `yaml`.
fn our_read(yaml: &Path) -> slipwatch::world::OccupancyGrid {
    let src = slipwatch::scenario::Source::Dir(yaml.parent().unwrap().to_path_buf());
    let rel = Path::new(yaml.file_name().unwrap());
    let p = slipwatch::world::map::read_yaml(&src, rel).unwrap();
    slipwatch::world::map::load_grid(&src, &p).unwrap()
}

/// The scenario map's grid.
fn office_grid() -> slipwatch::world::OccupancyGrid {
    our_read(&office_yaml())
}

/// The learned rectangles of `learned_zones.toml` (min, max, μ), read straight from its
/// TOML.
fn learned_rects(out: &Path) -> Vec<([f64; 2], [f64; 2], f64)> {
    let text = std::fs::read_to_string(out.join("learned_zones.toml")).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    let pt = |z: &toml::Value| -> [f64; 2] {
        let c = z.as_array().unwrap();
        [c[0].as_float().unwrap(), c[1].as_float().unwrap()]
    };
    v["zone"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| {
            assert_eq!(z["shape"].as_str(), Some("rect"));
            (
                pt(&z["min"]),
                pt(&z["max"]),
                z["friction"].as_float().unwrap(),
            )
        })
        .collect()
}

/// The cells (i, j) of the map whose centres lie inside a learned rectangle, with the
/// lowest μ (the slip map's cells are aligned with the map's, so no centre lies on an edge).
fn learned_cells(
    grid: &slipwatch::world::OccupancyGrid,
    rects: &[([f64; 2], [f64; 2], f64)],
) -> std::collections::BTreeMap<(usize, usize), f64> {
    let mut cells = std::collections::BTreeMap::new();
    for j in 0..grid.height {
        for i in 0..grid.width {
            let x = grid.origin[0] + (i as f64 + 0.5) * grid.resolution;
            let y = grid.origin[1] + (j as f64 + 0.5) * grid.resolution;
            for (lo, hi, mu) in rects {
                if x > lo[0] && x < hi[0] && y > lo[1] && y < hi[1] {
                    let e = cells.entry((i, j)).or_insert(*mu);
                    *e = e.min(*mu);
                }
            }
        }
    }
    cells
}

/// The cells of a mask zone (finite μ) in `zones.toml`, with their μ.
fn mask_zone_cells(zones: &Path) -> std::collections::BTreeMap<(usize, usize), f64> {
    let loaded = slipwatch::world::load_zone_file(zones).unwrap();
    assert_eq!(loaded.len(), 1);
    let slipwatch::world::ZoneGeometry::Mask { grid } = &loaded[0].1.geometry else {
        panic!("a mask zone");
    };
    let map = office_grid();
    assert_eq!(
        (grid.width, grid.height, grid.resolution, grid.origin),
        (map.width, map.height, map.resolution, map.origin),
        "the mask is aligned with the scenario's map"
    );
    let mut cells = std::collections::BTreeMap::new();
    for (k, mu) in grid.mu.iter().enumerate() {
        if mu.is_finite() {
            cells.insert((k % grid.width, k / grid.width), f64::from(*mu));
        }
    }
    cells
}

#[test]
fn exported_masks_load_under_map_server_rules_and_reimport_to_the_learned_cells() {
    let dir = tempfile::tempdir().unwrap();
    let out = learning_run(dir.path());
    let map = office_grid();
    let rects = learned_rects(&out);
    let expected = learned_cells(&map, &rects);
    assert!(
        expected.len() > 20,
        "the learned zones cover cells: {rects:?}"
    );
    let keys: BTreeSet<(usize, usize)> = expected.keys().copied().collect();

    // Both masks load the same under the reference reader and slipwatch's loader, with
    // the map's size, resolution and origin.
    for name in ["learned_keepout.yaml", "learned_speed.yaml"] {
        let r = reference_read(&out.join(name));
        let ours = our_read(&out.join(name));
        assert_eq!(
            (r.width, r.height, r.resolution, r.origin),
            (map.width, map.height, map.resolution, map.origin),
            "{name} is aligned with the scenario map"
        );
        assert_eq!(
            r.values, ours.values,
            "{name}: reference reader and loader agree"
        );
    }
    // Keepout: exactly the learned cells are occupied (100), every other cell free (0).
    let keepout = reference_read(&out.join("learned_keepout.yaml"));
    for j in 0..map.height {
        for i in 0..map.width {
            let v = keepout.values[j * map.width + i];
            let want = if keys.contains(&(i, j)) { 100 } else { 0 };
            assert_eq!(v, want, "keepout cell ({i}, {j})");
        }
    }
    // Speed: the learned cells carry value 100 − limit% (filter-info base 100, multiplier
    // −1), limit = 100 · sqrt(μ / μ_nominal) kept in 1…99; others 0 (no limit).
    let speed = reference_read(&out.join("learned_speed.yaml"));
    for j in 0..map.height {
        for i in 0..map.width {
            let v = speed.values[j * map.width + i];
            match expected.get(&(i, j)) {
                Some(mu) => {
                    let limit = (100.0 * (mu / NOMINAL).sqrt()).round().clamp(1.0, 99.0);
                    assert_eq!(f64::from(v), 100.0 - limit, "speed cell ({i}, {j}), μ {mu}");
                }
                None => assert_eq!(v, 0, "speed cell ({i}, {j})"),
            }
        }
    }

    // Re-imported as mask zones: the keepout mask as floor of the learned μ, the speed mask
    // through the inverse of the speed rule, and through a threshold.
    let mu = rects[0].2;
    let zones = dir.path().join("zones.toml");
    let import = |body: String| {
        std::fs::write(&zones, format!("[[zone]]\nshape = \"mask\"\n{body}")).unwrap();
        mask_zone_cells(&zones)
    };
    let keep = out.join("learned_keepout.yaml");
    let back = import(format!(
        "yaml = {keep:?}\nfilter = \"keepout\"\nfriction = {mu}\n"
    ));
    assert_eq!(back.keys().copied().collect::<BTreeSet<_>>(), keys);
    assert!(back.values().all(|m| (m - mu).abs() < 1e-6));
    let sp = out.join("learned_speed.yaml");
    let back = import(format!(
        "yaml = {sp:?}\nfilter = \"speed\"\nfriction_full = {NOMINAL}\n"
    ));
    assert_eq!(back.keys().copied().collect::<BTreeSet<_>>(), keys);
    for (k, m) in &back {
        // The percent is rounded: sqrt(μ / μ_nominal) comes back within half a percent
        // (or at the 1 % floor).
        let (a, b) = ((m / NOMINAL).sqrt(), (expected[k] / NOMINAL).sqrt());
        assert!(
            (a - b).abs() <= 0.005 + 1e-9 || a <= 0.01 + 1e-9,
            "{k:?}: {m} vs {}",
            expected[k]
        );
    }
    let back = import(format!(
        "yaml = {sp:?}\nfilter = \"speed\"\nspeed_below = 100\nfriction = 0.05\n"
    ));
    assert_eq!(back.keys().copied().collect::<BTreeSet<_>>(), keys);
    // A threshold below every learned limit takes no cell.
    let lowest = expected
        .values()
        .map(|m| (100.0 * (m / NOMINAL).sqrt()).round().clamp(1.0, 99.0))
        .fold(100.0, f64::min);
    let back = import(format!(
        "yaml = {sp:?}\nfilter = \"speed\"\nspeed_below = {lowest}\nfriction = 0.05\n"
    ));
    assert!(back.is_empty(), "no limit is below {lowest} %");

    // The zone's own mode and thresholds override the YAML's: read as `raw`, the keepout
    // image (0 = black, 255 = white) has value 0 in the learned cells and white is unknown,
    // so no cell is 100 and the zone is empty.
    let back = import(format!(
        "yaml = {keep:?}\nfilter = \"keepout\"\nfriction = {mu}\nmode = \"raw\"\n"
    ));
    assert!(back.is_empty());
}

#[test]
fn planner_avoid_takes_the_keepout_mask() {
    let dir = tempfile::tempdir().unwrap();
    let out = learning_run(dir.path());
    let keepout = reference_read(&out.join("learned_keepout.yaml"));
    let res = keepout.resolution;
    // Keep-out cells as world boxes.
    let cells: Vec<[f64; 4]> = keepout
        .values
        .iter()
        .enumerate()
        .filter(|(_, v)| **v == 100)
        .map(|(k, _)| {
            let (i, j) = ((k % keepout.width) as f64, (k / keepout.width) as f64);
            let x = keepout.origin[0] + i * res;
            let y = keepout.origin[1] + j * res;
            [x, y, x + res, y + res]
        })
        .collect();
    assert!(!cells.is_empty());
    // The smallest distance from the path (sampled every 1 cm) to a keep-out cell.
    let closest = |path: &[[f64; 2]]| {
        let mut best = f64::INFINITY;
        for w in path.windows(2) {
            let n = ((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / 0.01)
                .ceil()
                .max(1.0);
            for s in 0..=n as usize {
                let t = s as f64 / n;
                let p = [
                    w[0][0] + t * (w[1][0] - w[0][0]),
                    w[0][1] + t * (w[1][1] - w[0][1]),
                ];
                for c in &cells {
                    let dx = (c[0] - p[0]).max(p[0] - c[2]).max(0.0);
                    let dy = (c[1] - p[1]).max(p[1] - c[3]).max(0.0);
                    best = best.min(dx.hypot(dy));
                }
            }
        }
        best
    };
    let plan = |name: &str, extra: &str| {
        let sc = scenario(dir.path(), name, extra);
        let o_dir = dir.path().join(format!("plan-{name}"));
        let o = slipwatch_in(
            dir.path(),
            &["plan", sc.to_str().unwrap(), "-o", o_dir.to_str().unwrap()],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let csv = std::fs::read_to_string(o_dir.join("path.csv")).unwrap();
        csv.lines()
            .skip(1)
            .map(|l| {
                let (x, y) = l.split_once(',').unwrap();
                [x.parse::<f64>().unwrap(), y.parse::<f64>().unwrap()]
            })
            .collect::<Vec<_>>()
    };
    let direct = plan("direct", "");
    assert_eq!(
        closest(&direct),
        0.0,
        "without the mask the route crosses the learned zone"
    );
    // Robot radius 0.22 m (the default) + clearance 0.05 m: the footprint stays off the cells.
    let footprint = 0.27 - 1e-3;
    let masked = plan(
        "masked",
        &format!(
            "\n[planner]\navoid = [{:?}]\n",
            out.join("learned_keepout.yaml")
        ),
    );
    let d = closest(&masked);
    println!("route to the nearest keep-out cell: {d:.3} m (footprint {footprint:.3} m)");
    assert!(
        d >= footprint,
        "the route keeps the footprint out of the mask: {d}"
    );
    // The same mask through a zone file (filter = "keepout") gives the same route.
    let zones = dir.path().join("keepout_zone.toml");
    std::fs::write(
        &zones,
        format!(
            "[[zone]]\nshape = \"mask\"\nyaml = {:?}\nfilter = \"keepout\"\nfriction = 0.02\n",
            out.join("learned_keepout.yaml")
        ),
    )
    .unwrap();
    let via_zone = plan("via-zone", &format!("\n[planner]\navoid = [{zones:?}]\n"));
    assert_eq!(via_zone, masked);
}

/// Write `files` into a fresh folder and run `slipwatch check` on `target` there.
fn check(files: &[(&str, &[u8])], target: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let o = slipwatch_in(dir.path(), &["check", target]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "check fails: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// A 4 × 4 mask: the left half black, the right half white.
fn mask_files(mode: &str) -> Vec<(&'static str, Vec<u8>)> {
    let mut img = image::GrayImage::from_pixel(4, 4, image::Luma([255]));
    for y in 0..4 {
        for x in 0..2 {
            img.put_pixel(x, y, image::Luma([0]));
        }
    }
    let mut png = Vec::new();
    image::DynamicImage::ImageLuma8(img)
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .unwrap();
    let yaml = format!(
        "image: m.png\nmode: {mode}\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
         occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    );
    vec![("m.png", png), ("m.yaml", yaml.into_bytes())]
}

#[test]
fn bad_mask_zones_are_refused_naming_file_and_key() {
    let cases: [(&str, &str, &str); 6] = [
        ("filter = \"keepout\"\n", "zone[0].friction", "is required"),
        (
            "filter = \"keepout\"\nfriction = 0.1\nfriction_black = 0.1\n",
            "zone[0].friction_black",
            "does not belong",
        ),
        (
            "filter = \"speed\"\nfriction_full = 0.8\nspeed_below = 50\nfriction = 0.1\n",
            "zone[0].friction_full",
            "speed_below",
        ),
        (
            "filter = \"speed\"\nspeed_below = 150\nfriction = 0.1\n",
            "zone[0].speed_below",
            "(0, 100]",
        ),
        (
            "filter = \"speed\"\nfriction_full = 0.8\nmultiplier = 0\n",
            "zone[0].multiplier",
            "other than 0",
        ),
        (
            "filter = \"keepout\"\nfriction = 0.1\noccupied_thresh = 0.2\n",
            "zone[0].free_thresh",
            "above occupied_thresh",
        ),
    ];
    for (body, key, what) in cases {
        let zones = format!("[[zone]]\nshape = \"mask\"\nyaml = \"m.yaml\"\n{body}");
        let mut files = mask_files("trinary");
        files.push(("zones.toml", zones.into_bytes()));
        let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, &b[..])).collect();
        let err = check(&refs, "zones.toml");
        assert!(
            err.contains("zones.toml") && err.contains(key) && err.contains(what),
            "{body}: {err}"
        );
    }
    // A Nav2 key on a circle.
    let err = check(
        &[(
            "zones.toml",
            b"[[zone]]\nshape = \"circle\"\ncenter = [1.0, 1.0]\nradius = 0.5\nfriction = 0.1\nfilter = \"keepout\"\n",
        )],
        "zones.toml",
    );
    assert!(
        err.contains("zone[0].filter") && err.contains("only mask zones"),
        "{err}"
    );
    // An unknown filter is a parse error at its key.
    let err = check(
        &[(
            "zones.toml",
            b"[[zone]]\nshape = \"mask\"\nyaml = \"m.yaml\"\nfilter = \"lanes\"\nfriction = 0.1\n",
        )],
        "zones.toml",
    );
    assert!(
        err.contains("zones.toml") && err.contains("filter"),
        "{err}"
    );
}

/// A scenario on the office map with `[planner] avoid = [avoid]`, beside the mask files.
fn avoid_scenario(avoid: &str) -> Vec<(&'static str, Vec<u8>)> {
    let text = format!(
        "name = \"avoid\"\n[map]\nyaml = {:?}\n[task]\nstart = [1.0, 1.0, 0.0]\n\
         goal = [14.5, 4.0]\n[planner]\navoid = [{avoid:?}]\n",
        office_yaml()
    );
    vec![("s.toml", text.into_bytes())]
}

#[test]
fn bad_avoid_masks_are_refused_naming_file_and_key() {
    let as_refs = |v: &[(&'static str, Vec<u8>)]| -> Vec<(&'static str, Vec<u8>)> { v.to_vec() };
    // A mask with no occupied cell (all white), listed directly.
    let mut files = mask_files("trinary");
    files[0].1 = {
        let mut png = Vec::new();
        image::DynamicImage::ImageLuma8(image::GrayImage::from_pixel(3, 3, image::Luma([255])))
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        png
    };
    files.extend(avoid_scenario("m.yaml"));
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, &b[..])).collect();
    let err = check(&refs, "s.toml");
    assert!(
        err.contains("m.yaml") && err.contains("planner.avoid[0]") && err.contains("no cell"),
        "{err}"
    );
    // A mask whose image is missing.
    let mut files = as_refs(&mask_files("trinary"));
    files.remove(0);
    files.extend(avoid_scenario("m.yaml"));
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, &b[..])).collect();
    let err = check(&refs, "s.toml");
    assert!(
        err.contains("m.png") && err.contains("planner.avoid[0]"),
        "{err}"
    );
    // A YAML that is not a map_server map.
    let mut files = avoid_scenario("m.yaml");
    files.push(("m.yaml", b"image: m.png\nresolution: fast\n".to_vec()));
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, &b[..])).collect();
    let err = check(&refs, "s.toml");
    assert!(
        err.contains("m.yaml") && err.contains("resolution"),
        "{err}"
    );
    // A mask zone file in avoid whose cells are all at nominal friction or above.
    let mut files = mask_files("trinary");
    files.push((
        "z.toml",
        b"[[zone]]\nshape = \"mask\"\nyaml = \"m.yaml\"\nfriction_black = 0.9\nfriction_white = 0.9\n"
            .to_vec(),
    ));
    files.extend(avoid_scenario("z.toml"));
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, &b[..])).collect();
    let err = check(&refs, "s.toml");
    assert!(
        err.contains("z.toml") && err.contains("zone[0].yaml") && err.contains("floor.friction"),
        "{err}"
    );
}

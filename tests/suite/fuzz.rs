//! Property tests: the scenario, zone-file, map-YAML and image parsers (and
//! validation behind them) return errors on garbage, never panic. Inputs are
//! random bytes and strings plus valid files mutated with TOML/YAML-ish tokens; also
//! mutated `[sweep.grid]` tables and `[sweep] zones` lists, and random output-folder
//! layouts (foreign files, links out of the folder, records of either kind).

use crate::common::{nav2_maps, root, with_absolute_maps};
use proptest::prelude::*;
use proptest::test_runner::Config;
use slipwatch::scenario::validate::validate;
use slipwatch::scenario::{LoadedScenario, MapMode, Source, ZoneFile, parse_toml};
use slipwatch::world::map::{self, MapParams};
use std::path::{Path, PathBuf};

fn maps() -> PathBuf {
    root().join("maps")
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}

const TOKENS: &[&str] = &[
    "[",
    "]",
    "[[",
    "]]",
    "=",
    "\"",
    "'",
    ",",
    "{",
    "}",
    "\n",
    "#",
    ".",
    "-",
    "-1",
    "0",
    "1e309",
    "-0.0",
    "nan",
    "inf",
    "-inf",
    "1.5",
    "99999999999999999999",
    "true",
    "\"random\"",
    "[]",
    "[[fault]]\nkind = \"slip\"\nstart = 1\nduration = 1\n",
    "[[floor.zone]]\nshape = \"polygon\"\nfriction = 0.1\npoints = [[0,0],[1,1],[1,0],[0,1]]\n",
    "[[floor.zone]]\nshape = \"mask\"\nyaml = \"office_mask.yaml\"\nfriction_black = 0\nfriction_white = 1\n",
    "[[floor.zone]]\nshape = \"circle\"\ncenter = [1e300, -1e300]\nradius = 1e300\nfriction = 0\n",
    "[robot]\nradius = 1e300\n",
    "[task]\n",
    "start = [nan, inf, 0]",
    "é",
    "\u{0}",
    "🦀",
    "image: shelves.pgm\n",
    "resolution: ",
    "origin: [",
    "mode: scale\n",
    ": ",
    "- ",
    "&a ",
    "*a",
    "!!binary ",
    "negate: 1\n",
    "occupied_thresh: nan\n",
];

/// Text with up to `edits` mutations: (position fraction, delete length, token).
fn mutate(base: &str, edits: &[(f64, usize, usize)]) -> String {
    let mut s = base.to_string();
    for &(at, del, tok) in edits {
        let chars: Vec<(usize, char)> = s.char_indices().collect();
        let k = ((at * chars.len() as f64) as usize).min(chars.len());
        let start = chars.get(k).map_or(s.len(), |c| c.0);
        let end = chars.get(k + del % 12).map_or(s.len(), |c| c.0);
        s.replace_range(start..end.max(start), TOKENS[tok % TOKENS.len()]);
    }
    s
}

const VALUES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1e300",
    "-1e300",
    "1e-300",
    "0.5",
    "2",
    "\"random\"",
    "true",
    "[]",
    "[0.0, 0.0]",
    "[1.0, 1.0, 0.0]",
    "[[0.0, 0.0], [1.0, 0.0]]",
    "\"x\"",
    "4294967296",
];

/// Replace the value of some `key = value` lines by `VALUES[pick]`.
fn mutate_values(base: &str, picks: &[(usize, usize)]) -> String {
    let mut lines: Vec<String> = base.lines().map(str::to_owned).collect();
    let assignments: Vec<usize> = (0..lines.len())
        .filter(|&i| !lines[i].trim_start().starts_with(['#', '[']) && lines[i].contains(" = "))
        .collect();
    for &(line, value) in picks {
        let i = assignments[line % assignments.len()];
        let key = lines[i].split(" = ").next().unwrap_or("").to_string();
        lines[i] = format!("{key} = {}", VALUES[value % VALUES.len()]);
    }
    lines.join("\n")
}

fn edits() -> impl Strategy<Value = Vec<(f64, usize, usize)>> {
    prop::collection::vec((0.0..1.0f64, 0..40usize, 0..1000usize), 1..6)
}

/// Parse a scenario and, if it parses, validate it (maps resolve under maps/).
fn scenario(text: String) {
    let ls = LoadedScenario::from_text(PathBuf::from("fuzz.toml"), Source::Dir(maps()), text);
    if let Ok(ls) = ls {
        let _ = validate(&ls);
    }
}

proptest! {
    #![proptest_config(config(384))]

    #[test]
    fn scenario_parser_survives_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        scenario(String::from_utf8_lossy(&bytes).into_owned());
    }

    #[test]
    fn scenario_parser_survives_random_strings(text in "\\PC{0,300}") {
        scenario(text);
    }

    #[test]
    fn mutated_default_scenario_never_panics(e in edits()) {
        let base = std::fs::read_to_string(maps().join("default.toml")).unwrap();
        // Zone files resolve against maps/, so keep the spill zone reachable.
        scenario(mutate(&base, &e));
    }

    #[test]
    fn mutated_office_scenario_never_panics(e in edits()) {
        let base = std::fs::read_to_string(maps().join("office.toml")).unwrap();
        scenario(mutate(&base, &e));
    }

    #[test]
    fn scenario_with_extreme_numbers_never_panics(
        v in prop::collection::vec(prop_oneof![
            Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(0.0), Just(-0.0),
            Just(1e300), Just(-1e300), Just(f64::MIN_POSITIVE), -1e3..1e3f64,
        ], 16),
    ) {
        let t = |x: f64| if x.is_nan() { "nan".to_string() } else if x.is_infinite() {
            if x > 0.0 { "inf".into() } else { "-inf".into() }
        } else { format!("{x:e}") };
        let text = format!(
            "name = \"x\"\ndt = {}\nduration = {}\n[map]\nyaml = \"shelves.yaml\"\n\
             [robot]\nradius = {}\nwheel_radius = {}\nmax_wheel_speed = {}\n\
             [task]\nstart = [{}, {}, {}]\ngoal = [{}, {}]\ncruise_speed = {}\n\
             [[floor.zone]]\nshape = \"circle\"\ncenter = [{}, {}]\nradius = {}\nfriction = {}\n\
             active = [{}, 5.0]\n",
            t(v[0]), t(v[1]), t(v[2]), t(v[3]), t(v[4]), t(v[5]), t(v[6]), t(v[7]), t(v[8]),
            t(v[9]), t(v[10]), t(v[11]), t(v[12]), t(v[13]), t(v[14]), t(v[15]),
        );
        scenario(text);
    }

    #[test]
    fn default_with_odd_values_never_panics(picks in prop::collection::vec((0..100usize, 0..100usize), 1..5)) {
        for name in ["default.toml", "office.toml"] {
            let base = std::fs::read_to_string(maps().join(name)).unwrap();
            scenario(mutate_values(&base, &picks));
        }
    }

    #[test]
    fn zone_file_parser_survives_mutation(e in edits()) {
        let base = std::fs::read_to_string(maps().join("spill.toml")).unwrap();
        let _ = parse_toml::<ZoneFile>(Path::new("zones.toml"), &mutate(&base, &e));
    }

    #[test]
    fn map_yaml_parser_survives_garbage(text in "\\PC{0,200}", e in edits()) {
        let _ = map::parse_map_yaml(Path::new("m.yaml"), &text, Path::new(""));
        let base = std::fs::read_to_string(maps().join("office_mask.yaml")).unwrap();
        let _ = map::parse_map_yaml(Path::new("m.yaml"), &mutate(&base, &e), Path::new(""));
    }

    #[test]
    fn image_decoder_survives_garbage(
        header in prop_oneof![
            Just(Vec::new()),
            (0u32..70, 0u32..70).prop_map(|(w, h)| format!("P5\n{w} {h}\n255\n").into_bytes()),
            (0u32..40, 0u32..40).prop_map(|(w, h)| format!("P2 {w} {h} 65535 ").into_bytes()),
            (0u32..40, 0u32..40).prop_map(|(w, h)| format!("P6\n{w} {h}\n255\n").into_bytes()),
            Just(b"\x89PNG\r\n\x1a\n".to_vec()),
            Just(b"P5\n99999999999999999999 1\n255\n".to_vec()),
        ],
        body in prop::collection::vec(any::<u8>(), 0..5000),
        mode in 0..3usize,
        negate in any::<bool>(),
        occ in prop_oneof![Just(f64::NAN), -1.0..2.0f64],
        free in prop_oneof![Just(f64::NAN), -1.0..2.0f64],
    ) {
        let mut bytes = header;
        bytes.extend_from_slice(&body);
        if let Ok(img) = map::decode_image_bytes(Path::new("fuzz.img"), &bytes) {
            let p = MapParams {
                image: PathBuf::new(),
                resolution: 0.05,
                origin: [0.0, 0.0, 0.0],
                negate,
                occupied_thresh: occ,
                free_thresh: free,
                mode: [MapMode::Trinary, MapMode::Scale, MapMode::Raw][mode],
            };
            let g = map::grid_from_image(&img, &p);
            prop_assert_eq!(g.values.len(), img.width() as usize * img.height() as usize);
        }
    }
}

// ---------------------------------------------------------------------------
// Time-bounded mutation of real files (issue 12, "Done when"): the maps and
// scenarios in maps/ and, when present, the Nav2 maps of ../shared/maps/nav2,
// mutated byte- and token-wise and fed to the parsers and validation. Each
// case runs on a worker thread under a deadline, so a hang fails the test
// (naming the input) instead of stalling the suite. `SLIPWATCH_FUZZ_SECS`
// lengthens the run (default 3 s per test), `SLIPWATCH_FUZZ_SEED` changes it.

use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Longest a single case may take before it counts as a hang.
const CASE_DEADLINE: Duration = Duration::from_secs(20);

/// SplitMix64: a small seeded generator for picking mutations.
struct Mix(u64);
impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn fuzz_budget() -> Duration {
    let secs = std::env::var("SLIPWATCH_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(3.0);
    Duration::from_secs_f64(secs.clamp(0.1, 3600.0))
}

fn fuzz_seed() -> u64 {
    std::env::var("SLIPWATCH_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12)
}

/// Mutate `base`: byte flips, token insertions, deletions, duplications, truncation.
fn mutate_bytes(base: &[u8], rng: &mut Mix, tokens: &[&[u8]]) -> Vec<u8> {
    let mut b = base.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(b.len() + 1);
        match rng.below(6) {
            0 if !b.is_empty() => {
                let i = at.min(b.len() - 1);
                b[i] ^= 1 << rng.below(8);
            }
            1 => {
                let t = tokens[rng.below(tokens.len())];
                b.splice(at..at, t.iter().copied());
            }
            2 => {
                let end = (at + 1 + rng.below(64)).min(b.len());
                b.drain(at.min(end)..end);
            }
            3 => {
                let end = (at + 1 + rng.below(256)).min(b.len());
                let piece = b[at.min(end)..end].to_vec();
                b.splice(at..at, piece);
            }
            4 => b.truncate(at),
            _ if !b.is_empty() => {
                let i = at.min(b.len() - 1);
                b[i] = rng.next() as u8;
            }
            _ => {}
        }
    }
    b
}

const YAML_TOKENS: &[&[u8]] = &[
    b": ",
    b"\n",
    b"- ",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b"\"",
    b"'",
    b"#",
    b"&a ",
    b"*a",
    b"!!str ",
    b"---\n",
    b"...\n",
    b"~",
    b"null",
    b"-1",
    b"0",
    b"1e309",
    b".nan",
    b".inf",
    b"true",
    b"\"0\"",
    b"yes",
    b"  ",
    b"\t",
    b"map_id: x\n",
    b"mode: scale\n",
    b"mode: raw\n",
    b"negate: 1\n",
    b"origin: [0, 0, 0.0005]\n",
    b"origin: [0, 0, 0.5]\n",
    b"resolution: 1e-300\n",
    b"resolution: 1e300\n",
    b"image: \n",
    b"image: /dev/null\n",
    b"image: ../nope.pgm\n",
    b"occupied_thresh: 2\n",
    b"free_thresh: -1\n",
    b"? [a]\n: 1\n",
    b"\xff\xfe",
    b"\0",
];

const IMAGE_TOKENS: &[&[u8]] = &[
    b"\0",
    b"\xff",
    b"P5\n",
    b"65535\n",
    b"99999 99999\n",
    b"\n",
    b"#",
    b"IHDR",
    b"IDAT",
    b"IEND",
    b"\x89PNG\r\n\x1a\n",
    b"BM",
    b"\xff\xd8\xff",
];

const TOML_TOKENS: &[&[u8]] = &[
    b"[", b"]", b"[[", b"]]", b"=", b"\"", b",", b"\n", b"#", b"1e300", b"-1", b"0", b"nan",
    b"inf", b"[1.0, 2.0, 3.0]", b"\"random\"", b"duration = 1e9\n", b"physics_hz = 10000000\n",
    b"[filter]\nparticles = 1000000000\n", b"dt = 1e20\n", b"name = \"a\\nb\"\n",
    b"[[floor.zone]]\nshape = \"polygon\"\nfriction = 0.1\npoints = [[0,0],[1,1],[2,2]]\n",
    b"[[floor.zone]]\nshape = \"mask\"\nyaml = \"m.yaml\"\nfriction_black = 0\nfriction_white = 1\n",
];

/// A real map: its YAML text, its image bytes and the image's file name.
struct RealMap {
    name: String,
    yaml: Vec<u8>,
    image: Vec<u8>,
    image_name: String,
}

fn real_maps() -> Vec<RealMap> {
    let mut dirs = vec![maps()];
    match nav2_maps() {
        Some(d) => dirs.push(d),
        None => slipwatch::shared_data::report_skip("fuzzing the Nav2 maps (maps/ only)"),
    }
    let mut out = Vec::new();
    for dir in dirs {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
            .collect();
        entries.sort();
        for yaml_path in entries {
            let yaml = std::fs::read(&yaml_path).unwrap();
            let text = String::from_utf8_lossy(&yaml);
            let Ok(p) = map::parse_map_yaml(&yaml_path, &text, Path::new("")) else {
                continue;
            };
            let image = std::fs::read(dir.join(&p.image)).unwrap();
            out.push(RealMap {
                name: yaml_path.display().to_string(),
                yaml,
                image,
                image_name: p.image.display().to_string(),
            });
        }
    }
    assert!(out.len() >= 3, "only {} real maps found", out.len());
    out
}

/// Run `cases` (each a closure over a fresh temporary folder) on a worker thread until
/// the time budget is spent; fail on a panic or on a case past the deadline.
fn fuzz_for<F>(what: &str, mut next_case: F)
where
    F: FnMut(&mut Mix) -> (String, Box<dyn FnOnce(&Path) + Send>),
{
    let budget = fuzz_budget();
    let seed = fuzz_seed();
    let mut rng = Mix(seed
        ^ what
            .bytes()
            .fold(0u64, |h, b| h.wrapping_mul(31) ^ b as u64));
    let dir = tempfile::tempdir().unwrap();
    let (tx, rx) = mpsc::channel::<(String, Box<dyn FnOnce(&Path) + Send>)>();
    let (done_tx, done_rx) = mpsc::channel::<Result<(), String>>();
    let work = dir.path().to_path_buf();
    let worker = std::thread::spawn(move || {
        for (label, case) in rx {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| case(&work)));
            let failed = r.is_err();
            let _ = done_tx.send(r.map_err(|_| label));
            if failed {
                return;
            }
        }
    });
    let t0 = Instant::now();
    let mut n = 0;
    while t0.elapsed() < budget {
        let (label, case) = next_case(&mut rng);
        tx.send((label.clone(), case)).unwrap();
        match done_rx.recv_timeout(CASE_DEADLINE) {
            Ok(Ok(())) => n += 1,
            Ok(Err(label)) => panic!("{what}: panicked on {label} (seed {seed})"),
            Err(_) => panic!("{what}: {label} took over {CASE_DEADLINE:?} (seed {seed}): a hang"),
        }
    }
    drop(tx);
    worker.join().unwrap();
    eprintln!(
        "{what}: {n} mutated inputs in {:.1} s, seed {seed}",
        t0.elapsed().as_secs_f64()
    );
    assert!(n > 0);
}

#[test]
fn real_map_yamls_survive_mutation_for_a_while() {
    let maps = real_maps();
    fuzz_for("map YAML", |rng| {
        let m = &maps[rng.below(maps.len())];
        let yaml = mutate_bytes(&m.yaml, rng, YAML_TOKENS);
        let image = m.image.clone();
        let image_name = m.image_name.clone();
        let label = format!("{} mutated to {:?}", m.name, String::from_utf8_lossy(&yaml));
        (
            label,
            Box::new(move |dir: &Path| {
                std::fs::write(dir.join("m.yaml"), &yaml).unwrap();
                let _ = std::fs::create_dir_all(dir.join(&image_name).parent().unwrap());
                std::fs::write(dir.join(&image_name), &image).unwrap();
                let src = Source::Dir(dir.to_path_buf());
                if let Ok((p, _warnings)) = map::read_yaml_warn(&src, Path::new("m.yaml"))
                    && let Ok(img) = map::decode_image(&src, &p.image)
                {
                    let g = map::grid_from_image(&img, &p);
                    assert_eq!(g.values.len(), g.width * g.height);
                }
            }),
        )
    });
}

#[test]
fn real_map_images_survive_mutation_for_a_while() {
    let maps = real_maps();
    fuzz_for("map image", |rng| {
        let m = &maps[rng.below(maps.len())];
        let image = mutate_bytes(&m.image, rng, IMAGE_TOKENS);
        let label = format!("{} ({} bytes, mutated)", m.image_name, image.len());
        let mode = [MapMode::Trinary, MapMode::Scale, MapMode::Raw][rng.below(3)];
        (
            label,
            Box::new(move |_dir: &Path| {
                if let Ok(img) = map::decode_image_bytes(Path::new("m.img"), &image) {
                    let p = MapParams {
                        image: PathBuf::new(),
                        resolution: 0.05,
                        origin: [0.0; 3],
                        negate: false,
                        occupied_thresh: 0.65,
                        free_thresh: 0.25,
                        mode,
                    };
                    let g = map::grid_from_image(&img, &p);
                    assert_eq!(g.values.len(), img.width() as usize * img.height() as usize);
                }
            }),
        )
    });
}

#[test]
fn scenarios_on_real_maps_survive_mutation_for_a_while() {
    let maps = real_maps();
    let scenarios: Vec<Vec<u8>> = ["default.toml", "office.toml"]
        .iter()
        .map(|n| std::fs::read(self::maps().join(n)).unwrap())
        .collect();
    fuzz_for("scenario", |rng| {
        let m = &maps[rng.below(maps.len())];
        // A shipped scenario moved onto this map (or one of its zones' masks).
        let base = String::from_utf8_lossy(&scenarios[rng.below(scenarios.len())])
            .replace("shelves.yaml", "m.yaml")
            .replace("office.yaml", "m.yaml")
            .replace("office_mask.yaml", "mask.yaml");
        let text = mutate_bytes(base.as_bytes(), rng, TOML_TOKENS);
        let yaml = if rng.below(3) == 0 {
            mutate_bytes(&m.yaml, rng, YAML_TOKENS)
        } else {
            m.yaml.clone()
        };
        let image = m.image.clone();
        let image_name = m.image_name.clone();
        let label = format!(
            "scenario {:?} on {}",
            String::from_utf8_lossy(&text),
            m.name
        );
        (
            label,
            Box::new(move |dir: &Path| {
                std::fs::write(dir.join("m.yaml"), &yaml).unwrap();
                std::fs::write(dir.join("mask.yaml"), &yaml).unwrap();
                let _ = std::fs::create_dir_all(dir.join(&image_name).parent().unwrap());
                std::fs::write(dir.join(&image_name), &image).unwrap();
                let text = String::from_utf8_lossy(&text).into_owned();
                let ls = LoadedScenario::from_text(
                    dir.join("s.toml"),
                    Source::Dir(dir.to_path_buf()),
                    text,
                );
                if let Ok(ls) = ls
                    && let Ok((_, report)) = validate(&ls)
                {
                    // What passes validation fits the limits.
                    assert!(report.budget.steps <= 1e6 && report.budget.memory_bytes <= 4.3e9);
                    let _ = report.to_string();
                }
            }),
        )
    });
}

/// Grid keys and values, zone-draw lists and folder layouts that a sweep or a run meets.
const GRID_KEYS: &[&str] = &[
    "\"filter.particles\"",
    "\"detector.threshold\"",
    "\"detector.window\"",
    "\"sweep.grid.x\"",
    "\"a..b\"",
    "\"\"",
    "\"map.origin\"",
    "\"task.goal\"",
    "\"duration\"",
];
const GRID_VALUES: &[&str] = &[
    "[]",
    "[1]",
    "[1, 2]",
    "[nan]",
    "[inf, -inf]",
    "[1e300]",
    "[0]",
    "[-1]",
    "[\"x\"]",
    "[[1, 2]]",
    "[true]",
    "[1, \"a\"]",
    "[1e11]",
];
const ZONE_LISTS: &[&str] = &[
    "count = [1, 2]",
    "count = [0, 0]",
    "count = [3, 1]",
    "count = [1, 2, 3]",
    "radius = [100, 200]",
    "radius = [0.5, 1.5]",
    "radius = [-1, 1]",
    "radius = [nan, 1]",
    "friction = [0.012, 0.03]",
    "friction = [2, 3]",
    "on_route = true",
    "on_route = 1",
];

proptest! {
    #![proptest_config(config(48))]

    /// A default scenario with a mutated `[sweep.grid]` and `[sweep] zones`: validation
    /// and the grid's expansion return errors, never panic or abort.
    #[test]
    fn mutated_grids_and_zone_lists_never_panic(
        keys in prop::collection::vec((0..GRID_KEYS.len(), 0..GRID_VALUES.len()), 0..5),
        zones in prop::collection::vec(0..ZONE_LISTS.len(), 0..4),
    ) {
        let base = with_absolute_maps(&LoadedScenario::embedded_default().text);
        let mut text = base;
        if !zones.is_empty() {
            let list: Vec<&str> = zones.iter().map(|&z| ZONE_LISTS[z]).collect();
            text = text.replacen("[sweep]\n", &format!("[sweep]\nzones = {{ {} }}\n", list.join(", ")), 1);
        }
        text += "\n[sweep.grid]\n";
        let mut seen = std::collections::BTreeSet::new();
        for (k, v) in keys {
            if seen.insert(k) {
                text += &format!("{} = {}\n", GRID_KEYS[k], GRID_VALUES[v]);
            }
        }
        let ls = LoadedScenario::from_text(PathBuf::from("fuzz.toml"), Source::Dir(maps()), text);
        if let Ok(ls) = ls
            && let Ok((world, _)) = validate(&ls)
        {
            let _ = slipwatch::sweep::grid::points(&ls, &world);
        }
    }

    /// Random output-folder layouts (foreign files with output names, links out of the
    /// folder, records of either kind or garbage, lock files): taking the folder never
    /// panics, never changes a file outside it, and never deletes or changes a file its
    /// record did not name.
    #[test]
    fn random_folder_layouts_keep_what_is_not_ours(
        entries in prop::collection::vec((0..10usize, 0..4usize), 0..8),
        kind in 0..2usize,
    ) {
        use slipwatch::io::{self, Claim, Kind};
        let t = tempfile::tempdir().unwrap();
        let (out, outside) = (t.path().join("out"), t.path().join("outside"));
        std::fs::create_dir_all(out.join("frames")).unwrap();
        std::fs::create_dir_all(&outside).unwrap();
        std::fs::write(outside.join("victim"), "theirs").unwrap();
        const NAMES: &[&str] = &["summary.json", "runs.csv", "frames/camera_00001.png",
            "frames/index.csv", "notes.txt", "frames", ".slipwatch-outputs.json",
            ".slipwatch.lock", ".run.mcap.1-1.tmp", "grid.csv"];
        let mut record_names: Vec<String> = Vec::new();
        for (n, how) in entries {
            let p = out.join(NAMES[n]);
            let _ = std::fs::remove_file(&p);
            match (NAMES[n], how) {
                ("frames", 0) => {
                    let _ = std::fs::remove_dir_all(&p);
                    let _ = std::os::unix::fs::symlink(&outside, &p);
                }
                ("frames", _) => {}
                (".slipwatch-outputs.json", h) => {
                    record_names = vec!["summary.json".into(), "frames/".into(), "frames/camera_#.png".into()];
                    let text = match h {
                        0 => "garbage".to_string(),
                        _ => serde_json::json!({
                            "kind": if h == 1 { "run" } else { "sweep" },
                            "command": "fuzz", "version": "0", "outputs": record_names,
                        }).to_string(),
                    };
                    let _ = std::fs::write(&p, text);
                    if h == 0 { record_names.clear(); }
                }
                (_, 0) => { let _ = std::os::unix::fs::symlink(outside.join("victim"), &p); }
                _ => { let _ = std::fs::write(&p, "mine"); }
            }
        }
        let snap = |d: &Path| -> Vec<(PathBuf, Vec<u8>)> {
            let mut v = Vec::new();
            for sub in ["", "frames"] {
                let Ok(rd) = std::fs::read_dir(d.join(sub)) else { continue };
                for e in rd.flatten() {
                    let p = e.path();
                    if std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_file()) {
                        v.push((p.clone(), std::fs::read(&p).unwrap()));
                    }
                }
            }
            v.sort();
            v
        };
        let (out_before, outside_before) = (snap(&out), snap(&outside));
        let claim = Claim {
            kind: if kind == 0 { Kind::Run } else { Kind::Sweep },
            command: "fuzz",
            outputs: &["summary.json", "runs.csv", "frames/", "frames/camera_#.png", "frames/index.csv"],
            keep: &[],
        };
        let taken = io::folder::take(&out, &claim);
        prop_assert_eq!(snap(&outside), outside_before);
        let after = snap(&out);
        for (p, bytes) in &out_before {
            let rel = p.strip_prefix(&out).unwrap().to_string_lossy().into_owned();
            // The lock's name is slipwatch's own, whatever a file of that name held.
            let ours = rel == ".slipwatch.lock" || taken.is_ok() && (record_names.contains(&rel)
                || rel.starts_with("frames/camera_") || rel == ".slipwatch-outputs.json");
            if !ours {
                prop_assert!(after.iter().any(|(q, b)| q == p && b == bytes), "{} changed", rel);
            }
        }
    }
}

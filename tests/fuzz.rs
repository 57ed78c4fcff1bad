//! Property tests: the scenario, zone-file, map-YAML and image parsers (and
//! validation behind them) return errors on garbage, never panic. Inputs are
//! random bytes and strings plus valid files mutated with TOML/YAML-ish tokens.

use proptest::prelude::*;
use proptest::test_runner::Config;
use slipwatch::scenario::validate::validate;
use slipwatch::scenario::{LoadedScenario, MapMode, Source, ZoneFile, parse_toml};
use slipwatch::world::map::{self, MapParams};
use std::path::{Path, PathBuf};

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("maps")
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

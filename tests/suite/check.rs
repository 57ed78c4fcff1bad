//! `slipwatch check` end to end: every malformed fixture under
//! tests/fixtures/bad/ must exit 1 with a message naming the file and the key,
//! never panic; the shipped scenarios must check out with a summary.

use crate::common::{bin, nav2_maps, root};
use std::path::{Path, PathBuf};
use std::process::Output;

fn check(args: &[&Path]) -> Output {
    bin()
        .arg("check")
        .args(args)
        .current_dir(root())
        .output()
        .expect("run slipwatch")
}

/// Fixture → substrings its stderr must contain (file and key first).
const BAD: &[(&str, &[&str])] = &[
    (
        "syntax.toml",
        &["syntax.toml:11:", "key `robot`", "unclosed table"],
    ),
    (
        "unknown_key.toml",
        &["unknown_key.toml:12:", "key `robot.masss`", "unknown field"],
    ),
    (
        "wrong_type.toml",
        &["wrong_type.toml:3:", "key `dt`", "invalid type"],
    ),
    (
        "start_two_numbers.toml",
        &["start_two_numbers.toml:8:", "key `task.start`", "length 3"],
    ),
    (
        "missing_task.toml",
        &["missing_task.toml", "key `task`", "missing field"],
    ),
    (
        "negative_dt.toml",
        &["negative_dt.toml:3:", "key `dt`", "key `duration`"],
    ),
    (
        "zero_physics_hz.toml",
        &["zero_physics_hz.toml:3:", "key `physics_hz`"],
    ),
    (
        "bad_robot.toml",
        &[
            "bad_robot.toml:12:",
            "key `robot.wheel_radius`",
            "key `robot.half_axle`",
            "key `robot.mass`",
            "key `robot.inertia`",
            "key `robot.radius`",
            "key `robot.max_wheel_speed`",
            "key `robot.max_torque`",
        ],
    ),
    (
        "slow_task.toml",
        &["slow_task.toml:10:", "key `task.cruise_speed`"],
    ),
    (
        "negative_friction.toml",
        &["negative_friction.toml:12:", "key `floor.friction`"],
    ),
    (
        "zone_two_points.toml",
        &[
            "zone_two_points.toml:13:",
            "key `floor.zone[0].points`",
            "at least 3",
        ],
    ),
    (
        "zone_bowtie.toml",
        &[
            "zones_bowtie.toml:6:",
            "key `zone[0].points`",
            "self-intersecting",
        ],
    ),
    (
        "zone_file_typo.toml",
        &["zones_typo.toml:6:", "key `zone[0].frction`"],
    ),
    (
        "zone_foreign_key.toml",
        &[
            "zone_foreign_key.toml:15:",
            "key `floor.zone[0].points`",
            "does not belong",
        ],
    ),
    (
        "zone_outside.toml",
        &[
            "zone_outside.toml:13:",
            "key `floor.zone[0].center`",
            "outside the map",
        ],
    ),
    (
        "zone_negative_mu.toml",
        &["zone_negative_mu.toml:15:", "key `floor.zone[0].friction`"],
    ),
    (
        "zone_window.toml",
        &[
            "zone_window.toml:16:",
            "key `floor.zone[0].active`",
            "t1 > t0",
        ],
    ),
    (
        "zone_mask_incomplete.toml",
        &[
            "zone_mask_incomplete.toml",
            "key `floor.zone[0].friction_black`",
            "required",
        ],
    ),
    (
        "start_outside.toml",
        &[
            "start_outside.toml:8:",
            "key `task.start`",
            "outside the map",
        ],
    ),
    (
        "goal_in_obstacle.toml",
        &[
            "goal_in_obstacle.toml:9:",
            "key `task.goal`",
            "inside an obstacle",
        ],
    ),
    (
        "start_near_shelf.toml",
        &[
            "start_near_shelf.toml:8:",
            "key `task.start`",
            "closer than robot.radius",
        ],
    ),
    (
        "particles_zero.toml",
        &["particles_zero.toml:12:", "key `filter.particles`"],
    ),
    (
        "resample_threshold.toml",
        &[
            "resample_threshold.toml:12:",
            "key `filter.resample_threshold`",
        ],
    ),
    (
        "camera_bad.toml",
        &[
            "camera_bad.toml:12:",
            "key `camera.meters_per_pixel`",
            "key `camera.drop_rate`",
            "key `filter.camera_sigma`",
        ],
    ),
    (
        "fault_foreign_param.toml",
        &[
            "fault_foreign_param.toml:15:",
            "key `fault[0].speed_gain`",
            "encoder",
        ],
    ),
    (
        "fault_negative_window.toml",
        &[
            "fault_negative_window.toml:13:",
            "key `fault[0].start`",
            "key `fault[0].duration`",
        ],
    ),
    (
        "fault_negative_friction.toml",
        &[
            "fault_negative_friction.toml:15:",
            "key `fault[0].friction`",
        ],
    ),
    (
        "fault_bad_kind.toml",
        &["fault_bad_kind.toml:12:", "key `fault[0].kind`", "gremlin"],
    ),
    (
        "output_every_zero.toml",
        &["output_every_zero.toml:12:", "key `output.every`"],
    ),
    (
        "detector_foreign.toml",
        &["detector_foreign.toml:13:", "key `detector.drift`"],
    ),
    (
        "missing_map_yaml.toml",
        &["missing_map_yaml.toml:5:", "key `map.yaml`", "nope.yaml"],
    ),
    (
        "missing_zone_file.toml",
        &[
            "missing_zone_file.toml:12:",
            "key `floor.zones[0]`",
            "nope_zones.toml",
        ],
    ),
    (
        "map_yaml_and_image.toml",
        &["map_yaml_and_image.toml:6:", "key `map.image`"],
    ),
    (
        "map_inline_no_resolution.toml",
        &["map_inline_no_resolution.toml", "key `map.resolution`"],
    ),
    (
        "far_origin.yaml",
        &[
            "far_origin.yaml:4:",
            "key `origin`",
            "farther than 10000000 m",
        ],
    ),
    (
        "yaml_negative_resolution.toml",
        &["neg_res.yaml:3:", "key `resolution`"],
    ),
    (
        "yaml_typo.toml",
        &[
            "typo.yaml:2: key `resolution`",
            "missing field",
            "`resolutoin` is not a map_server key",
        ],
    ),
    (
        "yaml_syntax.toml",
        &["broken.yaml:2:", "key `resolution`", "invalid map YAML"],
    ),
    (
        "yaml_rotated.toml",
        &["rotated.yaml:3:", "key `origin`", "rotated"],
    ),
    (
        "yaml_thresholds.toml",
        &["thresholds.yaml:5:", "key `free_thresh`"],
    ),
    (
        "huge_image.toml",
        &[
            "huge.pgm",
            "100000 × 100000",
            "over the limit",
            "key `image` of",
            "huge.yaml",
        ],
    ),
    (
        "not_an_image.toml",
        &["garbage.pgm", "not a PGM", "key `image` of"],
    ),
    (
        "truncated_image.toml",
        &["truncated.pgm", "cannot decode", "key `image` of"],
    ),
    (
        "huge_png.toml",
        &[
            "huge_png.toml:5:",
            "key `map.image`",
            "huge.png",
            "over the limit",
        ],
    ),
    (
        "bad_crc_png.toml",
        &["bad_crc.png", "CRC", "key `image` of", "bad_crc.yaml"],
    ),
    (
        "zone_mask_missing_yaml.toml",
        &[
            "zone_mask_missing_yaml.toml:14:",
            "key `floor.zone[0].yaml`",
            "no_such_mask.yaml",
        ],
    ),
    (
        "zone_incline.toml",
        &["zone_incline.toml:16:", "key `floor.zone[0].incline`"],
    ),
    ("not_utf8.toml", &["not_utf8.toml", "not valid UTF-8"]),
    // Run-cost limits (issue 12 item 8): refused at check, not aborted at run time.
    (
        "huge_duration.toml",
        &[
            "huge_duration.toml:3:",
            "key `duration`",
            "1e10 control steps",
            "over the limit of 1000000",
        ],
    ),
    (
        "endless_duration.toml",
        &[
            "endless_duration.toml:3:",
            "key `duration`",
            "1e301 control steps",
            "1e300",
        ],
    ),
    (
        "many_particles.toml",
        &[
            "many_particles.toml:12:",
            "key `filter.particles`",
            "1e9 particles",
            "over the limit",
        ],
    ),
    (
        "huge_physics_hz.toml",
        &[
            "huge_physics_hz.toml:3:",
            "key `physics_hz`",
            "over the limit of 100000",
        ],
    ),
    (
        "huge_dt.toml",
        &[
            "huge_dt.toml:3:",
            "key `dt`",
            "5e22 physics substeps per control step",
        ],
    ),
    (
        "huge_number.toml",
        &["huge_number.toml:12:", "key `robot.mass`", "got -1e300"],
    ),
    // Smaller validation gaps (item 12).
    (
        "zone_active_three.toml",
        &[
            "zone_active_three.toml:16:",
            "key `floor.zone[0].active`",
            "invalid length 3, expected an array of length 2",
        ],
    ),
    (
        "zone_collinear.toml",
        &[
            "zone_collinear.toml:13:",
            "key `floor.zone[0].points`",
            "degenerate (zero area)",
        ],
    ),
    (
        "zone_mask_oversize.toml",
        &[
            "zone_mask_oversize.toml:13:",
            "key `floor.zone[0].yaml`",
            "extends outside the map",
            "[0, 400] × [0, 250] m",
        ],
    ),
    // Names (item 13).
    (
        "name_newline.toml",
        &[
            "name_newline.toml:2:",
            "key `name`",
            "control characters",
            "'\\n'",
        ],
    ),
    (
        "name_nul.toml",
        &[
            "name_nul.toml:2:",
            "key `name`",
            "control characters",
            "'\\0'",
        ],
    ),
    (
        "name_long.toml",
        &[
            "name_long.toml:2:",
            "key `name`",
            "300 characters",
            "at most 100",
        ],
    ),
    // Map YAML values as map_server reads them (items 10, 14): no serde internals.
    (
        "yaml_negate_word.toml",
        &[
            "negate_word.yaml:4:",
            "key `negate`",
            "\"maybe\"",
            "expected 0, 1, true or false",
        ],
    ),
    (
        "yaml_image_null.toml",
        &["image_null.yaml:1:", "key `image`", "is required"],
    ),
    // Files that are not scenarios (item 14).
    (
        "typo.yaml",
        &["typo.yaml:2: key `resolution`", "missing field"],
    ),
    (
        "huge.png",
        &[
            "huge.png",
            "is a PNG image, not a scenario",
            "map_server YAML",
        ],
    ),
    (
        "truncated.pgm",
        &["truncated.pgm", "is a PNM (PGM/PPM) image"],
    ),
    (
        "does_not_exist.toml",
        &["does_not_exist.toml", "cannot read file"],
    ),
    (
        "grid_unknown_key.toml",
        &[
            "grid_unknown_key.toml:",
            "key `sweep.grid.filter.particle`",
            "unknown field `particle`",
        ],
    ),
    (
        "grid_nan.toml",
        &[
            "grid_nan.toml:",
            "key `sweep.grid.camera.meters_per_pixel`",
            "at grid point camera.meters_per_pixel = nan",
        ],
    ),
    (
        "grid_empty.toml",
        &[
            "grid_empty.toml:",
            "key `sweep.grid.filter.particles`",
            "at least one value",
        ],
    ),
    (
        "grid_many_points.toml",
        &[
            "grid_many_points.toml:",
            "key `sweep.grid.",
            "6000 points would hold 6000 copies",
        ],
    ),
    (
        "wheel_integer.toml",
        &[
            "wheel_integer.toml:12:",
            "key `fault[0].wheel`",
            "expected one of \"left\", \"right\", \"both\"",
        ],
    ),
    (
        "onset_negative.toml",
        &[
            "onset_negative.toml:11:",
            "key `sweep.onset`",
            "with 0 ≤ low ≤ high, got [-1, 5]",
        ],
    ),
    (
        "format_newer.toml",
        &[
            "format_newer.toml:2:",
            "key `format_version`",
            "is 99, newer than this slipwatch",
        ],
    ),
    (
        "missing_map.toml",
        &["missing_map.toml:", "key `map`: missing field `map`"],
    ),
    (
        "zones_three_values.toml",
        &[
            "zones_three_values.toml:",
            "key `sweep.zones`",
            "invalid length 3, expected an array of length 2",
        ],
    ),
];

#[test]
fn every_malformed_fixture_fails_clearly() {
    let dir = Path::new("tests/fixtures/bad");
    let mut failures = Vec::new();
    for (name, expected) in BAD {
        let path = dir.join(name);
        let out = check(&[&path]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        if out.status.code() != Some(1) {
            failures.push(format!(
                "{name}: exit {:?}, stderr:\n{stderr}",
                out.status.code()
            ));
        }
        if stderr.contains("panicked") {
            failures.push(format!("{name}: panicked:\n{stderr}"));
        }
        if !stderr.lines().next().unwrap_or("").starts_with("error: ") {
            failures.push(format!("{name}: first line is not `error: …`:\n{stderr}"));
        }
        for want in *expected {
            if !stderr.contains(want) {
                failures.push(format!("{name}: missing {want:?} in:\n{stderr}"));
            }
        }
        // No Rust or serde internals, no numbers of hundreds of digits.
        for internal in [
            "Option<",
            "untagged enum",
            "BoolOrInt",
            "expected f64",
            "expected usize",
            "wanted string or table",
            "1.7976931348623157e308",
            "key `name.",
        ] {
            if stderr.contains(internal) {
                failures.push(format!("{name}: {internal:?} in:\n{stderr}"));
            }
        }
        let longest_digits = stderr
            .split(|c: char| !c.is_ascii_digit())
            .map(str::len)
            .max()
            .unwrap_or(0);
        if longest_digits > 24 {
            failures.push(format!(
                "{name}: a {longest_digits}-digit number in:\n{stderr}"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn every_bad_scenario_file_is_in_the_table() {
    // Each scenario file in bad/ (not the zone files they include) must be tested above.
    let listed: Vec<&str> = BAD.iter().map(|(n, _)| *n).collect();
    let dir = root().join("tests/fixtures/bad");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name.ends_with(".toml") && !name.starts_with("zones_") {
            assert!(
                listed.contains(&name.as_str()),
                "{name} is not in the table"
            );
            count += 1;
        }
    }
    assert!(count >= 20, "only {count} malformed scenarios");
}

#[test]
fn shipped_scenarios_check_out_with_a_summary() {
    let out = check(&[
        Path::new("maps/default.toml"),
        Path::new("maps/office.toml"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("400 × 240 cells of 0.05 m (20.00 × 12.00 m), origin (0, 0)"),
        "{stdout}"
    );
    assert!(stdout.contains("320 × 200 cells of 0.05 m"), "{stdout}");
    assert!(
        stdout.contains("\"oil spill\"") && stdout.contains("polygon"),
        "{stdout}"
    );
    assert!(
        stdout.contains("mask") && stdout.contains("circle") && stdout.contains("rect"),
        "{stdout}"
    );
    assert!(
        stdout.contains("slip") && stdout.contains("random"),
        "{stdout}"
    );
    assert!(stdout.contains("clearance"), "{stdout}");
}

#[test]
fn embedded_default_checks_out() {
    let out = check(&[Path::new("default")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("<embedded>/default.toml: ok"), "{stdout}");
}

#[test]
fn one_bad_file_fails_the_run_but_good_ones_still_report() {
    let out = check(&[
        Path::new("maps/default.toml"),
        Path::new("tests/fixtures/bad/particles_zero.toml"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("maps/default.toml: ok"), "{stdout}");
}

/// The Nav2 maps sit in `../shared/maps/nav2` on CI, or under `$SLIPWATCH_SHARED/maps/nav2`.
fn shared() -> Option<PathBuf> {
    nav2_maps()?;
    slipwatch::shared_data::shared_dir(root())
}

#[test]
fn nav2_warehouse_scenario_checks_out() {
    let Some(shared) = shared() else {
        slipwatch::shared_data::report_skip("nav2_warehouse_scenario_checks_out");
        return;
    };
    // The fixture names its map as ../../../shared/… relative to itself, which is
    // right on CI; elsewhere lay the same shape out in a temporary folder.
    let fixture = root().join("tests/fixtures/nav2_warehouse.toml");
    let tmp = tempfile::tempdir().unwrap();
    let path = if root().join("../shared/maps/nav2").is_dir() {
        fixture
    } else {
        let dir = tmp.path().join("repo/tests/fixtures");
        std::fs::create_dir_all(&dir).unwrap();
        std::os::unix::fs::symlink(&shared, tmp.path().join("shared")).unwrap();
        let p = dir.join("nav2_warehouse.toml");
        std::fs::copy(&fixture, &p).unwrap();
        p
    };
    let out = check(&[&path]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("1006 × 1674 cells of 0.03 m (30.18 × 50.22 m), origin (-15.1, -25)"),
        "{stdout}"
    );
}

/// The library API the other commands use: all errors of a file at once, each
/// with file, key and line.
#[test]
fn validate_collects_every_error_with_file_key_and_line() {
    use slipwatch::scenario::validate::validate;
    use slipwatch::scenario::{LoadedScenario, Source};
    let text = r#"name = "many"
dt = 0.0
[map]
yaml = "shelves.yaml"
[robot]
mass = -8.0
[task]
start = [-3.0, 1.0, 0.0]
goal = [3.4, 5.0]
[floor]
friction = -1.0
[[floor.zone]]
shape = "rect"
min = [4.0, 1.0]
max = [3.0, 2.0]
radius = 2.0
friction = 0.1
[[fault]]
kind = "actuator"
start = 1.0
duration = 0.0
stuck = true
[filter]
particles = 0
[output]
every = 0
"#;
    let ls = LoadedScenario::from_text(
        PathBuf::from("many.toml"),
        Source::Dir(root().join("maps")),
        text.to_string(),
    )
    .unwrap();
    let errors = validate(&ls).unwrap_err();
    let keys: Vec<(&str, usize)> = errors
        .iter()
        .map(|e| {
            assert_eq!(e.file, Path::new("many.toml"));
            (e.key.as_deref().unwrap(), e.line.unwrap())
        })
        .collect();
    for want in [
        ("dt", 2),
        ("robot.mass", 6),
        ("task.start", 8),
        ("task.goal", 9),
        ("floor.friction", 11),
        ("floor.zone[0].radius", 16),
        ("floor.zone[0].max", 15),
        ("fault[0].duration", 21),
        ("fault[0].stuck", 22),
        ("filter.particles", 24),
        ("output.every", 26),
    ] {
        assert!(keys.contains(&want), "{want:?} not in {keys:?}");
    }
    assert_eq!(errors.len(), 11, "{errors:#?}");
}

#[test]
fn load_default_and_report_fields() {
    use slipwatch::scenario::validate::{load, validate};
    let ls = load(Path::new("default")).unwrap();
    let (world, report) = validate(&ls).unwrap();
    assert_eq!((report.map.width, report.map.height), (400, 240));
    assert_eq!(report.map.cells(), world.grid.values.len());
    assert!(report.map.free_fraction() > 0.5 && report.map.free_fraction() < 1.0);
    assert_eq!(report.zones.len(), 1);
    assert!((report.zones[0].area - (3.9 * 3.0 - 0.5 * 2.3 * 1.0)).abs() < 1e-9);
    assert_eq!(report.faults.len(), 1);
    assert!(report.start.clearance >= 0.22 && report.goal.clearance >= 0.22);
    let errs = load(Path::new("tests/fixtures/bad/does_not_exist.toml")).unwrap_err();
    assert_eq!(errs.len(), 1);
}

#[test]
fn slip_zone_files_are_checked_on_their_own() {
    let bin = env!("CARGO_BIN_EXE_slipwatch");
    let root = root();
    let ok = std::process::Command::new(bin)
        .arg("check")
        .arg(root.join("maps/spill.toml"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&ok.stdout);
    assert!(
        ok.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(
        stdout.contains("slip-zone file with 1 zone(s)") && stdout.contains("oil spill"),
        "{stdout}"
    );
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("zones.toml");
    std::fs::write(&bad, "[[zone]]\nshape = \"polygon\"\nfriction = -1\npoints = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]\n").unwrap();
    let out = std::process::Command::new(bin)
        .arg("check")
        .arg(&bad)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("zones.toml:3: key `zone[0].friction`"),
        "{stderr}"
    );
    assert!(
        stderr.contains("key `zone[0].points`: is self-intersecting"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"));
}

fn slipwatch(args: &[&str]) -> Output {
    bin()
        .args(args)
        .current_dir(root())
        .output()
        .expect("run slipwatch")
}

/// Issue 12 item 9: keys map_server ignores are accepted, with a warning at their line.
#[test]
fn unknown_map_yaml_keys_warn_at_their_line() {
    let out = check(&[Path::new("tests/fixtures/maps/extra_keys.yaml")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    for (line, key) in [
        (2, "map_id"),
        (4, "frame_id"),
        (8, "height_min"),
        (9, "height_max"),
    ] {
        let want = format!(
            "warning: tests/fixtures/maps/extra_keys.yaml:{line}: key `{key}`: unknown key, ignored"
        );
        assert!(stderr.contains(&want), "{want:?} not in\n{stderr}");
    }
    assert_eq!(stderr.matches("warning:").count(), 4, "{stderr}");
    assert!(stdout.contains("ok, map_server map"), "{stdout}");
    assert!(stdout.contains("400 × 240 cells of 0.05 m"), "{stdout}");
}

/// Items 10 and 14: quoted values read as map_server reads them; `check map.yaml`
/// summarises the map, the same grid as the unquoted YAML.
#[test]
fn quoted_map_yaml_gives_the_same_map() {
    let plain = check(&[Path::new("maps/shelves.yaml")]);
    let quoted = check(&[Path::new("tests/fixtures/maps/quoted.yaml")]);
    let (a, b) = (
        String::from_utf8_lossy(&plain.stdout),
        String::from_utf8_lossy(&quoted.stdout),
    );
    assert_eq!(plain.status.code(), Some(0), "{a}");
    assert_eq!(
        quoted.status.code(),
        Some(0),
        "{b}{}",
        String::from_utf8_lossy(&quoted.stderr)
    );
    let tail = |s: &str| s.lines().skip(2).collect::<Vec<_>>().join("\n");
    assert_eq!(tail(&a), tail(&b));
    assert!(a.contains("free ") && a.contains("occupied "), "{a}");
    assert!(quoted.stderr.is_empty());
}

/// Item 11: an origin yaw of float noise is treated as 0 with a warning, in a scenario too.
#[test]
fn tiny_origin_yaw_is_accepted_with_a_warning() {
    let out = check(&[Path::new("tests/fixtures/maps/tiny_yaw.toml")]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("tiny_yaw.yaml:3: key `origin`: yaw -1e-6 rad is treated as 0"),
        "{stderr}"
    );
}

/// Item 8: `run` refuses what `check` refuses, before allocating anything.
#[test]
fn run_refuses_absurd_sizes_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let out = slipwatch(&[
        "run",
        "tests/fixtures/bad/endless_duration.toml",
        "-o",
        out_dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("key `duration`") && stderr.contains("over the limit"));
    assert!(!out_dir.exists(), "nothing written for a refused run");
}

/// Items 8 and 14: usage errors exit 2; `--jobs` is capped with a message.
#[test]
fn usage_errors_and_job_cap() {
    let zero = slipwatch(&["sweep", "maps/default.toml", "--runs", "0"]);
    assert_eq!(zero.status.code(), Some(2), "{zero:?}");
    let zero_jobs = slipwatch(&["sweep", "maps/default.toml", "--jobs", "0"]);
    assert_eq!(zero_jobs.status.code(), Some(2), "{zero_jobs:?}");
    for extra in [["--runs", "5"], ["--jobs", "2"], ["--shard", "1/2"]] {
        let mut args = vec!["sweep", "merge", "a", "b", "-o", "merged"];
        args.extend(extra);
        let out = slipwatch(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {stderr}");
        assert!(
            stderr.contains("sweep merge takes only shard folders"),
            "{stderr}"
        );
    }
    let many = slipwatch(&[
        "test",
        "--jobs",
        "100000",
        "tests/fixtures/bad/does_not_exist.toml",
    ]);
    let stderr = String::from_utf8_lossy(&many.stderr);
    assert!(
        stderr.contains("warning: --jobs 100000 capped to"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Item 8: the summary states what a run costs.
#[test]
fn summary_states_the_cost() {
    let out = check(&[Path::new("maps/default.toml")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("cost    30000 substeps, 600000 particle updates, 600 frame files"),
        "{stdout}"
    );
}

/// Item 8: a run that would write very many frames is allowed (sweeps write none) but
/// `check` says so, naming the key to change.
#[test]
fn very_many_frames_warn() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.toml");
    let shelves = root().join("maps/shelves.yaml");
    std::fs::write(
        &path,
        format!(
            "name = \"long\"\nduration = 20000.0\n[map]\nyaml = {:?}\n[task]\n\
             start = [1.0, 1.0, 0.0]\ngoal = [18.0, 10.0]\n[[floor.zone]]\nname = \"a\\tb\"\n\
             shape = \"circle\"\ncenter = [5.0, 5.0]\nradius = 0.5\nfriction = 0.1\n",
            shelves.display().to_string()
        ),
    )
    .unwrap();
    let out = check(&[&path]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // The zone name's tab is a control character: refused like the scenario name's.
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("key `floor.zone[0].name`: must not contain control"),
        "{stderr}"
    );
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("a\\tb", "ab");
    std::fs::write(&path, text).unwrap();
    let out = check(&[&path]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("key `output.every`: `run` would write 200000 frame files"),
        "{stderr}"
    );
}

/// A start clear of the body but not of `planner.clearance`: the summary must not call it
/// free while the warning says planning fails, and the warning names `task.start`.
#[test]
fn a_start_inside_the_planners_clearance_is_not_called_free() {
    let dir = tempfile::tempdir().unwrap();
    let map = root().join("maps/shelves.yaml");
    let p = dir.path().join("tight.toml");
    std::fs::write(
        &p,
        format!(
            "name = \"tight\"\n[map]\nyaml = {map:?}\n[task]\nstart = [0.7, 1.0, 0.0]\n\
             goal = [18.0, 10.0]\n[planner]\nclearance = 0.5\n"
        ),
    )
    .unwrap();
    let out = check(&[&p]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        stderr.contains("key `task.start`: `run` would fail"),
        "{stderr}"
    );
    let start = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("start"))
        .unwrap();
    assert!(!start.contains(" free,"), "{start}");
    assert!(start.contains("not of the planner's footprint"), "{start}");
}

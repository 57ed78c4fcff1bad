//! `slipwatch check` end to end: every malformed fixture under
//! tests/fixtures/bad/ must exit 1 with a message naming the file and the key,
//! never panic; the shipped scenarios must check out with a summary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn check(args: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slipwatch"))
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
        "yaml_negative_resolution.toml",
        &["neg_res.yaml:3:", "key `resolution`"],
    ),
    (
        "yaml_typo.toml",
        &["typo.yaml:", "key `resolutoin`", "unknown field"],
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
    (
        "does_not_exist.toml",
        &["does_not_exist.toml", "cannot read file"],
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
    slipwatch::shared_data::nav2_maps(&root())?;
    slipwatch::shared_data::shared_dir(&root())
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
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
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

//! What a new user gets without tuning anything: the defaults find the ice a minimal
//! scenario puts across the route, `check` says what will run, and `slipwatch new`
//! writes a scenario that `check`, `run` and `test` take as written.

use crate::common::{nav2_maps, root, slipwatch_in};
use std::path::Path;
use std::process::Output;

fn ok(o: &Output, what: &str) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{what} failed:\n{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[derive(serde::Deserialize)]
struct Row {
    observable: Option<i64>,
    detection: Option<i64>,
    latency_observable: Option<i64>,
    false_alarm: u8,
    status: String,
}

/// A scenario of a map, a start, a goal and a 2 × 2.5 m ice sheet (μ = 0.01) across the
/// route, with no `[detector]` table: 200 runs must detect the ice whenever it became
/// observable, within 3 steps of that, and never raise a false alarm. The paper's
/// threshold detector (once the default) sees the same ice 5–9 steps late.
#[test]
fn defaults_detect_an_ice_sheet_on_a_minimal_scenario() {
    let out = tempfile::tempdir().unwrap();
    let scenario = root().join("tests/fixtures/minimal/ice.toml");
    let o = slipwatch_in(
        root(),
        &[
            "sweep",
            scenario.to_str().unwrap(),
            "--runs",
            "200",
            "-o",
            out.path().to_str().unwrap(),
        ],
    );
    ok(&o, "sweep");
    let mut reader = csv::Reader::from_path(out.path().join("runs.csv")).unwrap();
    let rows: Vec<Row> = reader.deserialize().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 200);
    assert!(rows.iter().all(|r| r.status == "ok"));
    assert_eq!(
        rows.iter().map(|r| r.false_alarm as usize).sum::<usize>(),
        0
    );
    let observable: Vec<&Row> = rows.iter().filter(|r| r.observable.is_some()).collect();
    assert!(observable.len() >= 190, "{} observable", observable.len());
    let prompt = observable
        .iter()
        .filter(|r| r.detection.is_some() && r.latency_observable.is_some_and(|l| l <= 3))
        .count();
    assert!(
        prompt as f64 >= 0.99 * observable.len() as f64,
        "{prompt} of {} observable ice encounters detected within 3 steps",
        observable.len()
    );
}

#[test]
fn check_prints_the_detector_the_policy_and_the_defaults_it_filled_in() {
    let o = slipwatch_in(root(), &["check", "tests/fixtures/minimal/ice.toml"]);
    let text = ok(&o, "check");
    assert!(text.contains("detect  cusum: "), "{text}");
    assert!(text.contains("on_fault = \"halt\" (default)"), "{text}");
    assert!(text.contains("[filter] "), "{text}");
    assert!(text.contains("particles = 1000"), "{text}");
    // Written keys are not listed as defaults.
    assert!(!text.contains("seed = "), "{text}");
}

#[test]
fn a_kind_specific_detector_key_without_kind_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(root().join("tests/fixtures/minimal/ice.toml")).unwrap();
    let maps = root().join("maps");
    let text = src
        .replace("../../../maps", maps.to_str().unwrap())
        .replace(
            "\"ice_zones.toml\"",
            &format!("{:?}", root().join("tests/fixtures/minimal/ice_zones.toml")),
        )
        + "\n[detector]\nthreshold = 2.0\n";
    let file = dir.path().join("paper.toml");
    std::fs::write(&file, text).unwrap();
    let o = slipwatch_in(dir.path(), &["check", "paper.toml"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("key `detector.threshold`"), "{err}");
    assert!(
        err.contains("\"cusum\"") && err.contains("\"threshold\""),
        "{err}"
    );
    // With the kind written beside it, the paper's detector runs.
    let fixed = std::fs::read_to_string(&file)
        .unwrap()
        .replace("[detector]\n", "[detector]\nkind = \"threshold\"\n");
    std::fs::write(&file, fixed).unwrap();
    let text = ok(&slipwatch_in(dir.path(), &["check", "paper.toml"]), "check");
    assert!(
        text.contains("threshold: |estimate - camera pose| > 2 m"),
        "{text}"
    );
}

#[test]
fn the_run_summary_and_its_text_agree_on_the_policy_and_carry_the_version() {
    let dir = tempfile::tempdir().unwrap();
    let o = slipwatch_in(
        root(),
        &[
            "run",
            "tests/fixtures/minimal/ice.toml",
            "--frames",
            "none",
            "-o",
            dir.path().to_str().unwrap(),
        ],
    );
    let text = ok(&o, "run");
    assert!(text.contains("on_fault halt"), "{text}");
    assert!(!text.contains("halt true"), "{text}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["on_fault"], "halt");
    assert_eq!(summary["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(summary["detection"]["detector"], "cusum");
}

/// `new` into an empty folder, then `check`, `run` and `test` on what it wrote.
fn new_then_use(work: &Path, name: &str, map: Option<&Path>) {
    let mut args = vec!["new", name];
    let map_s;
    if let Some(m) = map {
        map_s = m.to_str().unwrap().to_string();
        args.extend(["--map", &map_s]);
    }
    ok(&slipwatch_in(work, &args), "new");
    let scenario = format!("{name}/scenario.toml");
    let text = std::fs::read_to_string(work.join(&scenario)).unwrap();
    assert!(text.contains("[expect]\ndetected = true"), "{text}");
    assert!(
        !text.contains("[detector]\n"),
        "the defaults are left to the defaults"
    );
    ok(&slipwatch_in(work, &["check", &scenario]), "check");
    let out = format!("{name}-out");
    let run = ok(
        &slipwatch_in(work, &["run", &scenario, "--frames", "none", "-o", &out]),
        "run",
    );
    assert!(run.contains("detected step"), "{run}");
    let test = ok(&slipwatch_in(work, &["test", name]), "test");
    assert!(test.contains("1 passed, 0 failed, 1 skipped"), "{test}");
    assert!(
        test.contains("zones.toml: a slip-zone file (checked)"),
        "{test}"
    );
    // A second `new` of the same name leaves the first alone.
    let again = slipwatch_in(work, &args);
    assert_eq!(again.status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(work.join(&scenario)).unwrap(), text);
}

#[test]
fn new_writes_a_scenario_that_check_run_and_test_accept() {
    let work = tempfile::tempdir().unwrap();
    new_then_use(work.path(), "first", None);
    let mut names: Vec<String> = std::fs::read_dir(work.path().join("first"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["map.pgm", "map.yaml", "scenario.toml", "zones.toml"]
    );
    // A broken zone file in a test folder fails the folder, as `check` refuses it.
    let zones = work.path().join("first/zones.toml");
    let text = std::fs::read_to_string(&zones).unwrap();
    std::fs::write(&zones, text.replace("friction = 0.01", "friction = -1.0")).unwrap();
    let o = slipwatch_in(work.path(), &["test", "first"]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn new_with_a_nav2_map() {
    let Some(nav2) = nav2_maps() else {
        slipwatch::shared_data::report_skip("new_with_a_nav2_map");
        return;
    };
    let work = tempfile::tempdir().unwrap();
    for map in ["depot", "tb3_sandbox"] {
        std::fs::copy(
            nav2.join(format!("{map}.yaml")),
            work.path().join(format!("{map}.yaml")),
        )
        .unwrap();
        std::fs::copy(
            nav2.join(format!("{map}.pgm")),
            work.path().join(format!("{map}.pgm")),
        )
        .unwrap();
        new_then_use(
            work.path(),
            &format!("on_{map}"),
            Some(Path::new(&format!("{map}.yaml"))),
        );
    }
}

#[test]
fn check_warns_when_the_duration_cannot_reach_the_goal() {
    let work = tempfile::tempdir().unwrap();
    ok(&slipwatch_in(work.path(), &["new", "room"]), "new");
    let file = work.path().join("room/scenario.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let short: String = text
        .lines()
        .map(|l| {
            if l.starts_with("duration = ") {
                "duration = 10.0"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&file, short).unwrap();
    let o = slipwatch_in(work.path(), &["check", "room/scenario.toml"]);
    ok(&o, "check");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("key `duration`: 10 s ends the run before the goal"),
        "{err}"
    );
    // The file as `new` wrote it draws no such warning.
    std::fs::write(&file, text).unwrap();
    let o = slipwatch_in(work.path(), &["check", "room/scenario.toml"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"));
}

/// A floor that cannot give the task's acceleration slips everywhere: `check` says so
/// (a μ = 0 floor is ice everywhere, scored against itself, not a fault).
#[test]
fn check_warns_when_the_floor_has_no_traction() {
    let work = tempfile::tempdir().unwrap();
    ok(&slipwatch_in(work.path(), &["new", "rink"]), "new");
    let file = work.path().join("rink/scenario.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let ice = text.replace("[floor]\n", "[floor]\nfriction = 0.0\n");
    assert_ne!(ice, text, "the starter scenario has a [floor] table");
    std::fs::write(&file, ice).unwrap();
    let o = slipwatch_in(work.path(), &["check", "rink/scenario.toml"]);
    ok(&o, "check");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("key `floor.friction`: 0 gives at most 0.000 m/s² of traction"),
        "{err}"
    );
}

/// `assets/*.schema.json` are what `slipwatch schema` prints (regenerate with
/// `slipwatch schema scenario > assets/scenario.schema.json`, and `zones`).
#[test]
fn committed_json_schemas_are_the_generated_ones() {
    for (which, file) in [
        ("scenario", "assets/scenario.schema.json"),
        ("zones", "assets/zones.schema.json"),
    ] {
        let printed = ok(&slipwatch_in(root(), &["schema", which]), "schema");
        let committed = std::fs::read_to_string(root().join(file)).unwrap();
        assert!(
            printed == committed,
            "{file} is stale: regenerate it with `slipwatch schema {which} > {file}`"
        );
        let doc: serde_json::Value = serde_json::from_str(&printed).unwrap();
        assert_eq!(
            doc["additionalProperties"], false,
            "unknown keys are refused"
        );
    }
}

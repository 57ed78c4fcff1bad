//! `[detector] on_fault`: the same ice sheet across the route under each policy.
//! `replan` brakes, learns the patch, plans around it and reaches the goal;
//! `halt` stops for good at the first detection (the paper).

use crate::common::{bin, nav2_maps, root};
use serde_json::Value;
use std::path::Path;

fn run(dir: &Path, policy: &str) -> Value {
    let map = root().join("maps/office.yaml");
    let text = format!(
        "name = \"office-ice-{policy}\"\nseed = 3\nduration = 90.0\n\n[map]\nyaml = {map:?}\n\n\
         [task]\nstart = [1.0, 1.0, 0.0]\ngoal = [14.5, 4.0]\n\n\
         [[floor.zone]]\nname = \"ice\"\nshape = \"rect\"\nmin = [6.0, 0.5]\nmax = [8.0, 3.5]\nfriction = 0.02\n\n\
         [detector]\nkind = \"cusum\"\non_fault = \"{policy}\"\n"
    );
    run_text(dir, policy, &text)
}

/// Run scenario `text` (as `name.toml` in `dir`) through the CLI; its summary.json.
fn run_text(dir: &Path, name: &str, text: &str) -> Value {
    let sc = dir.join(format!("{name}.toml"));
    std::fs::write(&sc, text).unwrap();
    let out = dir.join(name);
    let o = bin()
        .arg("run")
        .arg(&sc)
        .arg("-o")
        .arg(&out)
        .args(["--frames", "none"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("trajectory.png").is_file());
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn kinds(s: &Value) -> Vec<String> {
    s["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["kind"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn replanning_routes_around_the_ice_and_reaches_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(dir.path(), "replan");
    let k = kinds(&s);
    println!("events: {k:?}");
    assert_eq!(s["on_fault"], "replan");
    assert!(!s["detection"].is_null(), "the ice is detected");
    assert_eq!(s["false_alarm"], false);
    assert_eq!(s["goal_reached"], true, "{:#}", s["events"]);
    assert_eq!(s["collisions"], 0);
    let replans = s["replans"].as_u64().unwrap();
    assert!(replans >= 1);
    assert_eq!(
        k.iter().filter(|e| *e == "replanned").count() as u64,
        replans
    );
    // Every replan is preceded by a detection and followed by driving on.
    let first = k.iter().position(|e| e == "detected").unwrap();
    let plan = k.iter().position(|e| e == "replanned").unwrap();
    let resume = k.iter().position(|e| e == "resumed").unwrap();
    assert!(first < plan && plan < resume, "{k:?}");
    assert!(!k.contains(&"gave_up".to_string()));
}

#[test]
fn halting_stops_at_the_first_detection() {
    let dir = tempfile::tempdir().unwrap();
    let s = run(dir.path(), "halt");
    // After the halt the filter may re-lock onto the camera; nothing else happens.
    let k = kinds(&s);
    assert_eq!(k[..2], ["detected", "halted"], "{k:?}");
    assert!(k[2..].iter().all(|e| e == "relocked"), "{k:?}");
    assert_eq!(s["goal_reached"], false);
    assert_eq!(s["halted"], true);
    assert_eq!(s["replans"], 0);
}

#[test]
fn an_endogenous_fault_stops_the_robot_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let map = root().join("maps/office.yaml");
    // A weak left motor on a clean floor: planning around a place cannot help.
    let text = format!(
        "name = \"office-weak-motor\"\nseed = 3\nduration = 40.0\n\n[map]\nyaml = {map:?}\n\n\
         [task]\nstart = [1.0, 1.0, 0.0]\ngoal = [14.5, 4.0]\n\n\
         [[fault]]\nkind = \"actuator\"\nwheel = \"left\"\nstart = 8.0\nduration = 30.0\ntorque_gain = 0.1\n\n\
         [detector]\nkind = \"cusum\"\non_fault = \"replan\"\n"
    );
    let s = run_text(dir.path(), "motor", &text);
    let k = kinds(&s);
    assert_eq!(k, ["detected", "diagnosed", "halted"], "{:#}", s["events"]);
    assert_eq!(s["detection"]["diagnosis"]["kind"], "actuator");
    assert_eq!(s["detection"]["diagnosis"]["exogenous"], false);
    assert_eq!(s["replans"], 0);
    assert_eq!(s["goal_reached"], false);
    let why = s["events"][2]["detail"].as_str().unwrap();
    assert!(why.contains("endogenous"), "{why}");
}

/// Runs 14 and 95 of the replanning study (`maps/studies/replan.toml`, point 1 =
/// `replan`) drove past the shelf corner at (15.8, 3.0) right after leaving a learned
/// zone and touched it: the way out ended 14 cm short of the new route's first
/// pivot and the robot turned while still driving towards it, cutting the corner by
/// 4 cm. Now it reaches the goal and keeps at least 3 cm between chassis and wall
/// (of the route's 5 cm clearance) in the whole run.
#[test]
fn replanned_routes_keep_their_clearance_past_the_shelf_corner() {
    use slipwatch::run::{LoopOptions, simulate};
    use slipwatch::scenario::validate;
    use slipwatch::sweep::{grid, monte_carlo, zones};
    let study = root().join("maps/studies/replan.toml");
    let ls = validate::load(&study).unwrap();
    let (world, _) = validate::validate(&ls).unwrap();
    let points = grid::points(&ls, &world).unwrap();
    let point = &points[1];
    assert_eq!(
        point.scenario.scenario.detector.on_fault,
        Some(slipwatch::scenario::OnFault::Replan)
    );
    for run in [14, 95] {
        let s = monte_carlo::run_scenario(&point.scenario.scenario, run);
        let path = slipwatch::plan::plan(&s, &point.world).unwrap().path;
        let drawn = zones::draw(
            &s,
            &point.world,
            s.sweep.zones.as_ref().unwrap(),
            &path,
            s.seed,
        )
        .unwrap();
        let w = zones::with_zones(&point.world, &drawn);
        let data = simulate(&s, &w, &LoopOptions::default()).unwrap();
        assert!(
            data.summary.replans >= 2,
            "run {run}: {}",
            data.summary.text()
        );
        assert!(
            data.summary.goal_reached,
            "run {run}: {}",
            data.summary.text()
        );
        assert_eq!(data.summary.collisions, 0, "run {run}");
        let gap = data
            .rows
            .iter()
            .map(|r| w.clearance(r.true_pose[0], r.true_pose[1], 1.0) - s.robot.radius)
            .fold(f64::INFINITY, f64::min);
        assert!(gap >= 0.03, "run {run}: {gap:.3} m from a wall");
    }
}

/// Issue 27: on the Nav2 TurtleBot3 sandbox (`maps/studies/replan_tb3.toml`), runs 130 and
/// 141 led their replanned route with the planner's bare-disc way out along a wall and came
/// within 1.1 cm of it (a wall contact) with an accurate estimate. Now they reach the goal
/// with no contact, and outside fault windows the chassis keeps at least 2 cm (of 5).
#[test]
fn replanned_routes_keep_their_clearance_on_the_turtlebot3_sandbox() {
    use slipwatch::run::{LoopOptions, simulate};
    use slipwatch::scenario::validate;
    use slipwatch::sweep::{monte_carlo, stats, zones};
    let root = root();
    if nav2_maps().is_none() {
        slipwatch::shared_data::report_skip("the TurtleBot3 sandbox replan runs");
        return;
    }
    let ls = validate::load(&root.join("maps/studies/replan_tb3.toml")).unwrap();
    let (world, _) = validate::validate(&ls).unwrap();
    for run in [130, 141] {
        let s = monte_carlo::run_scenario(&ls.scenario, run);
        let path = slipwatch::plan::plan(&s, &world).unwrap().path;
        let drawn =
            zones::draw(&s, &world, s.sweep.zones.as_ref().unwrap(), &path, s.seed).unwrap();
        let w = zones::with_zones(&world, &drawn);
        let data = simulate(&s, &w, &LoopOptions::default()).unwrap();
        assert!(
            data.summary.replans >= 1,
            "run {run}: {}",
            data.summary.text()
        );
        assert!(
            data.summary.goal_reached,
            "run {run}: {}",
            data.summary.text()
        );
        assert_eq!(data.summary.collisions, 0, "run {run}");
        let gap = stats::min_wall_distance(&data.rows, &w, s.robot.radius).unwrap();
        assert!(gap >= 0.02, "run {run}: {gap:.3} m from a wall");
    }
}

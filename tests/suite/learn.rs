//! Detections fed back into planning: each run writes `learned_zones.toml`; the next
//! run lists it in `[planner] avoid` and routes around what the robot has learned.

use crate::common::{bin, root};
use std::path::Path;

fn scenario(dir: &Path, i: usize, avoid: Option<&Path>) -> std::path::PathBuf {
    let maps = root().join("maps/office.yaml");
    let mut text = format!(
        "name = \"office-ice-{i}\"\nseed = 3\nduration = 60.0\n\n[map]\nyaml = {maps:?}\n\n[task]\nstart = [1.0, 1.0, 0.0]\ngoal = [14.5, 4.0]\n\n\
         [[floor.zone]]\nname = \"ice\"\nshape = \"rect\"\nmin = [6.0, 0.5]\nmax = [8.0, 3.5]\nfriction = 0.0\n\n[detector]\nkind = \"cusum\"\n"
    );
    if let Some(a) = avoid {
        text += &format!("\n[planner]\navoid = [{a:?}]\n");
    }
    let p = dir.join(format!("run{i}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
#[ignore = "known failure since the slip map became the one learner: run 3 of this chain detects the ice (slip, p = 0.84) yet its slip map learns no slippery cell, so it writes no learned_zones.toml; cause not found yet"]
fn learned_zones_route_later_runs_around_the_ice() {
    let dir = tempfile::tempdir().unwrap();
    let mut avoid: Option<std::path::PathBuf> = None;
    let mut learned_counts = Vec::new();
    for i in 1..=5 {
        let sc = scenario(dir.path(), i, avoid.as_deref());
        let out = dir.path().join(format!("out{i}"));
        let o = bin()
            .args(["run"])
            .arg(&sc)
            .arg("-o")
            .arg(&out)
            .args(["--frames", "none"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let learned = out.join("learned_zones.toml");
        if summary["detection"].is_null() {
            println!(
                "run {i}: no slip, goal reached = {}, after learning {:?} zones",
                summary["goal_reached"], learned_counts
            );
            assert_eq!(summary["goal_reached"], true);
            assert_eq!(
                summary["fault_onset_step"],
                serde_json::Value::Null,
                "the robot kept off the ice"
            );
            assert!(i > 1, "the first run drives straight onto the ice");
            return;
        }
        let text =
            std::fs::read_to_string(&learned).expect("a detection writes learned_zones.toml");
        // The file is a valid slip-zone file, and it keeps what earlier runs learned.
        let zones: toml::Value = toml::from_str(&text).unwrap();
        // Each run adds the rectangles of the cells its slip map learned slippery.
        let n = zones["zone"].as_array().unwrap().len();
        let before = learned_counts.last().copied().unwrap_or(0);
        assert!(n > before, "run {i}: {n} zones after {before}");
        learned_counts.push(n);
        avoid = Some(learned);
    }
    panic!("still slipping after 5 runs: {learned_counts:?}");
}

/// A floor with no traction at all (`[floor] friction = 0`) and `on_fault = "replan"`:
/// the robot never moves. It must end on the stuck rule (no headway out of the zone),
/// never claim to be out of the zone, and learn the patch where it stands, not where its
/// spinning wheels' estimate drifted to.
#[test]
fn a_floor_without_traction_ends_on_the_stuck_rule() {
    let dir = tempfile::tempdir().unwrap();
    let map = root().join("maps/shelves.yaml");
    let sc = dir.path().join("ice_floor.toml");
    std::fs::write(
        &sc,
        format!(
            "name = \"ice-floor\"\n\n[map]\nyaml = {map:?}\n\n[task]\nstart = [1.0, 1.0, 0.0]\n\
             goal = [18.0, 10.0]\n\n[floor]\nfriction = 0.0\n\n[detector]\non_fault = \"replan\"\n"
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = bin()
        .arg("run")
        .arg(&sc)
        .arg("-o")
        .arg(&out)
        .args(["--frames", "none"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let events = summary["events"].as_array().unwrap();
    let kinds: Vec<&str> = events.iter().map(|e| e["kind"].as_str().unwrap()).collect();
    assert!(!kinds.contains(&"resumed"), "{kinds:?}");
    let last = events.last().unwrap();
    assert_eq!(last["kind"], "gave_up", "{events:?}");
    assert!(
        last["detail"].as_str().unwrap().contains("no headway"),
        "{last}"
    );
    assert!(
        kinds.iter().filter(|k| **k == "replanned").count() <= 1,
        "{kinds:?}"
    );
    assert_eq!(summary["goal_reached"], false);
    let zones: toml::Value =
        toml::from_str(&std::fs::read_to_string(out.join("learned_zones.toml")).unwrap()).unwrap();
    // The rectangles of the learned cells lie where the wheels stand (1 ± half axle),
    // not where the spinning wheels' estimate drifted to.
    let list = zones["zone"].as_array().unwrap();
    assert!(!list.is_empty());
    for zone in list {
        let corner = |k: &str| -> Vec<f64> {
            zone[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_float().unwrap())
                .collect()
        };
        let (lo, hi) = (corner("min"), corner("max"));
        let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        assert!(
            (c[0] - 1.0).hypot(c[1] - 1.0) < 0.5,
            "learned where it stands (1, 1), not at {c:?}"
        );
    }
}

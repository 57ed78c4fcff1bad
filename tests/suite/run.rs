//! End-to-end runs of the step loop: the default scenario, determinism, outputs,
//! and detector performance over seeds (a fast 10-seed variant; the 100-seed
//! acceptance check is `#[ignore]`d: `cargo test --release -- --ignored`).

use crate::common::bin;
use slipwatch::run::{LoopOptions, simulate};
use slipwatch::scenario::{LoadedScenario, Scenario, validate};
use slipwatch::sweep::monte_carlo::run_scenario;
use slipwatch::world::World;

fn default() -> (Scenario, World) {
    let ls = LoadedScenario::embedded_default();
    let (world, _) = validate::validate(&ls).expect("default scenario is valid");
    (ls.scenario, world)
}

#[test]
fn default_scenario_detects_its_fault_quickly_and_tracks_well() {
    let (s, world) = default();
    let d = simulate(&s, &world, &LoopOptions::default()).unwrap();
    let sm = &d.summary;
    println!("{}", sm.text());
    assert!(
        sm.fault_onset_step.is_some(),
        "the default scenario has a fault"
    );
    let det = sm
        .detection
        .as_ref()
        .expect("the default scenario's fault is detected");
    assert!(!sm.false_alarm && !sm.missed);
    let latency = det.latency_steps.unwrap();
    assert!((0..=3).contains(&latency), "latency {latency} steps");
    assert!(sm.halted);
    assert!(
        sm.error.mean_nominal_m <= 0.03,
        "mean nominal error {}",
        sm.error.mean_nominal_m
    );
    assert_eq!(sm.collisions, 0);
}

#[test]
fn same_seed_same_outputs_bit_for_bit() {
    let (s, world) = default();
    let a = simulate(&s, &world, &LoopOptions::default()).unwrap();
    let b = simulate(&s, &world, &LoopOptions::default()).unwrap();
    assert_eq!(
        slipwatch::run::trace::to_csv(&a.rows),
        slipwatch::run::trace::to_csv(&b.rows)
    );
    assert_eq!(
        serde_json::to_string(&a.summary).unwrap(),
        serde_json::to_string(&b.summary).unwrap()
    );
    let mut s2 = s.clone();
    s2.seed += 1;
    let c = simulate(&s2, &world, &LoopOptions::default()).unwrap();
    assert_ne!(
        slipwatch::run::trace::to_csv(&a.rows),
        slipwatch::run::trace::to_csv(&c.rows)
    );
}

#[test]
fn cli_run_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["run", "-o"])
        .arg(dir.path())
        .args(["--frames", "both"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("detected step"), "{stdout}");
    for f in [
        "summary.json",
        "trace.csv",
        "error.png",
        "trajectory.png",
        "roadmap.png",
        "frames/index.csv",
    ] {
        assert!(
            dir.path().join(f).metadata().is_ok_and(|m| m.len() > 0),
            "missing {f}"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    for key in [
        "scenario",
        "seed",
        "dt",
        "steps",
        "faults",
        "fault_onset_step",
        "observable_step",
        "detection",
        "false_alarm",
        "missed",
        "goal_reached",
        "halted",
        "collisions",
        "error",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert!(summary["detection"]["latency_observable_steps"].is_i64());
    let trace = std::fs::read_to_string(dir.path().join("trace.csv")).unwrap();
    assert!(trace.starts_with(
        "step,t,true_x,true_y,true_theta,meas_x,meas_y,meas_theta,est_x,est_y,est_theta,error,n_eff,score,fault_active,fault_detected,enc_left,enc_right,cmd_left,cmd_right"
    ));
    assert_eq!(
        trace.lines().count(),
        summary["steps"].as_u64().unwrap() as usize + 1
    );
    let frames = std::fs::read_dir(dir.path().join("frames"))
        .unwrap()
        .count();
    assert!(frames > 10, "{frames} frames");
    assert!(
        dir.path().join("frames/camera_00000.png").exists()
            && dir.path().join("frames/view_00000.png").exists()
    );
}

/// Detector performance over `n` sweep runs of the default scenario: faults drawn per run
/// from its `[sweep]` table (slip on both wheels, μ = 0, onset 5–25 s while the robot drives).
fn seeds(n: u64, faults: bool) -> Vec<slipwatch::run::Summary> {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.sweep.fault_free_fraction = if faults { 0.0 } else { 1.0 };
    if !faults {
        // A clean floor too: no run may alarm.
        ls.scenario.floor.zones.clear();
    }
    let (world, _) = validate::validate(&ls).expect("valid");
    (0..n)
        .map(|i| {
            let s = run_scenario(&ls.scenario, i);
            simulate(&s, &world, &LoopOptions::default())
                .unwrap()
                .summary
        })
        .collect()
}

fn median(mut v: Vec<i64>) -> i64 {
    v.sort();
    v[v.len() / 2]
}

fn check_seeds(n: u64) {
    let faulty = seeds(n, true);
    let mut lat = Vec::new();
    let mut lat_obs = Vec::new();
    for (i, s) in faulty.iter().enumerate() {
        assert!(!s.false_alarm, "run {i}: false alarm\n{}", s.text());
        if s.observable_step.is_some() {
            let d = s
                .detection
                .as_ref()
                .unwrap_or_else(|| panic!("run {i}: observable fault missed\n{}", s.text()));
            lat.push(d.latency_steps.unwrap());
            lat_obs.push(d.latency_observable_steps.unwrap());
        }
    }
    assert!(!lat.is_empty());
    let (m, mo) = (median(lat.clone()), median(lat_obs.clone()));
    println!(
        "{n} faulty runs: {} observable; median latency {m} steps, {mo} after observable",
        lat.len()
    );
    assert!(
        m <= 3 && mo <= 2,
        "median latency {m}, after observable {mo}"
    );
    for (i, s) in seeds(n, false).iter().enumerate() {
        assert!(
            s.detection.is_none(),
            "fault-free run {i} alarmed\n{}",
            s.text()
        );
    }
}

#[test]
fn detector_over_ten_seeds() {
    check_seeds(10);
}

#[test]
#[ignore = "100 + 100 runs; run with --ignored"]
fn detector_over_hundred_seeds() {
    check_seeds(100);
}

/// Distance from `p` to the polyline `path`.
fn distance_to_path(path: &[[f64; 2]], p: [f64; 2]) -> f64 {
    path.windows(2)
        .map(|s| {
            let (a, b) = (s[0], s[1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn fault_free_default_route_reaches_the_goal_in_the_simulator() {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.faults.clear();
    ls.scenario.floor.zones.clear();
    let (world, _) = validate::validate(&ls).unwrap();
    let d = simulate(&ls.scenario, &world, &LoopOptions::default()).unwrap();
    let sm = &d.summary;
    assert!(sm.goal_reached, "{}", sm.text());
    assert_eq!(sm.collisions, 0);
    assert!(sm.detection.is_none());
    let xte: Vec<f64> = d
        .rows
        .iter()
        .map(|r| distance_to_path(&d.plan.path, [r.true_pose[0], r.true_pose[1]]))
        .collect();
    let mean = xte.iter().sum::<f64>() / xte.len() as f64;
    let max = xte.iter().copied().fold(0.0, f64::max);
    println!(
        "fault-free default route in rapier: goal reached at {:.1} s over a {:.2} m path; cross-track error mean {:.4} m, max {:.4} m",
        sm.time_s, d.plan.length, mean, max
    );
    assert!(
        mean < 0.02 && max < 0.08,
        "cross-track mean {mean}, max {max}"
    );
    let goal = ls.scenario.task.goal;
    let last = d.rows.last().unwrap().true_pose;
    assert!((last[0] - goal[0]).hypot(last[1] - goal[1]) <= ls.scenario.task.goal_tolerance);
}

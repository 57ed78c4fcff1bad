//! `slipwatch replay`: a simulated run's own sensor streams, replayed, give the run's
//! detection and diagnosis; bad logs get errors naming file, line and column.

use slipwatch::replay::{csv_log, replay};
use slipwatch::run::{LoopOptions, RunData, simulate};
use slipwatch::scenario::{CameraParams, LoadedScenario, Scenario, validate};
use slipwatch::world::World;
use std::path::Path;

fn setup(camera: CameraParams) -> (Scenario, World) {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.camera = camera;
    let (world, _) = validate::validate(&ls).expect("valid");
    (ls.scenario, world)
}

fn run(s: &Scenario, w: &World) -> RunData {
    let opts = LoopOptions {
        sensors: true,
        ..LoopOptions::default()
    };
    simulate(s, w, &opts).expect("run")
}

fn assert_same_detection(run: &RunData, back: &RunData) {
    let (a, b) = (&run.summary, &back.summary);
    let (da, db) = (
        a.detection.as_ref().expect("run detects"),
        b.detection.as_ref().expect("replay detects"),
    );
    assert_eq!(da.step, db.step);
    assert_eq!(
        serde_json::to_string(&da.diagnosis).unwrap(),
        serde_json::to_string(&db.diagnosis).unwrap()
    );
    assert_eq!(a.fault_onset_step, b.fault_onset_step);
    assert_eq!((a.false_alarm, a.missed), (b.false_alarm, b.missed));
    // The robot's stages saw the same streams: the same estimates, bit for bit.
    assert_eq!(run.rows.len(), back.rows.len());
    for (x, y) in run.rows.iter().zip(&back.rows) {
        assert_eq!(
            (x.est, x.score, x.meas),
            (y.est, y.score, y.meas),
            "step {}",
            x.step
        );
    }
}

#[test]
fn a_runs_own_sensor_csv_replays_to_the_same_detection_and_diagnosis() {
    for camera in [
        CameraParams::default(),
        CameraParams {
            rate: Some(5.0),
            latency: 0.2,
            latency_jitter: 0.1,
            ..CameraParams::default()
        },
    ] {
        let (s, w) = setup(camera);
        let a = run(&s, &w);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sensors.csv");
        std::fs::write(&path, csv_log::to_csv(&a.sensors).unwrap()).unwrap();
        let log = csv_log::read(&path).unwrap();
        assert_eq!(log.len(), a.rows.len());
        let b = replay(&s, &w, log, &LoopOptions::default()).unwrap();
        assert_same_detection(&a, &b);
    }
}

#[test]
fn the_cli_replays_a_log_the_cli_wrote() {
    let bin = env!("CARGO_BIN_EXE_slipwatch");
    let dir = tempfile::tempdir().unwrap();
    let (ran, back) = (dir.path().join("run"), dir.path().join("replay"));
    let ok = std::process::Command::new(bin)
        .args(["run", "--frames", "none", "--log", "sensors", "-o"])
        .arg(&ran)
        .status()
        .unwrap();
    assert!(ok.success());
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/default.toml");
    let out = std::process::Command::new(bin)
        .arg("replay")
        .arg(ran.join("sensors.csv"))
        .arg("--scenario")
        .arg(&scenario)
        .arg("-o")
        .arg(&back)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()
    };
    let (a, b) = (json(&ran), json(&back));
    assert_eq!(a["detection"]["step"], b["detection"]["step"]);
    assert_eq!(a["detection"]["diagnosis"], b["detection"]["diagnosis"]);
    for f in ["trace.csv", "error.png", "trajectory.png"] {
        assert!(back.join(f).exists(), "{f}");
    }
}

fn parse_err(text: &str) -> String {
    csv_log::parse(Path::new("robot.csv"), text.as_bytes()).unwrap_err()
}

#[test]
fn bad_logs_name_the_file_the_line_and_the_column() {
    let head = "t,enc_left,enc_right,cmd_left,cmd_right";
    let e = parse_err("t,enc_left,cmd_left,cmd_right\n0.1,0,0,0\n");
    assert!(
        e.contains("robot.csv: line 1") && e.contains("missing column `enc_right`"),
        "{e}"
    );
    let e = parse_err(&format!("{head}\n0.1,0,0,0,0\n0.2,0,0,0,0\n0.15,0,0,0,0\n"));
    assert!(
        e.contains("robot.csv: line 4, column `t`") && e.contains("backwards"),
        "{e}"
    );
    let e = parse_err(&format!("{head}\n0.1,0,NaN,0,0\n"));
    assert!(
        e.contains("robot.csv: line 2, column `enc_right`") && e.contains("finite"),
        "{e}"
    );
    let e = parse_err(&format!("{head}\n0.1,0,x,0,0\n"));
    assert!(
        e.contains("line 2, column `enc_right`") && e.contains("not a number"),
        "{e}"
    );
    let e = parse_err(&format!("{head},cam_x,cam_y\n0.1,0,0,0,0,1,1\n"));
    assert!(e.contains("missing column `cam_theta`"), "{e}");
    let cam = "cam_x,cam_y,cam_theta,cam_cov_xx,cam_cov_xy,cam_cov_xtheta,cam_cov_yy,cam_cov_ytheta,cam_cov_thetatheta";
    let e = parse_err(&format!(
        "{head},{cam}\n0.1,0,0,0,0,1,1,0,1e-6,0,0,1e-6,0,\n"
    ));
    assert!(e.contains("line 2, column `cam_cov_thetatheta`"), "{e}");
    let e = parse_err(&format!("{head},fault\n0.1,0,0,0,0,maybe\n"));
    assert!(e.contains("line 2, column `fault`"), "{e}");
    let ok = csv_log::parse(
        Path::new("robot.csv"),
        format!(
            "{head},{cam},fault\n0.1,0,0,0,0,,,,,,,,,,1\n0.2,1,1,1,1,1,1,0,1e-6,0,0,1e-6,0,1e-5,0\n"
        )
        .as_bytes(),
    )
    .unwrap();
    assert!(ok[0].camera.is_none() && ok[0].fault && ok[1].camera.is_some() && !ok[1].fault);
    let missing = slipwatch::replay::read_log(
        Path::new("/nonexistent/robot.csv"),
        &slipwatch::replay::Topics::default(),
        0.1,
    )
    .unwrap_err();
    assert!(missing.contains("/nonexistent/robot.csv"), "{missing}");
}

#[test]
fn a_runs_own_streams_as_a_ros2_mcap_replay_to_the_same_detection_and_diagnosis() {
    use slipwatch::replay::{Topics, mcap_log};
    let (s, w) = setup(CameraParams::default());
    let a = run(&s, &w);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.mcap");
    let topics = Topics::default();
    std::fs::write(&path, mcap_log::to_mcap(&a.sensors, &topics).unwrap()).unwrap();
    let log = mcap_log::read(&path, &topics, s.dt).unwrap();
    assert_eq!(log.len(), a.sensors.len());
    // CDR carries f64 exactly; the heading goes through a quaternion (last-bit rounding).
    for (x, y) in a.sensors.iter().zip(&log) {
        assert_eq!(
            (x.sensed.encoders, x.sensed.effort, x.command),
            (y.sensed.encoders, y.sensed.effort, y.command)
        );
        assert_eq!(x.camera.is_some(), y.camera.is_some());
        if let (Some(p), Some(q)) = (x.camera, y.camera) {
            assert_eq!((p.pose.x, p.pose.y, p.cov), (q.pose.x, q.pose.y, q.cov));
            assert!((p.pose.theta - q.pose.theta).abs() < 1e-12);
        }
    }
    let b = replay(&s, &w, log, &LoopOptions::default()).unwrap();
    let (da, db) = (a.summary.detection.unwrap(), b.summary.detection.unwrap());
    assert_eq!(da.step, db.step);
    let (ga, gb) = (da.diagnosis.unwrap(), db.diagnosis.unwrap());
    assert_eq!((ga.kind, ga.describe()), (gb.kind, gb.describe()));
    let wrong = Topics {
        camera: "/overhead/pose".into(),
        ..Topics::default()
    };
    let e = mcap_log::read(&path, &wrong, s.dt).unwrap_err();
    assert!(
        e.contains("robot.mcap")
            && e.contains("`/overhead/pose` not found")
            && e.contains("/joint_states"),
        "{e}"
    );
    let swapped = Topics {
        wheels: "/camera/pose".into(),
        camera: "/joint_states".into(),
        ..Topics::default()
    };
    let e = mcap_log::read(&path, &swapped, s.dt).unwrap_err();
    assert!(
        e.contains("message 1 on `/joint_states`")
            && e.contains("schema `sensor_msgs/msg/JointState`, expected `geometry_msgs/"),
        "{e}"
    );
}

//! `slipwatch replay`: a simulated run's own sensor streams, replayed, give the run's
//! detection and diagnosis; bad logs get errors naming file, line and column.

use crate::common::root;
use slipwatch::replay::{Topics, csv_log, labels, read_log, replay};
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
    let scenario = root().join("maps/default.toml");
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

/// One bad input: what it is, the file it is written to, its bytes, and what its error
/// must name (the file, the line or message, the column or field).
struct Bad {
    what: &'static str,
    file: &'static str,
    bytes: Vec<u8>,
    labels: bool,
    expect: &'static [&'static str],
}

const HEAD: &str = "t,enc_left,enc_right,cmd_left,cmd_right";
const CAM: &str = "cam_x,cam_y,cam_theta,cam_cov_xx,cam_cov_xy,cam_cov_xtheta,cam_cov_yy,cam_cov_ytheta,cam_cov_thetatheta";

fn csv_case(what: &'static str, text: String, expect: &'static [&'static str]) -> Bad {
    Bad {
        what,
        file: "robot.csv",
        bytes: text.into_bytes(),
        labels: false,
        expect,
    }
}

fn label_case(what: &'static str, text: &str, expect: &'static [&'static str]) -> Bad {
    Bad {
        what,
        file: "robot.labels.csv",
        bytes: text.as_bytes().to_vec(),
        labels: true,
        expect,
    }
}

/// A short MCAP log of ROS 2 messages, its steps changed by `edit` first.
fn mcap_case(
    what: &'static str,
    edit: impl Fn(&mut Vec<slipwatch::run::plant::Recorded>),
    expect: &'static [&'static str],
) -> Bad {
    use slipwatch::replay::{Topics, mcap_log};
    let text = format!(
        "{HEAD},{CAM}\n0.1,1,1,1,1,0,0,0,1e-6,0,0,1e-6,0,1e-5\n0.2,1,1,1,1,,,,,,,,,\n0.3,1,1,1,1,0.1,0,0,1e-6,0,0,1e-6,0,1e-5\n"
    );
    let mut steps = csv_log::parse(Path::new("seed.csv"), text.as_bytes()).unwrap();
    edit(&mut steps);
    Bad {
        what,
        file: "robot.mcap",
        bytes: mcap_log::to_mcap(&steps, &Topics::default()).unwrap(),
        labels: false,
        expect,
    }
}

#[test]
fn bad_logs_name_the_file_the_line_and_the_column() {
    let cases = vec![
        csv_case(
            "missing column",
            "t,enc_left,cmd_left,cmd_right\n0.1,0,0,0\n".into(),
            &["robot.csv: line 1", "missing column `enc_right`"],
        ),
        csv_case(
            "time going backwards",
            format!("{HEAD}\n0.1,0,0,0,0\n0.2,0,0,0,0\n0.15,0,0,0,0\n"),
            &["robot.csv: line 4, column `t`", "backwards"],
        ),
        csv_case(
            "NaN",
            format!("{HEAD}\n0.1,0,NaN,0,0\n"),
            &["robot.csv: line 2, column `enc_right`", "finite"],
        ),
        csv_case(
            "not a number",
            format!("{HEAD}\n0.1,0,x,0,0\n"),
            &["robot.csv: line 2, column `enc_right`", "not a number"],
        ),
        csv_case(
            "part of the camera columns",
            format!("{HEAD},cam_x,cam_y\n0.1,0,0,0,0,1,1\n"),
            &["robot.csv: line 1", "missing column `cam_theta`"],
        ),
        csv_case(
            "a camera field empty in a row with a pose",
            format!("{HEAD},{CAM}\n0.1,0,0,0,0,1,1,0,1e-6,0,0,1e-6,0,\n"),
            &["robot.csv: line 2, column `cam_cov_thetatheta`"],
        ),
        csv_case(
            "a bad fault label",
            format!("{HEAD},fault\n0.1,0,0,0,0,maybe\n"),
            &["robot.csv: line 2, column `fault`", "0/1"],
        ),
        csv_case("no rows", format!("{HEAD}\n"), &["robot.csv", "no rows"]),
        mcap_case(
            "NaN",
            |s| s[1].sensed.encoders[0] = f64::NAN,
            &[
                "robot.mcap: message 2 on `/joint_states`",
                "field `velocity`",
                "not finite",
            ],
        ),
        mcap_case(
            "time going backwards",
            |s| s[2].sensed.t = 0.15,
            &[
                "robot.mcap: message 3 on `/joint_states`",
                "field `header.stamp`",
                "backwards",
            ],
        ),
        mcap_case(
            "topic not found",
            |s| {
                for r in s.iter_mut() {
                    r.camera = None;
                }
            },
            &[
                "robot.mcap",
                "camera topic `/camera/pose` not found",
                "/joint_states",
            ],
        ),
        label_case(
            "missing column",
            "start,kind\n1,slip\n",
            &["robot.labels.csv: line 1", "missing column `end`"],
        ),
        label_case(
            "NaN",
            "start,end,kind,wheel\nNaN,2,slip,both\n",
            &["robot.labels.csv: line 2, column `start`", "finite"],
        ),
        label_case(
            "end before start",
            "start,end,kind,wheel\n3,2,slip,both\n",
            &["robot.labels.csv: line 2, column `end`", "not after start"],
        ),
        label_case(
            "unknown kind",
            "start,end,kind,wheel\n1,2,slipped,both\n",
            &[
                "robot.labels.csv: line 2, column `kind`",
                "\"slipped\"",
                "slip, actuator",
            ],
        ),
        label_case(
            "unknown wheel",
            "start,end,kind,wheel\n1,2,slip,middle\n",
            &[
                "robot.labels.csv: line 2, column `wheel`",
                "left, right, both",
            ],
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    for c in cases {
        let path = dir.path().join(c.file);
        std::fs::write(&path, &c.bytes).unwrap();
        let e = if c.labels {
            labels::read(&path).map(|_| ()).unwrap_err()
        } else {
            read_log(&path, &Topics::default(), 0.1)
                .map(|_| ())
                .unwrap_err()
        };
        for want in c.expect {
            assert!(
                e.contains(want),
                "{} {}: `{want}` not in: {e}",
                c.file,
                c.what
            );
        }
        if c.file.ends_with(".csv") || c.file.ends_with(".mcap") {
            assert!(
                e.contains(&*dir.path().to_string_lossy()),
                "{}: {e}",
                c.what
            );
        }
    }
    let ok = csv_log::parse(
        Path::new("robot.csv"),
        format!(
            "{HEAD},{CAM},fault\n0.1,0,0,0,0,,,,,,,,,,1\n0.2,1,1,1,1,1,1,0,1e-6,0,0,1e-6,0,1e-5,0\n"
        )
        .as_bytes(),
    )
    .unwrap();
    assert!(ok[0].camera.is_none() && ok[0].fault && ok[1].camera.is_some() && !ok[1].fault);
    let missing = read_log(Path::new("/nonexistent/robot.csv"), &Topics::default(), 0.1)
        .map(|_| ())
        .unwrap_err();
    assert!(missing.contains("/nonexistent/robot.csv"), "{missing}");
}

#[test]
fn a_runs_own_streams_as_a_ros2_mcap_replay_to_the_same_detection_and_diagnosis() {
    use slipwatch::replay::mcap_log;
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

/// The run's faults as a label file, read back: what a test engineer would write down.
fn run_labels(a: &RunData, dir: &Path) -> Vec<labels::Label> {
    let path = dir.join("robot.labels.csv");
    let l = labels::of_faults(&a.summary.faults).unwrap();
    std::fs::write(&path, labels::to_csv(&l).unwrap()).unwrap();
    let back = labels::read(&path).unwrap();
    assert_eq!(back, l);
    back
}

/// The run's streams without their `fault` flags: the labels must come from the file.
fn unlabelled(a: &RunData) -> Vec<slipwatch::run::plant::Recorded> {
    let mut steps = a.sensors.clone();
    for r in &mut steps {
        r.fault = false;
    }
    steps
}

/// The run scored as a sweep scores it: whether its diagnosis was right.
fn run_diagnosis_right(a: &RunData, s: &Scenario, w: &World, l: &[labels::Label]) -> Option<bool> {
    let mut r = slipwatch::sweep::stats::RunRecord::new(0, s.seed, Some(&labels::spec(&l[0])));
    r.fill(a, s, w);
    r.diagnosis_right()
}

/// `exact`: the streams reached the replay bit for bit (CSV); an MCAP carries the heading
/// as a quaternion (last-bit rounding), so only the verdict itself must match.
fn assert_scored_as_the_run(a: &RunData, b: &RunData, right: Option<bool>, exact: bool) {
    let (x, y) = (&a.summary, &b.summary);
    let (dx, dy) = (x.detection.as_ref().unwrap(), y.detection.as_ref().unwrap());
    assert_eq!(
        (dx.step, dx.latency_steps, dx.latency_s),
        (dy.step, dy.latency_steps, dy.latency_s)
    );
    assert!(dx.latency_steps.is_some());
    let (gx, gy) = (
        dx.diagnosis.as_ref().unwrap(),
        dy.diagnosis.as_ref().unwrap(),
    );
    if exact {
        assert_eq!(
            serde_json::to_value(gx).unwrap(),
            serde_json::to_value(gy).unwrap()
        );
    } else {
        assert_eq!((gx.kind, gx.wheel), (gy.kind, gy.wheel));
    }
    assert_eq!(x.fault_onset_step, y.fault_onset_step);
    assert_eq!(x.faults, y.faults);
    assert_eq!((x.false_alarm, x.missed), (y.false_alarm, y.missed));
    let l = y.labels.as_ref().expect("a replay says how it was scored");
    assert_eq!((l.source.as_str(), l.scored), ("file", true));
    let detected = x.fault_onset_step.is_some() && !x.false_alarm && !x.missed;
    assert_eq!(l.detected, Some(detected));
    assert_eq!(
        (l.false_alarm, l.missed),
        (Some(x.false_alarm), Some(x.missed))
    );
    assert!(right.is_some());
    assert_eq!(l.diagnosis_right, right);
}

#[test]
fn labels_from_the_run_score_a_replay_as_the_run_scored_itself() {
    use slipwatch::replay::{Log, mcap_log, replay_scored};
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
        let l = run_labels(&a, dir.path());
        let right = run_diagnosis_right(&a, &s, &w, &l);
        // The documented CSV, without its fault column's say.
        let csv = dir.path().join("robot.csv");
        std::fs::write(&csv, csv_log::to_csv(&unlabelled(&a)).unwrap()).unwrap();
        let log = read_log(&csv, &Topics::default(), s.dt).unwrap();
        let opts = LoopOptions::default();
        let b = replay_scored(&s, &w, log, Some(&l), &opts, 0).unwrap();
        assert_scored_as_the_run(&a, &b.data, right, true);
        // The same streams as a ROS 2 MCAP.
        let mcap = dir.path().join("robot.mcap");
        std::fs::write(
            &mcap,
            mcap_log::to_mcap(&a.sensors, &Topics::default()).unwrap(),
        )
        .unwrap();
        let log = read_log(&mcap, &Topics::default(), s.dt).unwrap();
        assert!(!log.labelled);
        let c = replay_scored(&s, &w, log, Some(&l), &opts, 0).unwrap();
        assert_scored_as_the_run(&a, &c.data, right, false);
        // Without labels nothing is claimed ...
        let steps = unlabelled(&a);
        let n = replay_scored(
            &s,
            &w,
            Log {
                steps,
                labelled: false,
            },
            None,
            &opts,
            0,
        )
        .unwrap();
        let (sn, ln) = (&n.data.summary, n.data.summary.labels.as_ref().unwrap());
        assert!(sn.detection.is_some() && sn.fault_onset_step.is_none());
        assert_eq!(sn.detection.as_ref().unwrap().latency_steps, None);
        assert!(!sn.false_alarm && !sn.missed);
        assert_eq!((ln.source.as_str(), ln.scored), ("none", false));
        assert_eq!(
            (ln.detected, ln.false_alarm, ln.missed, ln.diagnosis_right),
            (None, None, None, None)
        );
        // ... and a label file with no intervals says fault-free: the alarm is a false one.
        let steps = unlabelled(&a);
        let f = replay_scored(
            &s,
            &w,
            Log {
                steps,
                labelled: false,
            },
            Some(&[]),
            &opts,
            0,
        )
        .unwrap();
        let lf = f.data.summary.labels.as_ref().unwrap();
        assert!(f.data.summary.false_alarm);
        assert_eq!((lf.detected, lf.false_alarm), (Some(false), Some(true)));
        assert!(f.record.false_alarm);
    }
}

#[test]
fn a_folder_of_logs_is_scored_like_a_sweep_and_a_bad_log_is_a_failed_row() {
    use slipwatch::replay::{ReplayOptions, folder, mcap_log};
    use slipwatch::sweep::stats;
    let (s, w) = setup(CameraParams::default());
    let a = run(&s, &w);
    let logs = tempfile::tempdir().unwrap();
    let l = run_labels(&a, logs.path());
    let lt = labels::to_csv(&l).unwrap();
    // Written out of order: the rows come in name order all the same.
    std::fs::write(
        logs.path().join("c.mcap"),
        mcap_log::to_mcap(&a.sensors, &Topics::default()).unwrap(),
    )
    .unwrap();
    std::fs::write(logs.path().join("c.labels.csv"), &lt).unwrap();
    std::fs::write(
        logs.path().join("a.csv"),
        csv_log::to_csv(&unlabelled(&a)).unwrap(),
    )
    .unwrap();
    std::fs::write(logs.path().join("a.labels.csv"), &lt).unwrap();
    let broken = String::from_utf8(csv_log::to_csv(&a.sensors).unwrap())
        .unwrap()
        .replacen("enc_right", "enc_rite", 1);
    std::fs::write(logs.path().join("b.csv"), broken).unwrap();
    std::fs::remove_file(logs.path().join("robot.labels.csv")).unwrap();
    let out = tempfile::tempdir().unwrap();
    let out = out.path().join("replays");
    let o = ReplayOptions::default();
    let sum = folder::replay_folder(logs.path(), &out, &s, &w, &o).unwrap();
    assert_eq!((sum.runs, sum.failed), (3, 1));
    assert_eq!((sum.all.runs, sum.all.detected), (2, 2));
    assert_eq!(sum.all.detection_rate, Some(1.0));
    assert_eq!(sum.all.false_alarms, 0);
    let lat = a.summary.detection.as_ref().unwrap().latency_steps.unwrap() as f64;
    assert_eq!(
        (sum.all.latency_steps.median, sum.all.latency_steps.p95),
        (Some(lat), Some(lat))
    );
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let (keys, rows) = stats::parse_csv(&text).unwrap();
    assert_eq!(keys, vec![folder::LOG_COLUMN.to_string()]);
    let names: Vec<&str> = rows.iter().map(|r| r.grid[0].as_str()).collect();
    assert_eq!(names, ["a.csv", "b.csv", "c.mcap"]);
    let ok: Vec<&stats::RunRecord> = rows.iter().filter(|r| !r.failed()).collect();
    assert_eq!(ok.len(), 2);
    for r in &ok {
        assert_eq!(r.detection, a.summary.detection.as_ref().map(|d| d.step));
        assert_eq!((r.fault.as_str(), r.wheel.as_str()), ("slip", "both"));
        assert_eq!(r.diagnosis_right(), run_diagnosis_right(&a, &s, &w, &l));
    }
    let bad = &rows[1];
    assert!(bad.failed());
    let e = bad.error.as_deref().unwrap();
    assert!(
        e.contains("b.csv") && e.contains("line 1") && e.contains("`enc_right`"),
        "{e}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary, serde_json::to_value(&sum).unwrap());
    for f in [
        "a/summary.json",
        "a/trace.csv",
        "c/trajectory.png",
        "latency.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    assert!(!out.join("b").exists());
    // Deterministic: a second replay into the same folder writes the same rows.
    folder::replay_folder(logs.path(), &out, &s, &w, &o).unwrap();
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap(), text);
}

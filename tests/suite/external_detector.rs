//! `detector.kind = "external"`: a user's detector in its own process.
//!
//! A good one (the shipped `examples/detectors/cusum.py`) is scored exactly like the
//! built-in `cusum`; bad ones (a program that will not start, one that crashes at step
//! 100, prints garbage or stops answering) fail the run with an error naming the detector,
//! the step and its stderr, leave no process behind, and fail only their own run in a sweep.

use crate::common::{bin, root, with_absolute_maps};
use slipwatch::run::{LoopOptions, simulate};
use slipwatch::scenario::{LoadedScenario, validate};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// A detector that misbehaves on purpose: `bad.py MODE STEP` answers like a detector that
/// never alarms until step STEP, then crashes, prints garbage or hangs. It writes its pid
/// to `pids` first, so the test can check that nothing is left running.
const BAD: &str = r#"
import json, os, sys, time
mode, at = sys.argv[1], int(sys.argv[2])
with open("pids", "a") as f:
    f.write(f"{os.getpid()}\n")
seed_mod = int(sys.argv[3]) if len(sys.argv) > 3 else None
for line in sys.stdin:
    msg = json.loads(line)
    if msg["type"] == "hello":
        if mode == "crash" and seed_mod is not None and msg["seed"] % seed_mod == 0:
            at = 30
        elif seed_mod is not None:
            at = 10**9
        print(json.dumps({"type": "ready", "name": "bad"}), flush=True)
    elif msg["type"] == "step":
        if msg["step"] == at:
            if mode == "crash":
                print("about to fail on step", msg["step"], file=sys.stderr, flush=True)
                raise RuntimeError("boom at step %d" % msg["step"])
            if mode == "garbage":
                print("hello, I am not JSON", flush=True)
                continue
            if mode == "hang":
                print("thinking very hard", file=sys.stderr, flush=True)
                time.sleep(3600)
        print(json.dumps({"type": "result", "score": 0.0, "alarm": False}), flush=True)
    elif msg["type"] == "bye":
        break
"#;

/// `maps/diagnose.toml` (slip, weak-motor and encoder draws) written into `dir` with the
/// map paths made absolute and `[detector]` replaced by `detector`.
fn scenario(dir: &Path, name: &str, detector: &str) -> PathBuf {
    let maps = root().join("maps");
    let text = std::fs::read_to_string(maps.join("diagnose.toml")).unwrap();
    let (head, tail) = text.split_once("[detector]").unwrap();
    let tail = &tail[tail.find("\n[").unwrap()..];
    let text = with_absolute_maps(&format!("{head}[detector]\n{detector}\n{tail}"))
        .replace("frames = \"camera\"", "frames = \"none\"");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

fn bad_detector(dir: &Path, args: &str) -> String {
    std::fs::write(dir.join("bad.py"), BAD).unwrap();
    format!("kind = \"external\"\ncommand = [\"python3\", \"bad.py\", {args}]\nstep_timeout = 0.5")
}

/// Validate and simulate; the run's error.
fn run_error(path: &Path) -> (String, Duration) {
    let ls = LoadedScenario::from_path(path).unwrap();
    let (world, _) = validate::validate(&ls).unwrap();
    let t = Instant::now();
    match simulate(&ls.scenario, &world, &LoopOptions::default()) {
        Ok(d) => panic!("the run succeeded: {}", d.summary.text()),
        Err(e) => (e, t.elapsed()),
    }
}

/// No process whose pid a detector wrote to `dir/pids` is still alive (zombies included:
/// a reaped child has no /proc entry).
fn assert_none_left(dir: &Path) {
    let pids = std::fs::read_to_string(dir.join("pids")).unwrap();
    assert!(!pids.trim().is_empty());
    for pid in pids.lines() {
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "detector process {pid} is still there"
        );
    }
}

fn python() -> bool {
    let ok = Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        println!("python3 not found: skipping the external-detector test");
    }
    ok
}

#[test]
fn a_crash_at_step_100_fails_the_run_naming_the_step_and_stderr() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = scenario(
        dir.path(),
        "crash",
        &bad_detector(dir.path(), "\"crash\", \"100\""),
    );
    let (e, _) = run_error(&path);
    assert!(
        e.contains("external detector `python3 bad.py crash 100`"),
        "{e}"
    );
    assert!(e.contains("step 100") && e.contains("exited"), "{e}");
    assert!(e.contains("RuntimeError: boom at step 100"), "{e}");
    assert!(e.contains("about to fail on step 100"), "{e}");
    assert_none_left(dir.path());
}

#[test]
fn garbage_on_stdout_fails_the_run() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = scenario(
        dir.path(),
        "garbage",
        &bad_detector(dir.path(), "\"garbage\", \"40\""),
    );
    let (e, _) = run_error(&path);
    assert!(
        e.contains("step 40") && e.contains("not a protocol message"),
        "{e}"
    );
    assert!(e.contains("hello, I am not JSON"), "{e}");
    assert_none_left(dir.path());
}

#[test]
fn a_hung_detector_fails_within_step_timeout() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = scenario(
        dir.path(),
        "hang",
        &bad_detector(dir.path(), "\"hang\", \"50\""),
    );
    let (e, took) = run_error(&path);
    assert!(
        e.contains("step 50") && e.contains("no reply within 0.500 s"),
        "{e}"
    );
    assert!(e.contains("thinking very hard"), "{e}");
    // 49 steps of simulation, the 0.5 s timeout, the kill: far less than the hour it sleeps.
    assert!(took < Duration::from_secs(20), "{took:?}");
    assert_none_left(dir.path());
}

#[test]
fn a_detector_that_will_not_start_is_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    // Not there at all: `check` refuses it, naming the key.
    let path = scenario(
        dir.path(),
        "missing",
        "kind = \"external\"\ncommand = [\"./no_such_detector\"]",
    );
    let ls = LoadedScenario::from_path(&path).unwrap();
    let errors = validate::validate(&ls).unwrap_err();
    let text = format!("{}", errors[0]);
    assert!(
        text.contains("detector.command") && text.contains("no_such_detector"),
        "{text}"
    );
    // No command at all.
    let path = scenario(dir.path(), "empty", "kind = \"external\"");
    let ls = LoadedScenario::from_path(&path).unwrap();
    let text = format!("{}", validate::validate(&ls).unwrap_err()[0]);
    assert!(
        text.contains("detector.command") && text.contains("needs the program"),
        "{text}"
    );
    // Not executable: validation passes (the file is there), the start fails.
    std::fs::write(dir.path().join("noexec.sh"), "#!/bin/sh\n").unwrap();
    let path = scenario(
        dir.path(),
        "noexec",
        "kind = \"external\"\ncommand = [\"./noexec.sh\"]",
    );
    let (e, _) = run_error(&path);
    assert!(e.contains("`./noexec.sh`: cannot start it"), "{e}");
    if !python() {
        return;
    }
    // The interpreter starts but the script is not there: it exits before `ready`.
    let path = scenario(
        dir.path(),
        "noscript",
        "kind = \"external\"\ncommand = [\"python3\", \"no_such_script.py\"]",
    );
    let (e, _) = run_error(&path);
    assert!(e.contains("hello") && e.contains("exited"), "{e}");
    assert!(e.contains("no_such_script.py"), "{e}");
}

/// `slipwatch` (the binary) with `args`; (exit code, stdout, stderr).
fn cli(args: &[&str]) -> (i32, String, String) {
    let o = bin().args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn csv_rows(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().clone();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            header
                .iter()
                .zip(rec.iter())
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

#[test]
fn in_a_sweep_a_crashing_detector_fails_only_its_own_runs() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Crashes at step 30 in runs whose seed is even.
    let det = bad_detector(dir.path(), "\"crash\", \"0\", \"2\"");
    let path = scenario(dir.path(), "sweep", &det);
    let out = dir.path().join("out");
    let (code, _, err) = cli(&[
        "sweep",
        path.to_str().unwrap(),
        "--runs",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    let rows = csv_rows(&out.join("runs.csv"));
    assert_eq!(rows.len(), 4);
    for r in &rows {
        let even = r["seed"].parse::<u64>().unwrap() % 2 == 0;
        let status = if even { "failed" } else { "ok" };
        assert_eq!(r["status"], status, "{r:?}");
        if even {
            assert!(
                r["error"].contains("step 30") && r["error"].contains("boom"),
                "{r:?}"
            );
            assert_eq!(r["detection"], "", "{r:?}");
        }
    }
    assert_none_left(dir.path());
}

/// The columns a detector is scored by.
const SCORED: [&str; 7] = [
    "detection",
    "latency",
    "latency_observable",
    "false_alarm",
    "missed",
    "alarm_cause",
    "replans",
];

/// 20 draws of slips, weak motors and encoder faults, with `on_fault = "replan"` (the
/// detector is re-armed after each replan): `examples/detectors/cusum.py` scores exactly
/// as the built-in `cusum`, run by run.
#[test]
fn the_external_cusum_example_scores_exactly_like_the_builtin_cusum() {
    cusum_equivalence(20);
}

/// The same over 200 draws (docs/PLUGINS.md reports it):
/// `cargo test --release --test suite external_detector:: -- --ignored`.
#[test]
#[ignore]
fn the_external_cusum_example_scores_exactly_like_the_builtin_cusum_over_200_draws() {
    cusum_equivalence(200);
}

fn cusum_equivalence(runs: usize) {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cusum = root().join("examples/detectors/cusum.py");
    let sweep = |name: &str, detector: &str| {
        let path = scenario(
            dir.path(),
            name,
            &format!("{detector}\non_fault = \"replan\"\nwarmup_steps = 20"),
        );
        let out = dir.path().join(name);
        let (code, stdout, err) = cli(&[
            "sweep",
            path.to_str().unwrap(),
            "--runs",
            &runs.to_string(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stdout}\n{err}");
        csv_rows(&out.join("runs.csv"))
    };
    let builtin = sweep("builtin", "kind = \"cusum\"");
    let external = sweep(
        "external",
        &format!("kind = \"external\"\ncommand = [\"python3\", {cusum:?}]"),
    );
    assert_eq!(builtin.len(), runs);
    assert_eq!(external.len(), runs);
    for (b, e) in builtin.iter().zip(&external) {
        assert_eq!(e["status"], "ok", "{e:?}");
        for c in SCORED {
            assert_eq!(b[c], e[c], "run {} column {c}", b["index"]);
        }
    }
    // The draws exercise every rule: slips and weak motors detected, replans (re-arming).
    let detected = |kind: &str| {
        builtin
            .iter()
            .filter(|r| r["fault"] == kind && !r["detection"].is_empty())
            .count()
    };
    assert!(
        detected("slip") > 0 && detected("actuator") > 0,
        "{builtin:?}"
    );
    assert!(
        builtin.iter().any(|r| r["replans"] != "0"),
        "no replan in {builtin:?}"
    );
    let count = |f: &dyn Fn(&std::collections::BTreeMap<String, String>) -> bool| {
        builtin.iter().filter(|r| f(r)).count()
    };
    println!(
        "{runs} draws bit-identical: {} slips, {} weak motors, {} encoder faults detected; {} runs replanned; {} false alarms",
        detected("slip"),
        detected("actuator"),
        detected("encoder"),
        count(&|r| r["replans"] != "0"),
        count(&|r| r["false_alarm"] == "true"),
    );
}

/// A reply's diagnosis is what the supervisor acts on: an alarm diagnosed as a weak left
/// motor stops a `replan` robot for good, and summary.json records that diagnosis.
#[test]
fn a_detectors_own_diagnosis_drives_the_supervisor() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("motor.py"),
        r#"
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m["type"] == "hello":
        print(json.dumps({"type": "ready"}), flush=True)
    elif m["type"] == "step":
        r = {"type": "result", "score": float(m["step"]), "alarm": m["step"] >= 40}
        if r["alarm"]:
            r["diagnosis"] = {"kind": "actuator", "wheel": "left", "confidence": 0.95}
        print(json.dumps(r), flush=True)
"#,
    )
    .unwrap();
    let path = scenario(
        dir.path(),
        "motor",
        "kind = \"external\"\ncommand = [\"python3\", \"motor.py\"]\non_fault = \"replan\"",
    );
    let out = dir.path().join("out");
    let (code, stdout, err) = cli(&["run", path.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}\n{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let d = &s["detection"];
    assert_eq!(d["step"], 40, "{d}");
    assert_eq!(d["detector"], "external");
    assert_eq!(d["diagnosis"]["kind"], "actuator", "{d}");
    assert_eq!(d["diagnosis"]["wheel"], "left", "{d}");
    assert_eq!(d["diagnosis"]["exogenous"], false, "{d}");
    assert_eq!(d["diagnosis"]["confidence"], 0.95, "{d}");
    assert!(d.get("class").is_none(), "{d}");
    assert_eq!(s["replans"], 0);
    assert_eq!(s["halted"], true);
    assert_eq!(s["goal_reached"], false);
}

/// `slipwatch test` checks `[expect]` of a scenario with an external detector as of any
/// other: the example CUSUM detects the default scenario's slip in time.
#[test]
fn slipwatch_test_checks_expectations_of_an_external_detector() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cusum = root().join("examples/detectors/cusum.py");
    let det = format!("kind = \"external\"\ncommand = [\"python3\", {cusum:?}]");
    let path = scenario(dir.path(), "expect", &det);
    let mut text = std::fs::read_to_string(&path).unwrap();
    text += "\n[expect]\ndetected = true\nfalse_alarm = false\nmax_latency_steps = 15\n";
    std::fs::write(&path, &text).unwrap();
    let (code, stdout, err) = cli(&["test", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}\n{err}");
    // An expectation the detector cannot meet fails the same way a built-in's does.
    std::fs::write(&path, text.replace("detected = true", "detected = false")).unwrap();
    let (code, stdout, err) = cli(&["test", path.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}\n{err}");
}

/// External keys beside a built-in kind are warned about, not refused (a grid over
/// `detector.kind` shares them); a non-positive `step_timeout` is refused.
#[test]
fn external_keys_beside_a_builtin_kind_warn_and_bad_timeouts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = scenario(
        dir.path(),
        "warn",
        "kind = \"cusum\"\ncommand = [\"python3\", \"det.py\"]\nstep_timeout = 2.0",
    );
    let ls = LoadedScenario::from_path(&path).unwrap();
    let (_, report) = validate::validate(&ls).unwrap();
    let w: Vec<String> = report.warnings.iter().map(|w| w.to_string()).collect();
    assert_eq!(w.len(), 2, "{w:?}");
    assert!(
        w[0].contains("detector.command") && w[0].contains("ignored"),
        "{w:?}"
    );
    assert!(w[1].contains("detector.step_timeout"), "{w:?}");
    let path = scenario(
        dir.path(),
        "timeout",
        "kind = \"external\"\ncommand = [\"python3\"]\nstep_timeout = 0.0",
    );
    let ls = LoadedScenario::from_path(&path).unwrap();
    let text = format!("{}", validate::validate(&ls).unwrap_err()[0]);
    assert!(
        text.contains("detector.step_timeout") && text.contains("> 0"),
        "{text}"
    );
}

/// `frames = "png"` and `"raw"`: every step request carries the camera frame, of the size
/// `hello` announces; `"none"` carries none. The detector checks and gives up otherwise.
#[test]
fn frames_reach_the_detector_as_announced() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("frames.py"),
        r#"
import base64, json, sys
mode = sys.argv[1]
def fail(m):
    print(json.dumps({"type": "error", "message": m}), flush=True)
    sys.exit(1)
for line in sys.stdin:
    m = json.loads(line)
    if m["type"] == "hello":
        w, h = m["camera"]["width"], m["camera"]["height"]
        if m["frames"] != mode:
            fail("hello.frames is " + m["frames"])
        print(json.dumps({"type": "ready"}), flush=True)
    elif m["type"] == "step":
        f = m.get("frame")
        if mode == "none":
            if f is not None:
                fail("a frame without frames")
        else:
            if f is None or f["encoding"] != mode or (f["width"], f["height"]) != (w, h):
                fail("bad frame header at step %d" % m["step"])
            data = base64.b64decode(f["data"])
            if mode == "png" and not data.startswith(b"\x89PNG\r\n\x1a\n"):
                fail("not a PNG")
            if mode == "raw" and len(data) != w * h * 3:
                fail("raw frame of %d bytes" % len(data))
        print(json.dumps({"type": "result", "score": 0.0, "alarm": m["step"] >= 30}),
              flush=True)
    elif m["type"] == "bye":
        break
"#,
    )
    .unwrap();
    for mode in ["none", "png", "raw"] {
        let det = format!(
            "kind = \"external\"\ncommand = [\"python3\", \"frames.py\", \"{mode}\"]\nframes = \"{mode}\""
        );
        let path = scenario(dir.path(), mode, &det);
        let ls = LoadedScenario::from_path(&path).unwrap();
        let (world, _) = validate::validate(&ls).unwrap();
        let d = simulate(&ls.scenario, &world, &LoopOptions::default())
            .unwrap_or_else(|e| panic!("frames = {mode}: {e}"));
        assert_eq!(d.summary.detection.map(|x| x.step), Some(30), "{mode}");
    }
}

/// A sweep with an external detector killed part-way resumes to the same `runs.csv` as an
/// uninterrupted one.
#[test]
fn a_killed_sweep_with_an_external_detector_resumes_to_the_same_rows() {
    if !python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cusum = root().join("examples/detectors/cusum.py");
    let det = format!("kind = \"external\"\ncommand = [\"python3\", {cusum:?}]");
    let path = scenario(dir.path(), "resume", &det);
    let sweep = |out: &str, resume: bool| {
        let mut c = bin();
        c.args(["sweep", "--runs", "6", "--jobs", "1", "-o"])
            .arg(dir.path().join(out))
            .arg(&path)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
        if resume {
            c.arg("--resume");
        }
        c
    };
    assert!(sweep("whole", false).status().unwrap().success());
    let whole = std::fs::read_to_string(dir.path().join("whole/runs.csv")).unwrap();
    let mut child = sweep("killed", false).spawn().unwrap();
    let csv = dir.path().join("killed/runs.csv");
    let t = Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |s| s.lines().count()) < 3 {
        assert!(t.elapsed() < Duration::from_secs(120), "no rows");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(dir.path().join("killed/INCOMPLETE").exists());
    assert!(sweep("killed", true).status().unwrap().success());
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), whole);
}

//! A run owns its output folder: a second writer is refused, an earlier run's
//! outputs are cleared (and nothing else), unfinished runs are marked, and
//! `frames/index.csv` lists exactly the frames on disk.

use crate::common::{bin, clean_text};
use std::path::Path;
use std::process::Command;

fn clean_scenario(dir: &Path) -> std::path::PathBuf {
    let text = clean_text().replace("duration = 60.0", "duration = 8.0");
    let p = dir.join("clean.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn run(scenario: &Path, out: &Path, frames: &str) -> std::process::Output {
    bin()
        .arg("run")
        .arg(scenario)
        .arg("-o")
        .arg(out)
        .args(["--frames", frames])
        .output()
        .unwrap()
}

#[test]
fn a_run_clears_its_own_earlier_outputs_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let sc = clean_scenario(dir.path());
    let out = dir.path().join("out");
    // An earlier run into the folder (with view frames) ...
    let o = run(&sc, &out, "both");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // ... with more frames and the temporary file of a frame (its own names), and the
    // user's files beside them.
    for f in [
        "frames/camera_00999.png",
        "frames/.camera_00001.png.77-3.tmp",
        "notes.txt",
        "frames/keep.txt",
    ] {
        std::fs::write(out.join(f), "old").unwrap();
    }
    let o = run(&sc, &out, "camera");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for gone in [
        "frames/camera_00999.png",
        "frames/view_00000.png",
        "frames/.camera_00001.png.77-3.tmp",
        "INCOMPLETE",
        ".slipwatch.lock",
    ] {
        assert!(!out.join(gone).exists(), "{gone} left behind");
    }
    for kept in [
        "notes.txt",
        "frames/keep.txt",
        "summary.json",
        "frames/camera_00000.png",
    ] {
        assert!(out.join(kept).exists(), "{kept} missing");
    }
    // The index lists exactly the frames on disk.
    let index = std::fs::read_to_string(out.join("frames/index.csv")).unwrap();
    let listed = index.lines().count() - 1;
    let on_disk = std::fs::read_dir(out.join("frames"))
        .unwrap()
        .filter(|e| {
            let n = e.as_ref().unwrap().file_name();
            let n = n.to_string_lossy();
            n.starts_with("camera_") && n.ends_with(".png")
        })
        .count();
    assert_eq!(listed, on_disk);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["frames_written"].as_u64().unwrap() as usize, on_disk);
}

#[test]
fn a_second_writer_is_refused_and_a_left_lock_never_blocks() {
    let dir = tempfile::tempdir().unwrap();
    let sc = clean_scenario(dir.path());
    let out = dir.path().join("out");
    let o = run(&sc, &out, "none");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let summary = std::fs::read(out.join("summary.json")).unwrap();
    // Held by a live process (this test), as slipwatch holds it: a kernel lock.
    let held = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(out.join(".slipwatch.lock"))
        .unwrap();
    held.lock().unwrap();
    std::fs::write(
        out.join(".slipwatch.lock"),
        r#"{"pid": 7, "host": "h", "command": "sweep"}"#,
    )
    .unwrap();
    let o = run(&sc, &out, "none");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("in use by slipwatch sweep (pid 7 on host h"),
        "{stderr}"
    );
    // The refused writer touched nothing.
    assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), summary);
    drop(held);
    // Left by a killed writer and naming a live pid (1: init, or slipwatch itself in a
    // container): no kernel lock holds it, so it never blocks.
    std::fs::write(out.join(".slipwatch.lock"), "1\n").unwrap();
    let o = run(&sc, &out, "none");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!out.join(".slipwatch.lock").exists());
}

#[test]
fn two_concurrent_runs_never_mix_frames() {
    let dir = tempfile::tempdir().unwrap();
    let sc = clean_scenario(dir.path());
    let out = dir.path().join("out");
    let spawn = |seed: &str| {
        bin()
            .arg("run")
            .arg(&sc)
            .arg("-o")
            .arg(&out)
            .args(["--frames", "camera", "--seed", seed])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("1"), spawn("2"));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let ok = [&a, &b].iter().filter(|o| o.status.success()).count();
    let refused = [&a, &b]
        .iter()
        .filter(|o| String::from_utf8_lossy(&o.stderr).contains("in use by"))
        .count();
    assert!(ok + refused == 2 && ok >= 1, "{ok} ok, {refused} refused");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let frames = std::fs::read_dir(out.join("frames")).unwrap().count() - 1; // index.csv
    assert_eq!(s["frames_written"].as_u64().unwrap() as usize, frames);
    assert!(!out.join("INCOMPLETE").exists());
}

#[test]
fn an_interrupted_run_is_marked_incomplete_and_releases_its_lock() {
    // SIGTERM (what `kill`, systemd and container runtimes send) as SIGINT.
    for signal in ["-INT", "-TERM"] {
        interrupted_run(signal);
    }
}

fn interrupted_run(signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    let sc = clean_scenario(dir.path()).with_file_name("long.toml");
    let text = clean_text();
    std::fs::write(&sc, text).unwrap();
    let out = dir.path().join("out");
    let mut child = bin()
        .arg("run")
        .arg(&sc)
        .arg("-o")
        .arg(&out)
        .args(["--frames", "both"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    let frames = |d: &Path| std::fs::read_dir(d.join("frames")).map_or(0, |r| r.count());
    while frames(&out) < 6 && child.try_wait().unwrap().is_none() {
        assert!(t0.elapsed().as_secs() < 300);
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let st = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let code = child.wait().unwrap().code();
    if code != Some(0) {
        // Cut short: says so, frees the folder, and has no summary or index.
        assert_eq!(code, Some(130), "{signal}");
        assert!(out.join("INCOMPLETE").exists());
        assert!(!out.join(".slipwatch.lock").exists());
        assert!(!out.join("summary.json").exists());
        assert!(!out.join("frames/index.csv").exists());
        // What a killed `--log mcap` run leaves: its log's temporary file.
        std::fs::write(out.join(".run.mcap.77-3.tmp"), "partial").unwrap();
    }
    // The next run into the folder replaces all of it, temporary files too.
    let o = run(&sc.with_file_name("clean.toml"), &out, "none");
    assert_eq!(o.status.code(), Some(0));
    assert!(!out.join("INCOMPLETE").exists() && !out.join("frames").exists());
    assert!(!out.join(".run.mcap.77-3.tmp").exists());
}

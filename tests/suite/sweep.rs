//! Sweeps: shards merge to the unsharded sweep, results do not depend on --jobs,
//! failed runs count apart, folders are owned by one writer, interrupted sweeps
//! resume to the same bytes, merges refuse other scenarios, grids run and merge.

use crate::common::{bin, root, with_absolute_maps};
use slipwatch::scenario::{LoadedScenario, validate};
use slipwatch::sweep::{Shard, SweepOptions, monte_carlo};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn short_default() -> LoadedScenario {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.duration = 20.0;
    ls.scenario.sweep.onset = Some([5.0, 12.0]);
    ls.scenario.sweep.fault_free_fraction = 0.25;
    ls
}

/// The short default scenario as a file (map paths made absolute), plus `extra` TOML.
fn scenario_file(dir: &Path, name: &str, edit: &[(&str, &str)], extra: &str) -> PathBuf {
    let mut text = with_absolute_maps(&LoadedScenario::embedded_default().text)
        .replace("duration = 60.0", "duration = 20.0")
        .replace(
            "onset = [5.0, 25.0]",
            "onset = [5.0, 12.0]\nfault_free_fraction = 0.25",
        );
    for (from, to) in edit {
        assert!(text.contains(from), "{from}");
        text = text.replace(from, to);
    }
    let p = dir.join(name);
    std::fs::write(&p, text + extra).unwrap();
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn opts(out: PathBuf, runs: usize, jobs: usize, shard: Option<Shard>) -> SweepOptions {
    SweepOptions {
        runs,
        jobs: Some(jobs),
        shard,
        out: Some(out),
        ..Default::default()
    }
}

#[test]
fn shards_merge_to_the_unsharded_sweep_and_jobs_do_not_matter() {
    let ls = short_default();
    let (world, _) = validate::validate(&ls).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = |s: &str| dir.path().join(s);
    let whole = monte_carlo::sweep(&ls, &world, &opts(d("whole"), 8, 2, None)).unwrap();
    monte_carlo::sweep(&ls, &world, &opts(d("one-job"), 8, 1, None)).unwrap();
    let s1 = Some(Shard { index: 1, count: 2 });
    let s2 = Some(Shard { index: 2, count: 2 });
    monte_carlo::sweep(&ls, &world, &opts(d("s1"), 8, 2, s1)).unwrap();
    monte_carlo::sweep(&ls, &world, &opts(d("s2"), 8, 1, s2)).unwrap();
    let merged = monte_carlo::merge(&[d("s2"), d("s1")], &d("merged")).unwrap();
    assert_eq!(whole, merged);
    for f in ["runs.csv", "summary.json", "scenario.json"] {
        assert_eq!(read(&d("whole").join(f)), read(&d("merged").join(f)), "{f}");
        assert_eq!(
            read(&d("whole").join(f)),
            read(&d("one-job").join(f)),
            "{f}"
        );
    }
    for f in ["latency.png", "roc.png"] {
        assert!(d("whole").join(f).exists(), "{f}");
    }
    for f in ["INCOMPLETE", ".slipwatch.lock"] {
        assert!(!d("whole").join(f).exists(), "{f}");
    }
    assert_eq!(whole.runs, 8);
    // Half-merged sweeps are refused, naming what is missing.
    let e = monte_carlo::merge(&[d("s1")], &d("bad")).unwrap_err();
    assert!(e.contains("hold 4 of the sweep's 8 runs"), "{e}");
    let e = monte_carlo::merge(&[d("s1"), d("s1")], &d("bad")).unwrap_err();
    assert!(e.contains("appears in both"), "{e}");
}

#[test]
fn merge_refuses_shards_of_different_scenarios_and_names_the_keys() {
    let ls = short_default();
    let (world, _) = validate::validate(&ls).unwrap();
    let mut other = short_default();
    other.scenario.detector.warmup_steps = Some(25);
    other.scenario.filter.particles = 200;
    let (world2, _) = validate::validate(&other).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = |s: &str| dir.path().join(s);
    monte_carlo::sweep(
        &ls,
        &world,
        &opts(d("a"), 4, 2, Some(Shard { index: 1, count: 2 })),
    )
    .unwrap();
    monte_carlo::sweep(
        &other,
        &world2,
        &opts(d("b"), 4, 2, Some(Shard { index: 2, count: 2 })),
    )
    .unwrap();
    let e = monte_carlo::merge(&[d("a"), d("b")], &d("m")).unwrap_err();
    assert!(e.contains(&d("b").display().to_string()), "{e}");
    assert!(e.contains("detector.warmup_steps (20 vs 25)"), "{e}");
    assert!(e.contains("filter.particles (1000 vs 200)"), "{e}");
    assert!(!d("m").join("summary.json").exists());
}

#[test]
fn failed_runs_count_apart_and_fail_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    // Half the grid's points leave the start (1 m from the map edge) inside a
    // 1.72 m footprint, so their runs find no path.
    let sc = scenario_file(
        dir.path(),
        "s.toml",
        &[],
        "\n[sweep.grid]\n\"planner.clearance\" = [0.05, 1.5]\n",
    );
    let out = dir.path().join("out");
    let o = bin()
        .args(["sweep", "--runs", "5", "--jobs", "2", "-o"])
        .arg(&out)
        .arg(&sc)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("runs failed to complete"), "{stderr}");
    let s: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let failed = s["failed"].as_u64().unwrap();
    let csv = read(&out.join("runs.csv"));
    assert_eq!(csv.matches(",failed,").count() as u64, failed, "{csv}");
    assert!(failed > 0 && failed < 10, "{failed}");
    // Failed runs are not in any statistic: `all` holds the runs that completed.
    assert_eq!(s["all"]["runs"].as_u64().unwrap(), 10 - failed);
    assert!(s["all"]["detected"].as_u64().unwrap() <= 10 - failed);
}

fn rows(p: &Path) -> usize {
    std::fs::read_to_string(p).map_or(0, |t| t.lines().count().saturating_sub(1))
}

/// Wait until `out/runs.csv` has at least `n` rows (or the child ended).
fn wait_rows(child: &mut std::process::Child, out: &Path, n: usize) {
    let t0 = Instant::now();
    while rows(&out.join("runs.csv")) < n && child.try_wait().unwrap().is_none() {
        assert!(t0.elapsed() < Duration::from_secs(300), "sweep too slow");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn killed_and_interrupted_sweeps_resume_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario_file(dir.path(), "s.toml", &[], "");
    let d = |s: &str| dir.path().join(s);
    let sweep = |out: &Path, resume: bool| {
        let mut c = bin();
        c.args(["sweep", "--runs", "16", "--jobs", "1", "-o"])
            .arg(out)
            .arg(&sc);
        if resume {
            c.arg("--resume");
        }
        c.stdout(Stdio::null()).stderr(Stdio::piped());
        c
    };
    let o = sweep(&d("whole"), false).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let whole_csv = read(&d("whole").join("runs.csv"));
    // A random kill point (the row count to wait for), from the clock.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as usize;
    let k = 2 + nanos % 10;

    // SIGKILL: no chance to clean up.
    let mut child = sweep(&d("killed"), false).spawn().unwrap();
    wait_rows(&mut child, &d("killed"), k);
    child.kill().unwrap();
    child.wait().unwrap();
    let part = read(&d("killed").join("runs.csv"));
    let whole_lines: Vec<&str> = whole_csv.lines().collect();
    let n = part.lines().count();
    assert!(
        n < whole_lines.len(),
        "killed after {k} rows, but it had finished"
    );
    assert!(d("killed").join("INCOMPLETE").exists());
    assert!(!d("killed").join("summary.json").exists());
    // Whole lines are a prefix of the uninterrupted sweep's.
    for (a, b) in part.lines().take(n - 1).zip(&whole_lines) {
        assert_eq!(a, *b);
    }
    // The lock of the killed process is stale and is reclaimed.
    let o = sweep(&d("killed"), true).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // SIGINT: stop, flush, keep the marker, release the lock, exit 130.
    let mut child = sweep(&d("int"), false).spawn().unwrap();
    wait_rows(&mut child, &d("int"), 3);
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    if o.status.code() != Some(0) {
        assert_eq!(o.status.code(), Some(130), "{stderr}");
        assert!(stderr.contains("--resume"), "{stderr}");
        assert!(d("int").join("INCOMPLETE").exists());
        assert!(!d("int").join(".slipwatch.lock").exists());
        let part = read(&d("int").join("runs.csv"));
        assert!(part.ends_with('\n'));
        assert!(whole_csv.starts_with(&part));
        // A merge refuses the unfinished folder.
        let e = monte_carlo::merge(&[d("int")], &d("m")).unwrap_err();
        assert!(e.contains("incomplete"), "{e}");
        let o = sweep(&d("int"), true).output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    for out in ["killed", "int"] {
        for f in ["runs.csv", "summary.json"] {
            assert_eq!(
                read(&d("whole").join(f)),
                read(&d(out).join(f)),
                "{out}/{f}"
            );
        }
        assert!(!d(out).join("INCOMPLETE").exists());
    }
    // Resuming a finished sweep changes nothing; resuming with other settings is refused.
    let o = sweep(&d("int"), true).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        read(&d("whole").join("runs.csv")),
        read(&d("int").join("runs.csv"))
    );
    let o = bin()
        .args(["sweep", "--runs", "17", "--resume", "-o"])
        .arg(d("int"))
        .arg(&sc)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("runs (16 vs 17)"));
}

#[test]
fn two_sweeps_into_one_folder_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario_file(dir.path(), "s.toml", &[], "");
    let out = dir.path().join("out");
    // Different run counts, so mixed outputs would show.
    let spawn = |runs: &str| {
        bin()
            .args(["sweep", "--jobs", "1", "--runs", runs, "-o"])
            .arg(&out)
            .arg(&sc)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("12"), spawn("13"));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    let codes = (a.status.code(), b.status.code());
    let refused = [&a, &b]
        .iter()
        .filter(|o| String::from_utf8_lossy(&o.stderr).contains("in use by"))
        .count();
    // Both may succeed only one after the other; normally the second is refused.
    assert!(
        refused == 1 && (codes == (Some(0), Some(1)) || codes == (Some(1), Some(0)))
            || codes == (Some(0), Some(0)),
        "{codes:?}: {}\n{}",
        String::from_utf8_lossy(&a.stderr),
        String::from_utf8_lossy(&b.stderr)
    );
    let s: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(
        s["runs"].as_u64().unwrap() as usize,
        rows(&out.join("runs.csv"))
    );
    assert!(!out.join(".slipwatch.lock").exists());
}

#[test]
fn a_grid_sweep_runs_every_point_shards_and_merges() {
    let dir = tempfile::tempdir().unwrap();
    let grid =
        "\n[sweep.grid]\n\"filter.particles\" = [30, 300]\n\"detector.warmup_steps\" = [10, 20]\n";
    let sc = scenario_file(dir.path(), "g.toml", &[], grid);
    let ls = validate::load(&sc).unwrap();
    let (world, _) = validate::validate(&ls).unwrap();
    let d = |s: &str| dir.path().join(s);
    let whole = monte_carlo::sweep(&ls, &world, &opts(d("whole"), 3, 2, None)).unwrap();
    assert_eq!((whole.runs, whole.grid.len()), (12, 4));
    assert_eq!(
        whole.meta.grid,
        ["detector.warmup_steps", "filter.particles"]
    );
    let csv = read(&d("whole").join("runs.csv"));
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with(",status,error,detector.warmup_steps,filter.particles"),
        "{header}"
    );
    // Runs 3..6 are point 1: warmup 10, 300 particles.
    assert!(csv.lines().nth(4).unwrap().ends_with(",10,300"), "{csv}");
    let grid_csv = read(&d("whole").join("grid.csv"));
    assert_eq!(grid_csv.lines().count(), 5, "{grid_csv}");
    assert!(
        grid_csv.lines().nth(3).unwrap().starts_with("2,20,30,3,"),
        "{grid_csv}"
    );
    assert!(d("whole").join("grid.png").exists());
    // Every point sees the same seeds (paired comparison).
    let seeds: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(seeds[0..3], seeds[9..12]);
    for i in 1..=3 {
        let sh = Some(Shard { index: i, count: 3 });
        monte_carlo::sweep(&ls, &world, &opts(d(&format!("s{i}")), 3, 1, sh)).unwrap();
    }
    monte_carlo::merge(&[d("s3"), d("s1"), d("s2")], &d("merged")).unwrap();
    for f in ["runs.csv", "summary.json", "grid.csv"] {
        assert_eq!(read(&d("whole").join(f)), read(&d("merged").join(f)), "{f}");
    }
}

#[test]
fn usage_errors_of_sweep() {
    let o = bin()
        .args(["sweep", "default", "--runs", "0"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = bin()
        .args(["sweep", "merge", "a", "-o", "b", "--runs", "5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--runs"));
}

#[test]
fn shard_syntax() {
    assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
    for bad in ["0/4", "5/4", "x/2", "3"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

/// Issue 14: the re-lock study (`maps/studies/continue.toml`, no halt, μ = 0 slip) on a
/// few runs: after every fault window the estimate is back within 1 cm within 5 steps for
/// good, and no wall contact starts on a stale estimate. docs/results/continue.md has the 200-run sweep.
#[test]
fn continue_study_relocks_after_every_window() {
    let sc = root().join("maps/studies/continue.toml");
    let ls = validate::load(&sc).unwrap();
    let (world, _) = validate::validate(&ls).unwrap();
    let mut windows = 0;
    for i in 0..6 {
        let r = monte_carlo::one_run(&ls.scenario, &world, i);
        assert!(!r.failed(), "run {i}: {:?}", r.error);
        windows += r.recovery_windows;
        assert_eq!(r.recovery_late, 0, "run {i}: {r:?}");
        assert!(r.recovery_steps.is_some_and(|s| s <= 5), "run {i}: {r:?}");
        assert_eq!(r.stale_contacts, 0, "run {i}: {r:?}");
    }
    // Six runs on the spill route with a drawn slip: at least one window each.
    assert!(windows >= 6, "{windows}");
}

/// A robot that meets the spill before its drawn fault starts: the alarm is the floor's, and
/// the CLI's runs.csv and summary score it so (`alarm_cause`), not against the fault.
#[test]
fn an_alarm_raised_by_the_floor_before_the_fault_is_scored_as_the_floor() {
    let dir = tempfile::tempdir().unwrap();
    // The route crosses the spill at about 31 s; every fault is drawn to start after 38 s.
    let sc = scenario_file(
        dir.path(),
        "s.toml",
        &[
            ("duration = 20.0", "duration = 45.0"),
            (
                "onset = [5.0, 12.0]\nfault_free_fraction = 0.25",
                "onset = [38.0, 42.0]\nfault_free_fraction = 0.0",
            ),
        ],
        "",
    );
    let out = dir.path().join("out");
    let o = bin()
        .args(["sweep", "--runs", "3", "--jobs", "2", "-o"])
        .arg(&out)
        .arg(&sc)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, recs) = slipwatch::sweep::stats::parse_csv(&read(&out.join("runs.csv"))).unwrap();
    assert_eq!(recs.len(), 3);
    for r in &recs {
        assert_eq!(r.fault, "slip");
        let t = r.detection.unwrap() as f64 * 0.1;
        assert!(t < r.fault_start.unwrap(), "{r:?}");
        assert_eq!(r.alarm_cause, "floor", "{r:?}");
    }
    let s: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let row = slipwatch::sweep::stats::FLOOR_FIRST;
    let counted: u64 = s["confusion"][row]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(counted, 3, "{}", s["confusion"]);
    assert!(
        s["confusion"].get("slip/both").is_none(),
        "{}",
        s["confusion"]
    );
    assert_eq!(s["diagnosis"][row]["detected"].as_u64(), Some(3));
    assert!(s["diagnosis"].get("slip").is_none(), "{}", s["diagnosis"]);
}

#[test]
fn merge_checks_run_indices_and_never_writes_over_a_shard() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario_file(
        dir.path(),
        "s.toml",
        &[("duration = 20.0", "duration = 6.0")],
        "",
    );
    let d = |s: &str| dir.path().join(s);
    for (shard, out) in [("1/2", "a"), ("2/2", "b")] {
        let o = bin()
            .args([
                "sweep", "--runs", "4", "--jobs", "1", "--shard", shard, "-o",
            ])
            .arg(d(out))
            .arg(&sc)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let merge = |out: &str| {
        bin()
            .args(["sweep", "merge"])
            .arg(d("a"))
            .arg(d("b"))
            .arg("-o")
            .arg(d(out))
            .output()
            .unwrap()
    };
    // Into one of its own shards: refused, the shard intact.
    let before = read(&d("a/runs.csv"));
    let o = merge("a");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is one of the shards being merged"));
    assert_eq!(read(&d("a/runs.csv")), before);
    // Run 99 in place of run 2: as many rows, the wrong runs.
    let edited: String = before
        .lines()
        .map(|l| match l.strip_prefix("2,") {
            Some(rest) => format!("99,{rest}\n"),
            None => format!("{l}\n"),
        })
        .collect();
    assert_ne!(edited, before);
    std::fs::write(d("a/runs.csv"), edited).unwrap();
    let o = merge("m");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("holds run 99, where shard 1/2 of this sweep has run 2"),
        "{err}"
    );
    assert!(!d("m").exists());
}

#[test]
fn resume_into_a_missing_folder_is_refused_and_creates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario_file(dir.path(), "s.toml", &[], "");
    let out = dir.path().join("nowhere/sweep");
    let o = bin()
        .args(["sweep", "--runs", "2", "--resume", "-o"])
        .arg(&out)
        .arg(&sc)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("nothing to resume"), "{err}");
    assert!(!dir.path().join("nowhere").exists());
}

#[test]
fn a_grid_whose_point_count_overflows_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // 64 keys × 2 values: 2⁶⁴ points, which a plain product wraps to 0 ("0 runs").
    let mut grid = String::from("\n[sweep.grid]\n");
    for k in 0..64 {
        grid += &format!("\"x.k{k:02}\" = [1, 2]\n");
    }
    let sc = scenario_file(dir.path(), "g.toml", &[], &grid);
    let out = dir.path().join("out");
    let o = bin()
        .args(["sweep", "--runs", "1", "-o"])
        .arg(&out)
        .arg(&sc)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("more than the 100000 allowed"), "{err}");
}

#[test]
fn an_edited_input_file_splits_shards_and_refuses_a_resume_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let maps = root().join("maps");
    let zones = dir.path().join("spill.toml");
    std::fs::copy(maps.join("spill.toml"), &zones).unwrap();
    let sc = scenario_file(
        dir.path(),
        "s.toml",
        &[("duration = 20.0", "duration = 6.0")],
        "",
    );
    let text = read(&sc).replace(&format!("{:?}", maps.join("spill.toml")), "\"spill.toml\"");
    std::fs::write(&sc, text).unwrap();
    let d = |s: &str| dir.path().join(s);
    let sweep = |shard: &str, out: &str, resume: bool| {
        let mut c = bin();
        c.args([
            "sweep", "--runs", "2", "--jobs", "1", "--shard", shard, "-o",
        ])
        .arg(d(out))
        .arg(&sc);
        if resume {
            c.arg("--resume");
        }
        c.output().unwrap()
    };
    assert_eq!(sweep("1/2", "a", false).status.code(), Some(0));
    // The same scenario, the zone file's μ edited from 0.03 to 0.6.
    let edited = read(&zones).replace("friction = 0.03", "friction = 0.6");
    assert_ne!(edited, read(&zones));
    std::fs::write(&zones, edited).unwrap();
    assert_eq!(sweep("2/2", "b", false).status.code(), Some(0));
    let o = bin()
        .args(["sweep", "merge"])
        .arg(d("a"))
        .arg(d("b"))
        .arg("-o")
        .arg(d("m"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("inputs.spill.toml"), "{err}");
    let o = sweep("1/2", "a", true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("inputs.spill.toml"), "{err}");
}

#[test]
fn sweep_zones_that_cannot_be_drawn_fail_the_runs() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario_file(
        dir.path(),
        "z.toml",
        &[
            ("duration = 20.0", "duration = 6.0"),
            (
                "onset = [5.0, 12.0]",
                "onset = [3.0, 4.0]\nzones = { count = [1, 1], radius = [100, 200], friction = [0.01, 0.02] }",
            ),
        ],
        "",
    );
    let out = dir.path().join("out");
    let o = bin()
        .args(["sweep", "--runs", "2", "--jobs", "1", "-o"])
        .arg(&out)
        .arg(&sc)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("2 of 2 runs failed"), "{err}");
    assert!(read(&out.join("runs.csv")).contains("could not be placed"));
}

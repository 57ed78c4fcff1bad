//! One table of hostile output-folder layouts, tried against every command that writes
//! a folder (`run`, `plan`, `sweep`, `sweep merge`) and against `test`: foreign files,
//! symbolic links out of the folder, another command's folder, a lock naming a live pid.
//! Whatever the layout, no file a command did not make is deleted or changed, nothing
//! outside the folder is touched, and a refusal says why.

use crate::common::{bin, clean_text, root, with_absolute_maps};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A short clean scenario (a run, plan and 2-run sweep take a second or two).
fn scenario(dir: &Path) -> PathBuf {
    let text = clean_text().replace("duration = 60.0", "duration = 6.0");
    let p = dir.join("clean.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Cmd {
    Run,
    Plan,
    Sweep,
    Merge,
}

const CMDS: [Cmd; 4] = [Cmd::Run, Cmd::Plan, Cmd::Sweep, Cmd::Merge];

impl Cmd {
    fn is_sweep(self) -> bool {
        matches!(self, Cmd::Sweep | Cmd::Merge)
    }
}

struct Env {
    _t: tempfile::TempDir,
    root: PathBuf,
    sc: PathBuf,
    /// A finished 2-run sweep, the shard `merge` reads.
    shard: PathBuf,
}

fn env() -> Env {
    let t = tempfile::tempdir().unwrap();
    let root = t.path().to_path_buf();
    let sc = scenario(&root);
    let shard = root.join("shard");
    let o = invoke(Cmd::Sweep, &sc, &shard, &shard);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    Env {
        _t: t,
        root,
        sc,
        shard,
    }
}

fn invoke(c: Cmd, sc: &Path, out: &Path, shard: &Path) -> std::process::Output {
    let mut cmd = bin();
    match c {
        Cmd::Run => cmd
            .arg("run")
            .arg(sc)
            .args(["--frames", "camera", "-o"])
            .arg(out),
        Cmd::Plan => cmd.arg("plan").arg(sc).arg("-o").arg(out),
        Cmd::Sweep => cmd
            .arg("sweep")
            .arg(sc)
            .args(["--runs", "2", "--jobs", "1", "-o"])
            .arg(out),
        Cmd::Merge => cmd.args(["sweep", "merge"]).arg(shard).arg("-o").arg(out),
    };
    cmd.output().unwrap()
}

/// Every file under `dir` (not following links) with its bytes; links as their target.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut m = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd {
            let p = e.unwrap().path();
            let meta = std::fs::symlink_metadata(&p).unwrap();
            if meta.file_type().is_symlink() {
                let t = std::fs::read_link(&p).unwrap();
                m.insert(p, t.to_string_lossy().as_bytes().to_vec());
            } else if meta.is_dir() {
                stack.push(p);
            } else {
                m.insert(p.clone(), std::fs::read(&p).unwrap());
            }
        }
    }
    m
}

/// What a layout must lead to.
#[derive(Debug, PartialEq)]
enum Want {
    /// Exit 0, and the named foreign files kept.
    Ok,
    /// Exit 1 with a message containing this, nothing in the folder changed.
    Refused(&'static str),
}

struct Layout {
    name: &'static str,
    /// Build the layout in `out` (files outside go under `outside`); returns the
    /// foreign files that must survive unchanged.
    build: fn(&Env, Cmd, &Path, &Path),
    want: fn(Cmd) -> Want,
}

fn write(p: &Path, text: &str) {
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

/// The files of issue 25's first item: a user's own files with output names.
const USER_FILES: &[&str] = &[
    "summary.json",
    "trace.csv",
    "runs.csv",
    "scenario.json",
    "grid.csv",
    "roadmap.png",
    "path.csv",
    "frames/camera_00001.png",
    "frames/index.csv",
];

/// Make `out` a folder of command `c` (by running it).
fn made_by(env: &Env, c: Cmd, out: &Path) {
    let o = invoke(c, &env.sc, out, &env.shard);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn layouts() -> Vec<Layout> {
    vec![
        Layout {
            name: "a user's files with output names, no record",
            build: |_, _, out, _| {
                for f in USER_FILES {
                    write(&out.join(f), "mine");
                }
            },
            want: |_| Want::Refused("holds no record of slipwatch outputs"),
        },
        Layout {
            name: "one unrelated user file",
            build: |_, _, out, _| write(&out.join("notes.txt"), "mine"),
            want: |_| Want::Refused("is not empty"),
        },
        Layout {
            name: "our own earlier folder with user files beside",
            build: |env, c, out, _| {
                made_by(env, c, out);
                write(&out.join("notes.txt"), "mine");
                write(&out.join("frames/keep.txt"), "mine");
            },
            want: |_| Want::Ok,
        },
        Layout {
            name: "the other kind of folder (a run's for a sweep, a sweep's for a run)",
            build: |env, c, out, _| {
                made_by(env, if c.is_sweep() { Cmd::Run } else { Cmd::Sweep }, out)
            },
            want: |c| {
                Want::Refused(if c.is_sweep() {
                    "holds the outputs of a run"
                } else {
                    "holds the outputs of a sweep"
                })
            },
        },
        Layout {
            name: "frames a link to a folder outside",
            build: |env, c, out, outside| {
                made_by(env, c, out);
                let _ = std::fs::remove_dir_all(out.join("frames"));
                write(&outside.join("camera_00000.png"), "theirs");
                write(&outside.join("index.csv"), "theirs");
                std::os::unix::fs::symlink(outside, out.join("frames")).unwrap();
            },
            want: |c| {
                if c.is_sweep() || c == Cmd::Plan {
                    // Not a name they write; the link is left as it is.
                    Want::Ok
                } else {
                    Want::Refused("`frames` is a symbolic link")
                }
            },
        },
        Layout {
            name: "an output replaced by a link to a file outside",
            build: |env, c, out, outside| {
                made_by(env, c, out);
                let f = if c == Cmd::Plan {
                    "path.csv"
                } else {
                    "summary.json"
                };
                std::fs::remove_file(out.join(f)).unwrap();
                write(&outside.join("victim.json"), "theirs");
                std::os::unix::fs::symlink(outside.join("victim.json"), out.join(f)).unwrap();
            },
            want: |_| Want::Refused("is a symbolic link"),
        },
        Layout {
            name: "a user file where an output of this command goes, in a folder of the same kind",
            build: |env, c, out, _| {
                // A plan's folder holds no trace.csv; a merged sweep's has runs.csv.
                made_by(env, Cmd::Plan, out);
                write(&out.join("trace.csv"), "mine");
                let _ = c;
            },
            want: |c| {
                if c == Cmd::Run {
                    Want::Refused("`trace.csv` is in the way")
                } else if c.is_sweep() {
                    Want::Refused("holds the outputs of a run")
                } else {
                    Want::Ok
                }
            },
        },
        Layout {
            name: "a user file under an output name our last run did not write",
            build: |env, c, out, _| {
                made_by(env, c, out);
                // No grid, no mcap log: the record no longer names these.
                let f = if c.is_sweep() { "grid.csv" } else { "run.mcap" };
                write(&out.join(f), "mine");
            },
            want: |c| {
                if c == Cmd::Plan {
                    Want::Ok
                } else if c.is_sweep() {
                    Want::Refused("`grid.csv` is in the way")
                } else {
                    Want::Refused("`run.mcap` is in the way")
                }
            },
        },
        Layout {
            name: "a lock file naming pid 1 (alive), left by a killed writer",
            build: |_, _, out, _| write(&out.join(".slipwatch.lock"), "1\n"),
            want: |_| Want::Ok,
        },
        Layout {
            name: "the output path is a file",
            build: |_, _, out, _| write(out, "mine"),
            want: |_| Want::Refused("not a folder"),
        },
    ]
}

#[test]
fn every_command_against_every_hostile_layout() {
    let env = env();
    let mut failures = Vec::new();
    for (i, l) in layouts().iter().enumerate() {
        for c in CMDS {
            let case = env.root.join(format!("case{i}-{c:?}"));
            let (out, outside) = (case.join("out"), case.join("outside"));
            std::fs::create_dir_all(&outside).unwrap();
            (l.build)(&env, c, &out, &outside);
            let before = snapshot(&case);
            let o = invoke(c, &env.sc, &out, &env.shard);
            let err = String::from_utf8_lossy(&o.stderr).into_owned();
            let after = snapshot(&case);
            let want = (l.want)(c);
            let what = format!("{} / {c:?}", l.name);
            if err.contains("panicked") {
                failures.push(format!("{what}: panicked: {err}"));
                continue;
            }
            // Nothing outside the folder changes, ever.
            let outside_of = |m: &BTreeMap<PathBuf, Vec<u8>>| {
                m.iter()
                    .filter(|(p, _)| p.starts_with(&outside))
                    .map(|(p, b)| (p.clone(), b.clone()))
                    .collect::<Vec<_>>()
            };
            if outside_of(&before) != outside_of(&after) {
                failures.push(format!("{what}: changed files outside the folder"));
            }
            match want {
                Want::Refused(msg) => {
                    if o.status.code() != Some(1) || !err.contains(msg) {
                        failures.push(format!(
                            "{what}: wanted a refusal with `{msg}`, got {:?}: {err}",
                            o.status.code()
                        ));
                    }
                    if before != after {
                        failures.push(format!("{what}: a refused command changed the folder"));
                    }
                }
                Want::Ok => {
                    if o.status.code() != Some(0) {
                        failures.push(format!("{what}: failed: {err}"));
                    }
                    // Files the command did not make are kept byte for byte.
                    for (p, b) in &before {
                        let name = p.file_name().unwrap().to_string_lossy();
                        let user = name == "notes.txt" || name == "keep.txt";
                        if user && after.get(p) != Some(b) {
                            failures.push(format!("{what}: {} changed", p.display()));
                        }
                    }
                    if out.join(".slipwatch.lock").exists() {
                        failures.push(format!("{what}: lock left behind"));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn test_never_writes_into_the_folders_it_reads_and_survives_link_loops() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join("suite");
    std::fs::create_dir_all(d.join("sub")).unwrap();
    let text = std::fs::read_to_string(scenario(&d))
        .unwrap()
        .replace("goal_reached = true", "goal_reached = false");
    std::fs::write(d.join("sub/clean.toml"), text).unwrap();
    std::fs::remove_file(d.join("clean.toml")).unwrap();
    // Two link loops (each to an ancestor) and a link out of the folder.
    std::os::unix::fs::symlink(&d, d.join("sub/loop1")).unwrap();
    std::os::unix::fs::symlink(d.join("sub"), d.join("sub/loop2")).unwrap();
    std::os::unix::fs::symlink(t.path(), d.join("up")).unwrap();
    write(&d.join("notes.txt"), "mine");
    let before = snapshot(t.path());
    let o = bin()
        .arg("test")
        .arg(&d)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The one scenario runs once, however many links lead to it.
    assert_eq!(out.matches("PASS").count(), 1, "{out}");
    assert_eq!(before, snapshot(t.path()));
}

#[test]
fn a_run_never_deletes_its_own_input_and_plan_validates_first() {
    let t = tempfile::tempdir().unwrap();
    let sc = scenario(t.path());
    let learn = t.path().join("learn");
    // The default scenario detects its oil spill and learns a zone into `learn`.
    let default =
        with_absolute_maps(&std::fs::read_to_string(root().join("maps/default.toml")).unwrap());
    let first = t.path().join("first.toml");
    std::fs::write(&first, &default).unwrap();
    let o = invoke(Cmd::Run, &first, &learn, &learn);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let zones = learn.join("learned_zones.toml");
    let bytes = std::fs::read(&zones).expect("the default run learns a zone");
    // The next run (no spill, no injected fault) plans around it, reading it from the folder it
    // writes into, and detects nothing: its input must survive.
    let (a, b) = (
        default.find("[floor]").unwrap(),
        default.find("[camera]").unwrap(),
    );
    let no_fault = format!("{}{}", &default[..a], &default[b..]);
    let text = no_fault.replacen(
        "[planner]\n",
        &format!("[planner]\navoid = [{:?}]\n", zones.to_str().unwrap()),
        1,
    );
    let sc2 = t.path().join("avoid.toml");
    std::fs::write(&sc2, text).unwrap();
    let o = invoke(Cmd::Run, &sc2, &learn, &learn);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(learn.join("summary.json")).unwrap())
            .unwrap();
    let now = std::fs::read(&zones).expect("the run deleted its own input");
    assert!(s["detection"].is_null(), "{s}");
    assert_eq!(now, bytes, "the input was replaced");
    // A name `check` refuses never becomes a path for `plan`.
    for name in ["/abs/victim", "../../escaped", "two\\nlines"] {
        let text = std::fs::read_to_string(&sc)
            .unwrap()
            .replace("name = \"clean-route\"", &format!("name = \"{name}\""));
        let p = t.path().join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let o = bin()
            .current_dir(t.path())
            .arg("plan")
            .arg(&p)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(err.contains("name"), "{name}: {err}");
        assert!(!t.path().join("out").exists() && !Path::new("/abs/victim").exists());
    }
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let t = tempfile::tempdir().unwrap();
    let sc = scenario(t.path());
    let args: Vec<&Path> = std::iter::repeat_n(sc.as_path(), 200).collect();
    let mut child = bin()
        .arg("check")
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Read one byte, then close the pipe, as `| head -c1` does.
    use std::io::Read;
    let mut one = [0u8; 1];
    child.stdout.take().unwrap().read_exact(&mut one).unwrap();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
}

#[test]
fn a_test_file_runs_or_is_skipped_for_no_expectations_or_fails() {
    let t = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(scenario(t.path()))
        .unwrap()
        .replace("goal_reached = true", "goal_reached = false");
    let no_expect = base[..base.find("[expect]").unwrap()].to_string();
    // (file, contents, wanted tag)
    let cases = [
        ("ok.toml", base.clone(), "PASS"),
        ("upper.TOML", base.clone(), "PASS"),
        ("none.toml", no_expect.clone(), "SKIP"),
        ("plural.toml", base.replace("[expect]", "[expects]"), "FAIL"),
        ("capital.toml", base.replace("[expect]", "[Expect]"), "FAIL"),
        (
            "after_output.toml",
            no_expect.clone() + "[output]\nframes = \"none\"\nexpect = { detected = false }\n",
            "FAIL",
        ),
        ("empty.toml", no_expect.clone() + "[expect]\n", "FAIL"),
    ];
    for (name, text, want) in &cases {
        let d = t.path().join(name.replace('.', "_"));
        std::fs::create_dir(&d).unwrap();
        std::fs::write(d.join(name), text).unwrap();
        let o = bin().arg("test").arg(&d).output().unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(out.contains(&format!("{want} ")), "{name}: {out}{err}");
        let code = if *want == "PASS" { 0 } else { 1 };
        assert_eq!(o.status.code(), Some(code), "{name}: {out}{err}");
    }
}

#[test]
fn a_fifo_named_as_an_input_is_refused_not_waited_on() {
    let t = tempfile::tempdir().unwrap();
    let fifo = t.path().join("zones.toml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let text = std::fs::read_to_string(scenario(t.path())).unwrap()
        + &format!("\n[planner]\navoid = [{:?}]\n", fifo.to_str().unwrap());
    let sc = t.path().join("fifo.toml");
    std::fs::write(&sc, text).unwrap();
    let mut child = bin()
        .arg("check")
        .arg(&sc)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() > 30 {
            child.kill().unwrap();
            panic!("check blocked on a FIFO");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("not a regular file"), "{err}");
}

/// A disk that fills up under a viewer log (`--log mcap` or `ros2`): the run fails with the
/// operating system's reason, names the file, and leaves no temporary file behind (a full
/// log is 15 MB and more). The full disk is a file-size limit (`RLIMIT_FSIZE`, with
/// SIGXFSZ ignored so writes fail with EFBIG instead of killing the process).
#[test]
fn a_full_disk_under_the_viewer_log_leaves_no_temporary_file() {
    use std::os::unix::process::CommandExt;
    for form in ["mcap", "ros2"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let mut cmd = bin();
        cmd.args(["run", "--frames", "none", "--log", form, "-o"])
            .arg(&out);
        // SAFETY: between fork and exec the hook only calls two async-signal-safe
        // functions on its own data.
        unsafe {
            cmd.pre_exec(|| {
                let limit = libc::rlimit {
                    rlim_cur: 1 << 20,
                    rlim_max: 1 << 20,
                };
                libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
                if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let o = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{form}: {err}");
        assert!(err.contains("run.mcap"), "{form}: {err}");
        assert!(
            err.contains("File too large"),
            "{form}: the OS's reason: {err}"
        );
        let left: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect();
        assert!(left.is_empty(), "{form}: left behind {left:?}");
    }
}

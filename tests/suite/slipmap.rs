//! The slip map (`on_fault = "replan"`): what a run learns about the floor, how the
//! replan uses it, and how later runs start from it.
//!
//! The quick tests run the case that motivated the map: a 15 × 10 m room (generated
//! here), a wall with a gap and a 2 × 2.5 m ice sheet just past it. The studies behind
//! `#[ignore]` draw irregular patches (rectangles, polygons, strips across the way,
//! two patches touching) on three maps, chain runs over the same patches (fleet
//! learning), and count slippery cells learned on clean floors and under hardware
//! faults; docs/results/slip_map.md gives their commands and tables. Counts come from
//! `SLIPMAP_RUNS` (default: the counts the issue asks for); `SLIPMAP_BASELINE=<binary>`
//! also runs another slipwatch binary on the very same scenario files (today's circles).

use crate::common::root;
use rand::RngExt;
use slipwatch::run::{LoopOptions, RunData, simulate};
use slipwatch::scenario::LoadedScenario;
use slipwatch::world::World;
use std::path::{Path, PathBuf};

/// A 15 × 10 m room at 5 cm, its walls 10 cm thick, a wall at x = 5 m with a 1.5 m gap
/// at y = 4.25…5.75 m. Written into `dir` as `room.yaml` + `room.png`.
fn room(dir: &Path) -> PathBuf {
    let (w, h, res) = (300u32, 200u32, 0.05);
    let img = image::GrayImage::from_fn(w, h, |x, row| {
        let y = (f64::from(h - 1 - row) + 0.5) * res;
        let border = x < 2 || row < 2 || x >= w - 2 || row >= h - 2;
        let wall = (100..104).contains(&x) && !(4.25..=5.75).contains(&y);
        image::Luma([if border || wall { 0 } else { 254 }])
    });
    img.save(dir.join("room.png")).unwrap();
    std::fs::write(
        dir.join("room.yaml"),
        "image: room.png\nmode: trinary\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
    )
    .unwrap();
    dir.join("room.yaml")
}

/// A slip patch, as a `[[zone]]` TOML table body (shape, geometry, friction).
#[derive(Debug, Clone)]
struct Patch {
    toml: String,
    /// Whether a point lies on it.
    poly: Vec<[f64; 2]>,
    mu: f64,
}

impl Patch {
    fn rect(min: [f64; 2], max: [f64; 2], mu: f64) -> Patch {
        Patch {
            toml: format!(
                "shape = \"rect\"\nmin = [{:.3}, {:.3}]\nmax = [{:.3}, {:.3}]\nfriction = {mu:.4}\n",
                min[0], min[1], max[0], max[1]
            ),
            poly: vec![min, [max[0], min[1]], max, [min[0], max[1]]],
            mu,
        }
    }

    fn polygon(pts: Vec<[f64; 2]>, mu: f64) -> Patch {
        let list: Vec<String> = pts
            .iter()
            .map(|p| format!("[{:.3}, {:.3}]", p[0], p[1]))
            .collect();
        Patch {
            toml: format!(
                "shape = \"polygon\"\npoints = [{}]\nfriction = {mu:.4}\n",
                list.join(", ")
            ),
            poly: pts,
            mu,
        }
    }

    fn contains(&self, p: [f64; 2]) -> bool {
        slipwatch::world::friction::point_in_polygon(&self.poly, p[0], p[1])
    }

    fn bbox(&self) -> [f64; 4] {
        slipwatch::world::friction::bbox_of(&self.poly)
    }
}

/// The text of a scenario on map `yaml` from `start` to `goal` with `patches` on the
/// floor; `known` lists them in `[planner] avoid` (a file written beside it).
struct Case {
    name: String,
    yaml: PathBuf,
    seed: u64,
    start: [f64; 3],
    goal: [f64; 2],
    patches: Vec<Patch>,
    extra: String,
}

impl Case {
    fn text(&self, duration: f64, avoid: Option<&Path>, slip_map: Option<&Path>) -> String {
        let mut t = format!(
            "name = \"{}\"\nseed = {}\nduration = {duration:.1}\n\n[map]\nyaml = {:?}\n\n[task]\nstart = [{:.3}, {:.3}, {:.3}]\ngoal = [{:.3}, {:.3}]\n\n[planner]\n",
            self.name,
            self.seed,
            self.yaml,
            self.start[0],
            self.start[1],
            self.start[2],
            self.goal[0],
            self.goal[1]
        );
        if let Some(a) = avoid {
            t += &format!("avoid = [{a:?}]\n");
        }
        if let Some(m) = slip_map {
            t += &format!("slip_map = {m:?}\n");
        }
        t += "\n[detector]\nkind = \"cusum\"\non_fault = \"replan\"\n\n";
        for p in &self.patches {
            t += "[[floor.zone]]\n";
            t += &p.toml;
            t += "\n";
        }
        t + &self.extra
    }

    fn patch_file(&self) -> String {
        self.patches
            .iter()
            .map(|p| format!("[[zone]]\n{}\n", p.toml))
            .collect()
    }
}

/// Load and run scenario `text` (written as `name.toml` in `dir`); `None` if it does
/// not load or plan (no route).
fn run(dir: &Path, name: &str, text: &str) -> Option<(RunData, World)> {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let ls = LoadedScenario::from_path(&path).ok()?;
    let world = World::build(&ls).ok()?;
    let data = simulate(&ls.scenario, &world, &LoopOptions::default()).ok()?;
    Some((data, world))
}

/// As [`run`], with an oracle: at the first detection the true `patches` are handed to
/// the robot's slip map (every cell they touch marked slippery), so from the first
/// replan on it plans around the whole of them. A lower bound for a learner: what is
/// left is the first contact and the slide it cannot avoid.
fn run_oracle(dir: &Path, name: &str, text: &str, patches: &[Patch]) -> Option<RunData> {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let ls = LoadedScenario::from_path(&path).ok()?;
    let world = World::build(&ls).ok()?;
    let mut session =
        slipwatch::run::Session::new(&ls.scenario, &world, &LoopOptions::default(), None).ok()?;
    let mut told = false;
    while !session.is_over() {
        session.step(None).ok()?;
        if !told && session.detection().is_some() {
            told = true;
            let map = session.slip_map_mut();
            let step = map.resolution() / 4.0;
            for p in patches {
                let b = p.bbox();
                let (nx, ny) = (
                    ((b[2] - b[0]) / step).ceil() as usize,
                    ((b[3] - b[1]) / step).ceil() as usize,
                );
                for j in 0..=ny {
                    for i in 0..=nx {
                        let q = [b[0] + i as f64 * step, b[1] + j as f64 * step];
                        if p.contains(q) {
                            map.slip(q, p.mu);
                        }
                    }
                }
            }
        }
    }
    session.finish().ok()
}

/// Why a run did not reach the goal: the last give-up or halt event, else the clock.
fn why_failed(d: &RunData) -> String {
    use slipwatch::run::summary::EventKind;
    d.summary
        .events
        .iter()
        .rev()
        .find(|e| matches!(e.kind, EventKind::GaveUp | EventKind::Halted))
        .map_or_else(
            || {
                let last = d.summary.events.last();
                format!(
                    "out of time ({} replans; last event {:?} at {:.1} s)",
                    d.summary.replans,
                    last.map(|e| e.detail.as_str()),
                    last.map_or(0.0, |e| e.t)
                )
            },
            |e| format!("{:?} at {:.1} s: {}", e.kind, e.t, e.detail),
        )
}

/// Run `text` with another slipwatch binary; its summary.
fn run_cli(bin: &Path, dir: &Path, name: &str, text: &str) -> Option<serde_json::Value> {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    let out = dir.join(name);
    let o = std::process::Command::new(bin)
        .arg("run")
        .arg(&path)
        .arg("-o")
        .arg(&out)
        .args(["--frames", "none"])
        .output()
        .ok()?;
    if !o.status.success() {
        return None;
    }
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).ok()?).ok()
}

fn detections(events: &[slipwatch::run::summary::Event]) -> usize {
    events
        .iter()
        .filter(|e| e.kind == slipwatch::run::summary::EventKind::Detected)
        .count()
}

/// Detections whose evidence (the alarm step or the 20 before it) lies on slippery floor.
fn detections_on_patch(d: &RunData) -> usize {
    d.summary
        .events
        .iter()
        .filter(|e| e.kind == slipwatch::run::summary::EventKind::Detected)
        .filter(|e| {
            let end = e.step.min(d.rows.len());
            d.rows[end.saturating_sub(21)..end]
                .iter()
                .any(|r| r.on_slippery_floor)
        })
        .count()
}

/// The motivating case: the room, the ice sheet past the gap, start and goal either side.
fn ice_case(dir: &Path) -> Case {
    Case {
        name: "room-ice".into(),
        yaml: room(dir),
        seed: 1,
        start: [1.5, 5.0, 0.0],
        goal: [13.5, 5.0],
        patches: vec![Patch::rect([6.0, 3.9], [8.0, 6.4], 0.01)],
        extra: String::new(),
    }
}

#[test]
fn the_ice_past_the_gap_is_learned_as_a_sheet_and_a_later_run_starts_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let case = ice_case(d);
    std::fs::write(d.join("patch.toml"), case.patch_file()).unwrap();
    let (known, _) = run(
        d,
        "known",
        &case.text(120.0, Some(&d.join("patch.toml")), None),
    )
    .unwrap();
    assert!(known.summary.goal_reached);
    assert_eq!(detections(&known.summary.events), 0);
    let (learn, world) = run(d, "learn", &case.text(120.0, None, None)).unwrap();
    let s = &learn.summary;
    println!(
        "known {:.1} s; learning {:.1} s, {} detections, {} replans",
        known.summary.time_s,
        s.time_s,
        detections(&s.events),
        s.replans
    );
    assert!(s.goal_reached, "{:#?}", s.events);
    // Circles learned six detections on this sheet (95.5 s); the map needs at most
    // two (measured: 2, 75.2 s).
    assert!(detections(&s.events) <= 2, "{:#?}", s.events);
    assert!(s.time_s < 80.0, "{}", s.time_s);
    // What it learned slippery lies on the sheet (cells of 0.2 m: within a cell of it).
    let cells = learn.slip_map.slippery_cells();
    assert!(!cells.is_empty());
    let near = |c: &[f64; 2]| c[0] > 5.8 && c[0] < 8.2 && c[1] > 3.7 && c[1] < 6.6;
    assert!(cells.iter().all(near), "{cells:?}");
    // Where it drove with full grip before the sheet (accelerating from the start) is
    // never slippery, and is saved as proven grippy (0).
    let m = &learn.slip_map;
    let gripped: Vec<[f64; 2]> = learn.rows[..30]
        .iter()
        .map(|r| [r.true_pose[0], r.true_pose[1] + 0.15])
        .filter(|p| m.cell(*p).is_some_and(|c| c.mu_lo >= m.full_grip_mu()))
        .collect();
    assert!(!gripped.is_empty());
    assert!(gripped.iter().all(|p| m.posterior(*p) < 0.5));
    // The saved map opens as a map_server map, and a run started from it goes round.
    let out = d.join("learn-out");
    slipwatch::run::write_outputs(&out, &world, &slipwatch_scenario(d, "learn"), &learn).unwrap();
    assert!(out.join("slip_map.pgm").is_file());
    let (next, _) = run(
        d,
        "next",
        &case.text(120.0, None, Some(&out.join("slip_map.yaml"))),
    )
    .unwrap();
    println!(
        "from the saved map: {:.1} s, {} detections",
        next.summary.time_s,
        detections(&next.summary.events)
    );
    assert!(next.summary.goal_reached);
    // It plans around what it learned from the first step. Here the rings of risk
    // around the learned cells close the gap's exit for the footprint, so the first
    // route passes beside the learned cells (the narrowest ring), and the sheet (taller
    // than what was learned) is met again (measured: 2 detections, 77.1 s).
    assert!(next.replanned.first().is_some_and(|p| p != &next.plan.path));
    assert!(
        detections(&next.summary.events) <= 2,
        "{:#?}",
        next.summary.events
    );
    assert!(next.summary.time_s < 80.0, "{}", next.summary.time_s);
}

fn slipwatch_scenario(dir: &Path, name: &str) -> slipwatch::scenario::Scenario {
    LoadedScenario::from_path(&dir.join(format!("{name}.toml")))
        .unwrap()
        .scenario
}

#[test]
fn a_saved_slip_map_with_the_wrong_mode_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let case = ice_case(d);
    std::fs::write(
        d.join("bad.yaml"),
        "image: room.png\nmode: trinary\nresolution: 0.2\norigin: [0.0, 0.0, 0.0]\n",
    )
    .unwrap();
    let path = d.join("s.toml");
    std::fs::write(&path, case.text(60.0, None, Some(&d.join("bad.yaml")))).unwrap();
    let ls = LoadedScenario::from_path(&path).unwrap();
    let e = World::build(&ls).unwrap_err().to_string();
    assert!(
        e.contains("bad.yaml") && e.contains("raw") && e.contains("planner.slip_map"),
        "{e}"
    );
}

// ---------------------------------------------------------------- chained sweeps

/// `slipwatch sweep` with `args`; (exit code, stderr).
fn sweep_cli(args: &[&std::ffi::OsStr]) -> (i32, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_slipwatch"))
        .arg("sweep")
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Run `k` of the sweep of scenario file `path`, started from slip map `map` (or the
/// scenario's own): what a chained sweep's run k must be.
fn sweep_run_from(path: &Path, k: u64, map: Option<&Path>) -> slipwatch::sweep::stats::RunRecord {
    let ls = LoadedScenario::from_path(path).unwrap();
    let mut world = World::build(&ls).unwrap();
    if let Some(m) = map {
        let src = slipwatch::scenario::Source::Dir(m.parent().unwrap().to_path_buf());
        let p = slipwatch::world::map::read_yaml(&src, Path::new(m.file_name().unwrap())).unwrap();
        world.slip_map = Some(slipwatch::world::map::load_grid(&src, &p).unwrap());
    }
    slipwatch::sweep::monte_carlo::one_run(&ls.scenario, &world, k)
}

#[test]
fn a_chained_sweep_starts_each_run_from_the_map_before_and_resumes_from_the_last_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut case = ice_case(d);
    case.extra = "[sweep]\nfault_free_fraction = 1.0\n".into();
    let path = d.join("chain.toml");
    std::fs::write(&path, case.text(120.0, None, None)).unwrap();
    let out = d.join("chain");
    let (code, err) = sweep_cli(&[
        path.as_os_str(),
        "--chain".as_ref(),
        "--runs".as_ref(),
        "3".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let (_, rows) = slipwatch::sweep::stats::parse_csv(&csv).unwrap();
    assert_eq!(rows.len(), 3);
    // Run 0 from the scenario's own (empty) map; run k from run k−1's saved map.
    let map = |k: u64| out.join(format!("maps/slip_map_{k:05}.yaml"));
    for k in 0..3u64 {
        assert!(map(k).is_file() && out.join(format!("maps/slip_map_{k:05}.pgm")).is_file());
        let prev = k.checked_sub(1).map(map);
        let alone = sweep_run_from(&path, k, prev.as_deref());
        let row = &rows[k as usize];
        assert_eq!(
            (
                alone.detection,
                alone.replans,
                alone.goal_reached,
                alone.mean_error
            ),
            (row.detection, row.replans, row.goal_reached, row.mean_error),
            "run {k}"
        );
    }
    // The first run learns the sheet, and the map matters: run 1 from an empty map is
    // another run.
    assert!(rows[0].replans > 0);
    let fresh = sweep_run_from(&path, 1, None);
    assert_ne!(
        (fresh.detection, fresh.replans, fresh.mean_error),
        (rows[1].detection, rows[1].replans, rows[1].mean_error)
    );

    // Interrupted after run 1 (its row and map whole): --resume continues from run 1's
    // map and gives the same bytes.
    let header_and_two: String = csv.lines().take(3).map(|l| format!("{l}\n")).collect();
    std::fs::write(out.join("runs.csv"), &header_and_two).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    std::fs::write(
        out.join("INCOMPLETE"),
        serde_json::to_string_pretty(&summary["meta"]).unwrap() + "\n",
    )
    .unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    std::fs::remove_file(map(2)).unwrap();
    let base = [
        path.as_os_str(),
        "--runs".as_ref(),
        "3".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
        "--resume".as_ref(),
    ];
    // Resuming a chained sweep without --chain is refused.
    let (code, err) = sweep_cli(&base);
    assert_ne!(code, 0);
    assert!(
        err.contains("chained sweep") && err.contains("--chain"),
        "{err}"
    );
    let mut with_chain = base.to_vec();
    with_chain.push("--chain".as_ref());
    let (code, err) = sweep_cli(&with_chain);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap(), csv);
    assert!(map(2).is_file());
}

#[test]
fn a_chained_sweep_refuses_jobs_and_shards_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let path = d.join("chain.toml");
    std::fs::write(&path, ice_case(d).text(60.0, None, None)).unwrap();
    let out = d.join("out");
    for (extra, want) in [
        (["--jobs", "2"], "--jobs 2 is refused"),
        (["--shard", "1/2"], "cannot be split into shards"),
    ] {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            path.as_os_str(),
            "--chain".as_ref(),
            "--runs".as_ref(),
            "2".as_ref(),
        ];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        args.extend(["-o".as_ref(), out.as_os_str()]);
        let (code, err) = sweep_cli(&args);
        assert_ne!(code, 0);
        assert!(err.contains(want) && err.contains("slip map"), "{err}");
    }
}

// ---------------------------------------------------------------- studies

fn runs(default: usize) -> usize {
    std::env::var("SLIPMAP_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn maps_dir() -> PathBuf {
    root().join("maps")
}

/// A start pose, a goal and the route planned between them.
type Task = ([f64; 3], [f64; 2], Vec<[f64; 2]>);

/// A free start and goal on `yaml` at least `min_dist` apart that the planner connects.
fn draw_task(yaml: &Path, dir: &Path, r: &mut impl RngExt, min_dist: f64) -> Option<Task> {
    let probe = Case {
        name: "probe".into(),
        yaml: yaml.to_path_buf(),
        seed: 0,
        start: [0.0; 3],
        goal: [0.0; 2],
        patches: vec![],
        extra: String::new(),
    };
    let ls0 = {
        let p = dir.join("probe.toml");
        std::fs::write(&p, probe.text(10.0, None, None)).unwrap();
        LoadedScenario::from_path(&p).ok()?
    };
    let world = World::build(&ls0).ok()?;
    let b = world.grid.bounds();
    for _ in 0..64 {
        let mut pick = || {
            [
                b[0] + 0.6 + (b[2] - b[0] - 1.2) * r.random::<f64>(),
                b[1] + 0.6 + (b[3] - b[1] - 1.2) * r.random::<f64>(),
            ]
        };
        let (a, g) = (pick(), pick());
        if (a[0] - g[0]).hypot(a[1] - g[1]) < min_dist {
            continue;
        }
        let mut s = ls0.scenario.clone();
        s.task.start = [a[0], a[1], (g[1] - a[1]).atan2(g[0] - a[0])];
        s.task.goal = g;
        if let Ok(p) = slipwatch::plan::plan(&s, &world) {
            return Some((s.task.start, g, p.path));
        }
    }
    None
}

/// The point at fraction `frac` of the way along `path`, and the way's direction there.
fn point_along(path: &[[f64; 2]], frac: f64) -> ([f64; 2], [f64; 2]) {
    let mut at = slipwatch::plan::path_length(path) * frac;
    for w in path.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if at <= l && l > 0.0 {
            let d = [(w[1][0] - w[0][0]) / l, (w[1][1] - w[0][1]) / l];
            return ([w[0][0] + d[0] * at, w[0][1] + d[1] * at], d);
        }
        at -= l;
    }
    (path[path.len() - 1], [1.0, 0.0])
}

/// Irregular patches on the route: kind `k` of rectangle, polygon, strip across the
/// way, two patches touching; 1–4 m across, μ 0.005–0.03.
fn draw_patches(k: usize, path: &[[f64; 2]], r: &mut impl RngExt) -> Vec<Patch> {
    let (c, d) = point_along(path, 0.35 + 0.3 * r.random::<f64>());
    let (mu1, mu2) = (
        0.005 + 0.025 * r.random::<f64>(),
        0.005 + 0.025 * r.random::<f64>(),
    );
    let span = |r: &mut dyn FnMut() -> f64| 1.0 + 3.0 * r();
    let mut u = || r.random::<f64>();
    match k % 4 {
        0 => {
            let (w, h) = (span(&mut u), span(&mut u));
            vec![Patch::rect(
                [c[0] - w / 2.0, c[1] - h / 2.0],
                [c[0] + w / 2.0, c[1] + h / 2.0],
                mu1,
            )]
        }
        1 => {
            let radius = span(&mut u) / 2.0;
            let rot = std::f64::consts::TAU * u();
            let pts = (0..7)
                .map(|i| {
                    let a = rot + std::f64::consts::TAU * i as f64 / 7.0;
                    let rr = radius * (0.6 + 0.4 * u());
                    [c[0] + rr * a.cos(), c[1] + rr * a.sin()]
                })
                .collect();
            vec![Patch::polygon(pts, mu1)]
        }
        2 => {
            // Across the way: thin along the route, long across it.
            let (along, across) = (0.5 + 0.7 * u(), 3.0 + 1.0 * u());
            let (w, h) = if d[0].abs() > d[1].abs() {
                (along, across)
            } else {
                (across, along)
            };
            vec![Patch::rect(
                [c[0] - w / 2.0, c[1] - h / 2.0],
                [c[0] + w / 2.0, c[1] + h / 2.0],
                mu1,
            )]
        }
        _ => {
            let (w1, h1, w2, h2) = (
                0.8 + 1.2 * u(),
                0.8 + 1.7 * u(),
                0.8 + 1.2 * u(),
                0.8 + 1.7 * u(),
            );
            let a = Patch::rect([c[0] - w1, c[1] - h1 / 2.0], [c[0], c[1] + h1 / 2.0], mu1);
            let b = Patch::rect(
                [c[0], c[1] - h2 / 2.0 + 0.3 * (u() - 0.5)],
                [c[0] + w2, c[1] + h2 / 2.0],
                mu2,
            );
            vec![a, b]
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[derive(Default)]
struct Tally {
    runs: usize,
    skipped: usize,
    reached: usize,
    ratio: Vec<f64>,
    per_patch: Vec<f64>,
    base_reached: usize,
    base_ratio: Vec<f64>,
    base_runs: usize,
    oracle_reached: usize,
    oracle_ratio: Vec<f64>,
}

/// The irregular-patch replan study on one map (see the module docs).
fn patch_study(map: &str, yaml: PathBuf, n: usize, dir: &Path) -> Tally {
    let baseline = std::env::var_os("SLIPMAP_BASELINE").map(PathBuf::from);
    let mut t = Tally::default();
    for i in 0..n {
        let mut r = slipwatch::rng::stream(i as u64, &format!("study-{map}"));
        let Some((start, goal, path)) = draw_task(&yaml, dir, &mut r, 6.0) else {
            t.skipped += 1;
            continue;
        };
        let patches = draw_patches(i, &path, &mut r);
        let off_ends = patches.iter().all(|p| {
            let b = p.bbox();
            [[start[0], start[1]], goal].iter().all(|e| {
                let dx = (b[0] - e[0]).max(e[0] - b[2]).max(0.0);
                let dy = (b[1] - e[1]).max(e[1] - b[3]).max(0.0);
                dx.hypot(dy) > 0.6
            })
        });
        let case = Case {
            name: format!("{map}-{i}"),
            yaml: yaml.clone(),
            seed: i as u64,
            start,
            goal,
            patches,
            extra: String::new(),
        };
        let pf = dir.join(format!("{map}-{i}-patches.toml"));
        std::fs::write(&pf, case.patch_file()).unwrap();
        // A route for the footprint around every patch, and its time.
        let known = off_ends
            .then(|| {
                run(
                    dir,
                    &format!("{map}-{i}-known"),
                    &case.text(300.0, Some(&pf), None),
                )
            })
            .flatten()
            .filter(|(d, _)| d.summary.goal_reached);
        let Some((known, _)) = known else {
            t.skipped += 1;
            continue;
        };
        let route_s = known.summary.time_s;
        let text = case.text(3.0 * route_s, None, None);
        let Some((learn, _)) = run(dir, &format!("{map}-{i}-learn"), &text) else {
            t.skipped += 1;
            continue;
        };
        t.runs += 1;
        if learn.summary.goal_reached {
            t.reached += 1;
            t.ratio.push(learn.summary.time_s / route_s);
        } else {
            t.ratio.push(f64::INFINITY);
            println!(
                "  {map}-{i} (kind {}, μ {:?}): {}",
                i % 4,
                case.patches.iter().map(|p| p.mu).collect::<Vec<_>>(),
                why_failed(&learn)
            );
        }
        if let Some(o) = run_oracle(dir, &format!("{map}-{i}-oracle"), &text, &case.patches) {
            if o.summary.goal_reached {
                t.oracle_reached += 1;
                t.oracle_ratio.push(o.summary.time_s / route_s);
            } else {
                t.oracle_ratio.push(f64::INFINITY);
                println!("  {map}-{i} oracle: {}", why_failed(&o));
            }
        }
        if std::env::var_os("SLIPMAP_VERBOSE").is_some() {
            println!(
                "  {map}-{i}: known {route_s:.1} s, learn {:.1} s ({}), {} detections",
                learn.summary.time_s,
                learn.summary.goal_reached,
                detections(&learn.summary.events)
            );
        }
        t.per_patch
            .push(detections_on_patch(&learn) as f64 / case.patches.len() as f64);
        if let Some(bin) = &baseline
            && let Some(s) = run_cli(bin, dir, &format!("{map}-{i}-base"), &text)
        {
            t.base_runs += 1;
            if s["goal_reached"] == true {
                t.base_reached += 1;
                t.base_ratio
                    .push(s["time_s"].as_f64().unwrap_or(f64::NAN) / route_s);
            } else {
                t.base_ratio.push(f64::INFINITY);
            }
        }
    }
    println!(
        "| {map} | {} ({} skipped) | {:.1} % | {:.2} | {:.2} | {:.1} % / {:.2} | {} |",
        t.runs,
        t.skipped,
        100.0 * t.reached as f64 / t.runs.max(1) as f64,
        median(&mut t.ratio.clone()),
        median(&mut t.per_patch.clone()),
        100.0 * t.oracle_reached as f64 / t.oracle_ratio.len().max(1) as f64,
        median(&mut t.oracle_ratio.clone()),
        if t.base_runs > 0 {
            format!(
                "{:.1} % / {:.2}",
                100.0 * t.base_reached as f64 / t.base_runs as f64,
                median(&mut t.base_ratio.clone())
            )
        } else {
            "not run".into()
        }
    );
    t
}

#[test]
#[ignore = "study: SLIPMAP_RUNS runs per map (default 200); see docs/results/slip_map.md"]
fn study_irregular_patches_on_three_maps() {
    let dir = tempfile::tempdir().unwrap();
    let n = runs(200);
    println!(
        "| map | runs with a route around | goal reached | median time / known | median detections on a patch per patch | oracle after first contact: reached / median time | circles: reached / median time |"
    );
    println!("|---|---|---|---|---|---|---|");
    let room = room(dir.path());
    let mut all = Vec::new();
    for (name, yaml) in [
        ("room", room),
        ("office", maps_dir().join("office.yaml")),
        ("shelves", maps_dir().join("shelves.yaml")),
    ] {
        all.push(patch_study(name, yaml, n, dir.path()));
    }
    let reached: usize = all.iter().map(|t| t.reached).sum();
    let total: usize = all.iter().map(|t| t.runs).sum();
    assert!(total > 0);
    println!("overall goal reached {reached}/{total}");
}

/// Cells (0.2 m) within 1 m of any point of `paths`, over the room.
fn near_paths(paths: &[[f64; 2]], res: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let (nx, ny) = ((15.0 / res) as usize, (10.0 / res) as usize);
    for j in 0..ny {
        for i in 0..nx {
            let c = [(i as f64 + 0.5) * res, (j as f64 + 0.5) * res];
            if paths
                .iter()
                .any(|p| (p[0] - c[0]).hypot(p[1] - c[1]) <= 1.0)
            {
                out.push(c);
            }
        }
    }
    out
}

#[test]
#[ignore = "study: 20 chained runs (SLIPMAP_RUNS to change); see docs/results/slip_map.md"]
fn study_fleet_learning_over_chained_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let yaml = room(d);
    let patches = vec![
        Patch::rect([6.0, 3.9], [8.0, 6.4], 0.01),
        Patch::polygon(
            vec![
                [9.5, 1.0],
                [11.5, 1.3],
                [12.0, 2.8],
                [10.2, 3.2],
                [9.2, 2.2],
            ],
            0.02,
        ),
        Patch::rect([9.0, 7.0], [12.5, 8.0], 0.015),
    ];
    let n = runs(20);
    let mut r = slipwatch::rng::stream(7, "fleet");
    let inside = |p: [f64; 2]| patches.iter().any(|z| z.contains(p));
    // Start and goal drawn anew for every run, on opposite sides of the wall, off the
    // patches: one `[sweep.grid]` point per run (key `task`), chained in index order.
    let mut tasks = Vec::new();
    let mut pairs = Vec::new();
    for k in 0..n {
        let (start, goal) = loop {
            let sy = 1.0 + 8.0 * r.random::<f64>();
            let gy = 1.0 + 8.0 * r.random::<f64>();
            let (a, g) = if k % 2 == 0 {
                (
                    [1.0 + 2.5 * r.random::<f64>(), sy, 0.0],
                    [11.0 + 3.0 * r.random::<f64>(), gy],
                )
            } else {
                (
                    [11.0 + 3.0 * r.random::<f64>(), sy, std::f64::consts::PI],
                    [1.0 + 2.5 * r.random::<f64>(), gy],
                )
            };
            if !inside([a[0], a[1]]) && !inside(g) {
                break (a, g);
            }
        };
        tasks.push(format!(
            "{{ start = [{:.3}, {:.3}, {:.3}], goal = [{:.3}, {:.3}] }}",
            start[0], start[1], start[2], goal[0], goal[1]
        ));
        pairs.push((start, goal));
    }
    let case = Case {
        name: "fleet".into(),
        yaml: yaml.clone(),
        seed: 7,
        start: [1.0, 5.0, 0.0],
        goal: [13.0, 5.0],
        patches: patches.clone(),
        extra: format!(
            "[sweep]\nfault_free_fraction = 1.0\n\n[sweep.grid]\ntask = [{}]\n",
            tasks.join(", ")
        ),
    };
    let path = d.join("fleet.toml");
    std::fs::write(&path, case.text(150.0, None, None)).unwrap();
    let out = d.join("fleet-sweep");
    let cmd = [
        path.as_os_str(),
        "--chain".as_ref(),
        "--runs".as_ref(),
        "1".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ];
    let (code, err) = sweep_cli(&cmd);
    assert_eq!(code, 0, "{err}");
    let (_, rows) =
        slipwatch::sweep::stats::parse_csv(&std::fs::read_to_string(out.join("runs.csv")).unwrap())
            .unwrap();
    assert_eq!(rows.len(), n);
    // Each run again on its own, from the map the chain saved after the run before: the
    // same run as the sweep's row (checked), with what runs.csv does not hold (detections,
    // time, the driven path).
    println!("| run | detections | goal reached | time, s | slippery cells |");
    println!("|---|---|---|---|---|");
    let mut det = Vec::new();
    let mut driven = Vec::new();
    let mut last = None;
    for (k, row) in rows.iter().enumerate() {
        // A grid point's scenario: the task of run k, no grid.
        let one = Case {
            name: "fleet".into(),
            yaml: yaml.clone(),
            seed: 7,
            start: pairs[k].0,
            goal: pairs[k].1,
            patches: patches.clone(),
            extra: "[sweep]\nfault_free_fraction = 1.0\n".into(),
        };
        let prev = k
            .checked_sub(1)
            .map(|j| out.join(format!("maps/slip_map_{j:05}.yaml")));
        let pth = d.join(format!("fleet-{k}.toml"));
        std::fs::write(&pth, one.text(150.0, None, prev.as_deref())).unwrap();
        let ls = LoadedScenario::from_path(&pth).unwrap();
        let world = World::build(&ls).unwrap();
        let s = slipwatch::sweep::monte_carlo::run_scenario(&ls.scenario, 0);
        let data = simulate(&s, &world, &LoopOptions::default()).unwrap();
        assert_eq!(
            (data.summary.goal_reached, data.summary.replans),
            (row.goal_reached, row.replans),
            "run {k} alone differs from the chained sweep's row"
        );
        let dn = detections(&data.summary.events);
        println!(
            "| {} | {dn} | {} | {:.1} | {} |",
            k + 1,
            data.summary.goal_reached,
            data.summary.time_s,
            data.slip_map.slippery_cells().len()
        );
        det.push(dn as f64);
        driven.extend(data.rows.iter().map(|r| [r.true_pose[0], r.true_pose[1]]));
        last = Some(data.slip_map.clone());
    }
    let late: Vec<f64> = det.iter().skip(5).copied().collect();
    let mean_late = late.iter().sum::<f64>() / late.len().max(1) as f64;
    let m = last.unwrap();
    let cells = near_paths(&driven, m.resolution());
    let on = |c: &[f64; 2]| patches.iter().any(|z| z.contains(*c));
    let iou = |learned: &dyn Fn(&[f64; 2]) -> bool| {
        let inter = cells.iter().filter(|c| on(c) && learned(c)).count();
        let union = cells.iter().filter(|c| on(c) || learned(c)).count();
        inter as f64 / union.max(1) as f64
    };
    let risky: Vec<[f64; 2]> = m
        .risk(slipwatch::run::slipmap::HARD_RISK)
        .into_iter()
        .map(|(c, _)| c)
        .collect();
    let iou_slippery = iou(&|c| m.posterior(*c) > 0.5);
    let iou_risk = iou(&|c| {
        risky
            .iter()
            .any(|r| (r[0] - c[0]).abs() < 1e-6 && (r[1] - c[1]).abs() < 1e-6)
    });
    println!(
        "detections per run over runs 6–{}: {mean_late:.2}; IoU (slippery cells) {iou_slippery:.2}; IoU (cells kept out) {iou_risk:.2}",
        det.len()
    );
    assert!(!det.is_empty());
}

/// Runs on a clean floor (none, or a hardware `fault` table); how many learn a slippery cell.
fn clean_study(label: &str, n: usize, fault: &str) -> (usize, usize) {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let yaml = maps_dir().join("office.yaml");
    let (mut done, mut learned) = (0, 0);
    for i in 0..n {
        let mut r = slipwatch::rng::stream(i as u64, &format!("clean-{label}"));
        let Some((start, goal, _)) = draw_task(&yaml, d, &mut r, 5.0) else {
            continue;
        };
        let case = Case {
            name: format!("{label}-{i}"),
            yaml: yaml.clone(),
            seed: i as u64,
            start,
            goal,
            patches: vec![],
            extra: fault.to_string(),
        };
        let Some((data, _)) = run(d, &format!("{label}-{i}"), &case.text(60.0, None, None)) else {
            continue;
        };
        done += 1;
        learned += usize::from(!data.slip_map.slippery_cells().is_empty());
    }
    println!(
        "| {label} | {done} | {learned} | {:.1} % |",
        100.0 * learned as f64 / done.max(1) as f64
    );
    (done, learned)
}

#[test]
#[ignore = "study: 1000 fault-free runs (SLIPMAP_RUNS to change); see docs/results/slip_map.md"]
fn study_clean_floor_learns_no_slippery_cell() {
    let (done, learned) = clean_study("fault-free", runs(1000), "");
    assert!(done > 0);
    assert_eq!(learned, 0);
}

#[test]
#[ignore = "study: weak-motor and encoder faults on a clean floor (SLIPMAP_RUNS, default 200 each)"]
fn study_hardware_faults_rarely_write_a_slippery_cell() {
    let n = runs(200);
    let weak = "[[fault]]\nkind = \"actuator\"\nwheel = \"left\"\nstart = 8.0\nduration = 6.0\ntorque_gain = 0.4\n";
    let enc = "[[fault]]\nkind = \"encoder\"\nwheel = \"right\"\nstart = 8.0\nduration = 6.0\nspeed_gain = 1.5\n";
    let mut worst: f64 = 0.0;
    for (label, f) in [("weak-motor", weak), ("encoder", enc)] {
        let (done, learned) = clean_study(label, n, f);
        worst = worst.max(learned as f64 / done.max(1) as f64);
    }
    println!(
        "worst share of runs writing a slippery cell: {:.1} %",
        100.0 * worst
    );
}

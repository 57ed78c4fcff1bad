//! PRM planning on our maps and the Nav2 maps; independent collision check of
//! every smoothed path segment by dense sampling against `world.clearance`.

use slipwatch::plan::{self, Plan, PlanError, Trajectory};
use slipwatch::scenario::{LoadedScenario, PlannerKind, Scenario, Source};
use slipwatch::world::World;
use std::path::{Path, PathBuf};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn load(rel: &str) -> (LoadedScenario, World) {
    let ls = LoadedScenario::from_path(&manifest().join(rel)).expect("scenario loads");
    let w = World::build(&ls).expect("world builds");
    (ls, w)
}

/// Dense check (every 5 mm) that the footprint fits along every segment.
fn assert_collision_free(world: &World, s: &Scenario, p: &Plan) {
    let fp = s.robot.radius + s.planner.clearance;
    assert!((p.footprint - fp).abs() < 1e-12);
    for (k, w) in p.path.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (d / 0.005).ceil().max(1.0) as usize;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
            let c = world.clearance(x, y, fp + 0.1);
            assert!(
                c >= fp,
                "segment {k} {a:?}→{b:?} at ({x:.3},{y:.3}): clearance {c:.4} < footprint {fp}"
            );
        }
    }
}

fn check_pairs(ls: &LoadedScenario, world: &World, pairs: &[([f64; 2], [f64; 2])]) {
    for &(a, b) in pairs {
        let mut s = ls.scenario.clone();
        s.task.start = [a[0], a[1], 0.0];
        s.task.goal = b;
        let p = plan::plan(&s, world).unwrap_or_else(|e| panic!("{}: {a:?}→{b:?}: {e}", s.name));
        assert_eq!(p.path.first(), Some(&a));
        assert_eq!(p.path.last(), Some(&b));
        assert!(p.length <= plan::path_length(&p.raw_path) + 1e-9);
        let straight = (b[0] - a[0]).hypot(b[1] - a[1]);
        assert!(p.length >= straight - 1e-9);
        assert_collision_free(world, &s, &p);
        // The timed reference stays within MAX_DEVIATION of the checked path.
        let tr = Trajectory::new(&p.path, &s);
        let fp = s.robot.radius + s.planner.clearance;
        let mut t = 0.0;
        while t <= tr.duration() {
            let r = tr.reference(t).pose;
            let c = world.clearance(r.x, r.y, fp + 0.1);
            assert!(
                c >= fp - plan::trajectory::MAX_DEVIATION,
                "reference at t={t:.2} ({:.3},{:.3}): clearance {c:.4}",
                r.x,
                r.y
            );
            t += 0.02;
        }
        println!(
            "{}: {a:?}→{b:?} length {:.2} m ({} waypoints), {} nodes, {} edges, {} samples",
            s.name,
            p.length,
            p.path.len(),
            p.roadmap.nodes.len(),
            p.roadmap.edges.len(),
            p.samples_tried
        );
    }
}

#[test]
fn plans_on_default_map() {
    let (ls, w) = load("maps/default.toml");
    check_pairs(
        &ls,
        &w,
        &[
            ([1.0, 1.0], [18.0, 10.0]),
            ([1.0, 11.0], [19.0, 1.0]),
            ([4.9, 6.0], [10.9, 6.0]),
            ([13.9, 4.0], [19.2, 5.2]),
        ],
    );
}

#[test]
fn plans_on_office_map() {
    let (ls, w) = load("maps/office.toml");
    let s = &ls.scenario;
    check_pairs(
        &ls,
        &w,
        &[([s.task.start[0], s.task.start[1]], s.task.goal)],
    );
}

#[test]
fn prm_star_plans_too() {
    let (ls, w) = load("maps/default.toml");
    let mut s = ls.scenario.clone();
    s.planner.kind = PlannerKind::PrmStar;
    let p = plan::plan(&s, &w).expect("prm-star plans");
    assert_collision_free(&w, &s, &p);
}

#[test]
fn same_seed_same_path_other_seed_other_roadmap() {
    let (ls, w) = load("maps/default.toml");
    let a = plan::plan(&ls.scenario, &w).unwrap();
    let b = plan::plan(&ls.scenario, &w).unwrap();
    assert_eq!(a, b);
    let mut s = ls.scenario.clone();
    s.seed += 1;
    let c = plan::plan(&s, &w).unwrap();
    assert_ne!(a.roadmap.nodes, c.roadmap.nodes);
    assert_collision_free(&w, &s, &c);
}

fn nav2_dir() -> Option<PathBuf> {
    slipwatch::shared_data::nav2_maps(manifest())
}

fn nav2_scenario(dir: &Path, yaml: &str) -> (LoadedScenario, World) {
    let text = format!(
        "name = \"nav2-{yaml}\"\nseed = 3\n[map]\nyaml = \"{yaml}\"\n[task]\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\n[planner]\nsamples = 2000\n"
    );
    let ls = LoadedScenario::from_text(dir.join("nav2.toml"), Source::Dir(dir.to_path_buf()), text)
        .expect("scenario parses");
    let w = World::build(&ls).expect("nav2 world builds");
    (ls, w)
}

#[test]
fn plans_on_nav2_depot_and_warehouse() {
    let Some(dir) = nav2_dir() else {
        slipwatch::shared_data::report_skip("plans_on_nav2_depot_and_warehouse");
        return;
    };
    println!("using Nav2 maps in {}", dir.display());
    let (ls, w) = nav2_scenario(&dir, "depot.yaml");
    check_pairs(
        &ls,
        &w,
        &[
            ([1.5, 1.5], [28.0, 13.5]),
            ([2.0, 13.0], [28.0, 2.0]),
            ([16.0, 4.3], [29.0, 8.0]),
            ([10.0, 8.0], [20.0, 1.2]),
        ],
    );
    let (ls, w) = nav2_scenario(&dir, "warehouse.yaml");
    check_pairs(
        &ls,
        &w,
        &[
            ([-13.0, -23.0], [13.0, 23.0]),
            ([-6.0, -12.0], [8.0, -12.0]),
            ([0.0, 3.0], [5.0, 13.0]),
            ([-13.3, 23.4], [13.0, -23.4]),
        ],
    );
}

/// A scenario with an inline PGM map: 40×20 cells @ 0.1 m, a wall at x ∈ [2, 2.2]
/// with a gap of `gap` m at the bottom (0 = closed).
fn walled(gap: f64, samples: usize) -> (tempfile::TempDir, LoadedScenario, World) {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (40usize, 20usize);
    let mut px = vec![254u8; w * h];
    let gap_cells = (gap / 0.1).round() as usize;
    for row in 0..h {
        let j = h - 1 - row; // row 0 = top
        if j >= gap_cells {
            px[row * w + 20] = 0;
            px[row * w + 21] = 0;
        }
    }
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend(px);
    std::fs::write(dir.path().join("wall.pgm"), pgm).unwrap();
    let text = format!(
        "name = \"walled\"\n[map]\nimage = \"wall.pgm\"\nresolution = 0.1\n[robot]\nradius = 0.2\n[task]\nstart = [0.6, 1.0, 0.0]\ngoal = [3.4, 1.0]\n[planner]\nsamples = {samples}\nclearance = 0.05\n"
    );
    let file = dir.path().join("walled.toml");
    std::fs::write(&file, &text).unwrap();
    let ls = LoadedScenario::from_path(&file).unwrap();
    let world = World::build(&ls).unwrap();
    (dir, ls, world)
}

#[test]
fn no_path_says_different_regions() {
    let (_d, ls, w) = walled(0.0, 200);
    let e = plan::plan(&ls.scenario, &w).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert!(matches!(
        e,
        PlanError::NoPath {
            samples: 200,
            same_region: Some(false),
            ..
        }
    ));
    assert!(
        msg.contains("200 samples") && msg.contains("different free regions"),
        "{msg}"
    );
}

#[test]
fn narrow_gap_with_few_samples_says_same_region() {
    // Gap 0.7 m, footprint diameter 0.5 m; 3 samples almost surely miss it.
    let (_d, ls, w) = walled(0.7, 3);
    match plan::plan(&ls.scenario, &w) {
        Err(e) => {
            let msg = e.to_string();
            println!("{msg}");
            assert!(
                matches!(
                    e,
                    PlanError::NoPath {
                        same_region: Some(true),
                        ..
                    }
                ),
                "{msg}"
            );
            assert!(msg.contains("same free region"), "{msg}");
        }
        Ok(p) => panic!("unexpectedly found {:?}", p.path),
    }
    // With enough samples it goes through the gap.
    let (_d, ls, w) = walled(0.7, 2000);
    let p = plan::plan(&ls.scenario, &w).expect("plans through the gap");
    assert_collision_free(&w, &ls.scenario, &p);
    assert!(
        p.path
            .iter()
            .any(|q| q[1] < 0.7 && (q[0] - 2.1).abs() < 1.0)
    );
}

#[test]
fn blocked_goal_is_a_clear_error() {
    let (ls, w) = load("maps/default.toml");
    let mut s = ls.scenario.clone();
    s.task.goal = [3.4, 5.0]; // inside a shelf
    let e = plan::plan(&s, &w).unwrap_err();
    assert!(e.to_string().contains("task.goal"), "{e}");
}

#[test]
fn plan_command_writes_png_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let code = plan::plan_command(&manifest().join("maps/default.toml"), Some(&out));
    assert_eq!(code, 0);
    let csv = std::fs::read_to_string(out.join("path.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x,y"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 2);
    assert_eq!(rows[0], vec![1.0, 1.0]);
    assert_eq!(rows.last().unwrap(), &vec![18.0, 10.0]);
    let img = image::open(out.join("roadmap.png")).unwrap();
    assert_eq!((img.width(), img.height()), (1200, 720));
    // No temp files left behind.
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    assert_eq!(
        plan::plan_command(&dir.path().join("missing.toml"), Some(&out)),
        1
    );
}

#[test]
fn trajectory_follows_path_and_starts_with_heading() {
    let (ls, w) = load("maps/default.toml");
    let s = &ls.scenario;
    let p = plan::plan(s, &w).unwrap();
    let tr = Trajectory::new(&p.path, s);
    let r0 = tr.reference(0.0);
    assert_eq!(
        (r0.pose.x, r0.pose.y, r0.pose.theta),
        (1.0, 1.0, s.task.start[2])
    );
    let end = tr.reference(tr.duration() + 1.0);
    assert!((end.pose.x - 18.0).abs() < 1e-9 && (end.pose.y - 10.0).abs() < 1e-9);
    assert_eq!(tr.goal(), [18.0, 10.0]);
    // Duration is at least length / cruise speed.
    assert!(tr.duration() >= p.length / s.task.cruise_speed);
    println!("trajectory: {:.1} s for {:.2} m", tr.duration(), p.length);
}

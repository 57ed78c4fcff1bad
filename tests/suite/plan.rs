//! PRM planning on our maps and the Nav2 maps; independent collision check of
//! every smoothed path segment by dense sampling against `world.clearance`.

use crate::common::{nav2_maps, root};
use slipwatch::plan::{self, Plan, PlanError, Trajectory};
use slipwatch::scenario::{LoadedScenario, PlannerKind, Scenario, Source};
use slipwatch::world::World;
use std::path::Path;

fn load(rel: &str) -> (LoadedScenario, World) {
    let ls = LoadedScenario::from_path(&root().join(rel)).expect("scenario loads");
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
    let Some(dir) = nav2_maps() else {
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
fn no_path_says_not_connected_without_growing() {
    let (_d, ls, w) = walled(0.0, 200);
    let e = plan::plan(&ls.scenario, &w).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    // The grid search proves it at the budget: no growth, no advice to raise samples.
    assert!(matches!(
        e,
        PlanError::NoPath {
            samples,
            same_region: Some(false),
            ..
        } if samples < 200 + 50
    ));
    assert!(
        msg.contains("not connected in the map inflated by the footprint")
            && !msg.contains("raise"),
        "{msg}"
    );
}

/// 30 × 30 m (0.1 m cells), walls at y = 10 (x < 22) and y = 20 (x > 8):
/// start (2, 5), goal (2, 25), 500 samples.
fn serpentine() -> (tempfile::TempDir, LoadedScenario, World) {
    let dir = tempfile::tempdir().unwrap();
    let n = 300usize;
    let mut px = vec![254u8; n * n];
    for i in 0..n {
        let x = i as f64 * 0.1;
        for (y, on) in [(10.0, x < 22.0), (20.0, x > 8.0)] {
            if on {
                let j = (y / 0.1) as usize;
                for jj in j..j + 3 {
                    px[(n - 1 - jj) * n + i] = 0;
                }
            }
        }
    }
    let mut pgm = format!("P5\n{n} {n}\n255\n").into_bytes();
    pgm.extend(px);
    std::fs::write(dir.path().join("s.pgm"), pgm).unwrap();
    let text = "name = \"serpentine\"\n[map]\nimage = \"s.pgm\"\nresolution = 0.1\n[task]\nstart = [2.0, 5.0, 0.0]\ngoal = [2.0, 25.0]\n";
    let file = dir.path().join("s.toml");
    std::fs::write(&file, text).unwrap();
    let ls = LoadedScenario::from_path(&file).unwrap();
    let world = World::build(&ls).unwrap();
    (dir, ls, world)
}

/// Passage nodes (with their flanks) that are free for the footprint: the roadmap's seeds.
fn free_seeds(w: &World, s: &Scenario) -> usize {
    let fp = s.robot.radius + s.planner.clearance;
    let prep = plan::MapPrep::new(w, fp).unwrap();
    prep.passages()
        .iter()
        .filter(|&&p| prep.collider().point_free(p))
        .count()
}

#[test]
fn too_few_samples_fall_back_to_the_grid_search() {
    // 2 samples cannot connect an S of 10 m wide corridors (no narrow passage
    // either); the grid search finds the path, near as short as with the full
    // budget, and replans can use it.
    let (_d, ls, w) = serpentine();
    let mut s = ls.scenario.clone();
    s.planner.samples = 2;
    let p = plan::plan(&s, &w).expect("plans by the grid search");
    assert!(p.grid_fallback);
    assert_collision_free(&w, &s, &p);
    assert_eq!(p.path.first(), Some(&[s.task.start[0], s.task.start[1]]));
    assert_eq!(p.path.last(), Some(&s.task.goal));
    let full = plan::plan(&ls.scenario, &w).expect("plans");
    assert!(!full.grid_fallback);
    println!("grid {:.3} m, roadmap {:.3} m", p.length, full.length);
    assert!(
        p.length <= full.length * 1.03,
        "{} vs {}",
        p.length,
        full.length
    );
    // The fallback's vertices joined the roadmap: a replan from the route's middle
    // needs no growth.
    let planner = plan::Planner::new(&s, &w).unwrap();
    let mid = p.raw_path[p.raw_path.len() / 2];
    let r = planner.replan(mid, &[]).expect("replans");
    assert_eq!(r.samples_tried, p.samples_tried);
    assert_eq!(r.path.last(), Some(&s.task.goal));
}

#[test]
fn a_shared_map_preprocessing_gives_the_same_plan() {
    let (ls, w) = load("maps/office.toml");
    let s = &ls.scenario;
    let fp = s.robot.radius + s.planner.clearance;
    let prep = std::sync::Arc::new(plan::MapPrep::new(&w, fp).unwrap());
    for seed in 0..3 {
        let mut s = s.clone();
        s.seed = seed;
        assert_eq!(plan::plan_with(&s, &w, &prep), plan::plan(&s, &w));
    }
    // A preprocessing for another footprint is refused with a clear error.
    let mut fat = s.clone();
    fat.planner.clearance += 0.1;
    let e = plan::plan_with(&fat, &w, &prep).unwrap_err();
    assert!(matches!(e, PlanError::BadParams(_)), "{e}");
    assert!(e.to_string().contains("footprint"), "{e}");
    assert!(plan::MapPrep::new(&w, f64::NAN).is_err());
}

#[test]
fn narrow_gap_is_found_without_raising_samples() {
    // Gap 0.7 m, footprint diameter 0.5 m: the passage node (on top of the 3 samples)
    // sits in it, so the roadmap goes through without growing.
    let (_d, ls, w) = walled(0.7, 3);
    let p = plan::plan(&ls.scenario, &w).expect("plans through the gap");
    println!("{} samples, {} draws", p.samples_tried, p.draws);
    let seeds = free_seeds(&w, &ls.scenario);
    assert!(seeds >= 1);
    assert!(!p.grid_fallback);
    assert_eq!(p.samples_tried, 3 + seeds);
    assert_collision_free(&w, &ls.scenario, &p);
    assert!(
        p.path
            .iter()
            .any(|q| q[1] < 0.7 && (q[0] - 2.1).abs() < 1.0)
    );
    // Without it, 3 uniform samples almost surely miss the gap: the roadmap grows
    // (uniform + bridge-test samples) until it goes through.
    let col = plan::Collider::new(&w, 0.25);
    let cfg = plan::prm::PrmConfig::new(false, 3, 10, false);
    let mut rng = slipwatch::rng::stream(ls.scenario.seed, "planner");
    let b = plan::prm::build(&col, [0.6, 1.0], [3.4, 1.0], &[], &cfg, &mut rng);
    println!("uniform: {} samples, {} draws", b.samples, b.draws);
    assert!(b.connected);
    assert!(b.samples > 3 && b.samples <= 3 * plan::prm::GROWTH_CAP);
    // With a large budget it goes through too, and the early stop is honoured when asked.
    let (_d, ls, w) = walled(0.7, 2000);
    let full = plan::plan(&ls.scenario, &w).expect("plans through the gap");
    assert_eq!(full.samples_tried, 2000 + seeds);
    assert_collision_free(&w, &ls.scenario, &full);
    let mut s = ls.scenario.clone();
    s.planner.stop_when_connected = true;
    let early = plan::plan(&s, &w).expect("plans through the gap");
    assert!(
        early.samples_tried < 2000 + seeds,
        "{}",
        early.samples_tried
    );
    assert_collision_free(&w, &s, &early);
}

/// A 24 × 12 m room (0.05 m cells) split by a 3 m thick wall at x ∈ [10.5, 13.5]
/// with a slit at y ∈ [5.6, 6.35] — 0.21 m wider than the 0.54 m footprint
/// disc — and a 3 m opening at the top; start (6, 2), goal (18, 2): 14.9 m
/// through the slit, 20 m over the top.
fn slit(samples: usize) -> (tempfile::TempDir, LoadedScenario, World) {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (480usize, 240usize);
    let mut px = vec![254u8; w * h];
    for row in 0..h {
        let j = h - 1 - row; // row 0 = top
        if (112..=126).contains(&j) || j >= 180 {
            continue;
        }
        for i in 210..270 {
            px[row * w + i] = 0;
        }
    }
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    pgm.extend(px);
    std::fs::write(dir.path().join("slit.pgm"), pgm).unwrap();
    let text = format!(
        "name = \"slit\"\n[map]\nimage = \"slit.pgm\"\nresolution = 0.05\n[robot]\nradius = 0.22\n[task]\nstart = [6.0, 2.0, 0.0]\ngoal = [18.0, 2.0]\n[planner]\nsamples = {samples}\nclearance = 0.05\n"
    );
    let file = dir.path().join("slit.toml");
    std::fs::write(&file, &text).unwrap();
    let ls = LoadedScenario::from_path(&file).unwrap();
    let world = World::build(&ls).unwrap();
    (dir, ls, world)
}

#[test]
fn passage_nodes_sit_in_the_gaps_only() {
    let (_d, _ls, w) = slit(500);
    let nodes = plan::passages::passage_nodes(&w, 0.27, 250);
    println!("{nodes:?}");
    // A chain along the slit, on its centre line, and a sparser one across the
    // 3 m opening at the top (its nodes spaced by its width); none along a lone
    // wall or in the room's corners.
    let slit_nodes = nodes.iter().filter(|p| (p[1] - 5.975).abs() < 0.03).count();
    assert!(slit_nodes >= 5, "{nodes:?}");
    assert!(
        nodes.iter().all(
            |p| ((p[1] - 5.975).abs() < 0.03 || (p[1] - 10.5).abs() < 0.05)
                && (p[0] - 12.0).abs() <= 1.5
        ),
        "{nodes:?}"
    );
    assert!(nodes.len() - slit_nodes <= 3, "{nodes:?}");
}

#[test]
fn a_gap_little_wider_than_the_robot_is_used_at_500_samples() {
    let (_d, ls, w) = slit(500);
    let col = plan::Collider::new(&w, 0.27);
    let (start, goal) = ([6.0, 2.0], [18.0, 2.0]);
    let mut uniform_round = 0;
    for seed in 0..6 {
        let mut s = ls.scenario.clone();
        s.seed = seed;
        let p = plan::plan(&s, &w).expect("plans");
        println!("seed {seed}: {:.3} m", p.length);
        assert_collision_free(&w, &s, &p);
        // Through the slit (≥ 14.87 m by tangents to its mouth); over the top is ≥ 20 m.
        assert!(p.length < 15.3, "seed {seed}: {:.3} m", p.length);
        assert!(
            p.path.iter().all(|q| q[1] < 6.5),
            "seed {seed}: {:?}",
            p.path
        );
        // The same budget of uniform samples alone (no passage nodes).
        let cfg = plan::prm::PrmConfig::new(false, 500, 10, false);
        let mut rng = slipwatch::rng::stream(seed, "planner");
        let b = plan::prm::build(&col, start, goal, &[], &cfg, &mut rng);
        let route = plan::astar::astar(&b.nodes, &b.edges, 0, 1).expect("connected");
        if route.iter().any(|&i| b.nodes[i][1] > 8.5) {
            uniform_round += 1;
        }
    }
    // The map is hard for uniform sampling: without the passage nodes most go over the top.
    println!("uniform samples alone went round in {uniform_round} of 6");
    assert!(uniform_round >= 3, "{uniform_round}");
}

#[test]
fn same_region_failure_explains_itself() {
    let e = PlanError::NoPath {
        samples: 4000,
        draws: 9000,
        nodes: 4002,
        edges: 20000,
        footprint: 0.27,
        same_region: Some(true),
    };
    let msg = e.to_string();
    assert!(
        msg.contains("same free region") && msg.contains("4000 samples"),
        "{msg}"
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
    let code = plan::plan_command(&root().join("maps/default.toml"), Some(&out));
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
    // No temp files left behind (beside the folder's record of its outputs).
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n != slipwatch::io::MANIFEST)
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

/// Point at arc length `s` along a polyline.
fn point_at(path: &[[f64; 2]], mut s: f64) -> [f64; 2] {
    for w in path.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if s <= l {
            let t = s / l;
            return [
                w[0][0] + (w[1][0] - w[0][0]) * t,
                w[0][1] + (w[1][1] - w[0][1]) * t,
            ];
        }
        s -= l;
    }
    *path.last().unwrap()
}

/// Smallest distance (dense samples every 5 mm) from the path's segments to `c`.
fn min_distance_to(path: &[[f64; 2]], c: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    for w in path.windows(2) {
        let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        let n = (d / 0.005).ceil().max(1.0) as usize;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let p = [
                w[0][0] + (w[1][0] - w[0][0]) * t,
                w[0][1] + (w[1][1] - w[0][1]) * t,
            ];
            best = best.min((p[0] - c[0]).hypot(p[1] - c[1]));
        }
    }
    best
}

#[test]
fn replan_routes_around_a_zone_across_the_route() {
    let (ls, w) = load("maps/default.toml");
    let s = &ls.scenario;
    let planner = plan::Planner::new(s, &w).expect("plans");
    let first = planner.plan();
    assert_eq!(first, plan::plan(s, &w).unwrap());
    let fp = first.footprint;
    // A zone on the middle of the route, from the start.
    let zone = plan::Circle {
        center: point_at(&first.path, 0.5 * first.length),
        radius: 0.6,
    };
    assert!(min_distance_to(&first.path, zone.center) < 0.003);
    let from = [s.task.start[0], s.task.start[1]];
    let p = planner
        .replan(from, &[zone])
        .expect("replans around the zone");
    println!(
        "replanned: {:.2} m (was {:.2} m), {} nodes",
        p.length,
        first.length,
        p.roadmap.nodes.len()
    );
    assert_eq!(p.path.first(), Some(&from));
    assert_eq!(p.path.last(), Some(&s.task.goal));
    let d = min_distance_to(&p.path, zone.center);
    assert!(
        d >= zone.radius + fp,
        "path comes {d:.4} m from the zone centre"
    );
    assert_collision_free(&w, s, &p);
    assert!(p.length > first.length);
    // Reuses the roadmap: its nodes are the first ones plus the new start (plus growth).
    assert_eq!(
        &p.roadmap.nodes[..first.roadmap.nodes.len()],
        &first.roadmap.nodes[..]
    );
    // Deterministic.
    assert_eq!(p, planner.replan(from, &[zone]).unwrap());
    // Halfway along the first route, as after a detection there.
    let mid = point_at(&first.path, 0.3 * first.length);
    let q = planner
        .replan(mid, &[zone])
        .expect("replans from mid-route");
    assert_eq!(q.path.first(), Some(&mid));
    assert!(min_distance_to(&q.path, zone.center) >= zone.radius + fp);
    assert_collision_free(&w, s, &q);
}

#[test]
fn replan_from_inside_a_zone_leaves_it_by_the_shortest_way_first() {
    let (ls, w) = load("maps/default.toml");
    let s = &ls.scenario;
    let planner = plan::Planner::new(s, &w).expect("plans");
    let first = planner.plan();
    let fp = first.footprint;
    // Where the route has room around it: a zone there, the robot 0.1 m off its centre.
    let mut at = None;
    let mut t = 0.0;
    while t < first.length {
        let c = point_at(&first.path, t);
        if w.clearance(c[0], c[1], 2.0) >= 1.2 {
            at = Some(c);
            break;
        }
        t += 0.1;
    }
    let c = at.expect("an open stretch on the route");
    let zone = plan::Circle {
        center: c,
        radius: 0.3,
    };
    let from = [c[0] + 0.1, c[1]];
    let p = planner
        .replan(from, &[zone])
        .expect("replans out of the zone");
    assert_eq!(p.path[0], from);
    // The first segment is the radial way out: straight away from the centre, to
    // where the footprint clears the zone (1 mm bisection, 1 mm f32 margin).
    let exit = p.path[1];
    let r_out = (exit[0] - c[0]).hypot(exit[1] - c[1]);
    assert!(
        r_out >= zone.radius + fp && r_out <= zone.radius + fp + 0.003,
        "exit at {r_out:.4} m from the centre"
    );
    assert!(
        (exit[1] - c[1]).abs() < 1e-9 && exit[0] > from[0],
        "{exit:?}"
    );
    // After it, the path stays out of the zone and reaches the goal.
    assert!(min_distance_to(&p.path[1..], c) >= zone.radius + fp);
    assert_eq!(p.path.last(), Some(&s.task.goal));
    assert_collision_free(
        &w,
        s,
        &plan::Plan {
            path: p.path[1..].to_vec(),
            ..p.clone()
        },
    );
}

#[test]
fn replan_errors_are_clear() {
    let (ls, w) = load("maps/default.toml");
    let s = &ls.scenario;
    let planner = plan::Planner::new(s, &w).expect("plans");
    let from = [s.task.start[0], s.task.start[1]];
    let on_goal = plan::Circle {
        center: s.task.goal,
        radius: 0.2,
    };
    let e = planner.replan(from, &[on_goal]).unwrap_err();
    assert!(matches!(e, PlanError::GoalInZone { .. }), "{e}");
    assert!(e.to_string().contains("task.goal"), "{e}");
    let nan = plan::Circle {
        center: [5.0, 5.0],
        radius: f64::NAN,
    };
    let e = planner.replan(from, &[nan]).unwrap_err();
    assert!(matches!(e, PlanError::BadParams(_)), "{e}");
    // A zone around the start that covers the whole map: no way out.
    let huge = plan::Circle {
        center: from,
        radius: 100.0,
    };
    let e = planner.replan(from, &[huge]).unwrap_err();
    assert!(matches!(e, PlanError::GoalInZone { .. }), "{e}");
    let ring = plan::Circle {
        center: from,
        radius: 8.0,
    };
    let e = planner.replan(from, &[ring]).unwrap_err();
    assert!(matches!(e, PlanError::NoExit { .. }), "{e}");
    println!("{e}");
}

#[test]
fn stop_when_connected_key_parses_and_a_bad_value_names_it() {
    let base = "name = \"k\"\n[map]\nyaml = \"shelves.yaml\"\n[task]\nstart = [1.0, 1.0, 0.0]\ngoal = [18.0, 10.0]\n[planner]\n";
    let dir = root().join("maps");
    let parse = |extra: &str| {
        LoadedScenario::from_text(
            dir.join("k.toml"),
            Source::Dir(dir.clone()),
            format!("{base}{extra}"),
        )
    };
    assert!(!parse("").unwrap().scenario.planner.stop_when_connected);
    assert!(
        parse("stop_when_connected = true\n")
            .unwrap()
            .scenario
            .planner
            .stop_when_connected
    );
    let e = parse("stop_when_connected = \"yes\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("k.toml:8") && e.contains("stop_when_connected"),
        "{e}"
    );
}

fn small_house() -> (LoadedScenario, World) {
    let dir = root().join("maps/public");
    let text = "name = \"small_house\"\n[map]\nyaml = \"small_house.yaml\"\nunknown = \"occupied\"\n[task]\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\n";
    let ls = LoadedScenario::from_text(
        dir.join("t.toml"),
        slipwatch::scenario::Source::Dir(dir.clone()),
        text.into(),
    )
    .expect("scenario parses");
    let w = World::build(&ls).expect("world builds");
    (ls, w)
}

#[test]
fn fast_clearance_decisions_agree_with_parry() {
    // The preprocessed collider decides points and segments from the distance
    // transform's clearance bounds where they suffice (accepting, advancing from
    // both ends, rejecting by probes); on random points and segments — from
    // anywhere, many grazing walls — it must agree with parry2d alone.
    use rand::RngExt;
    for (ls, w) in [
        load("maps/office.toml"),
        load("maps/default.toml"),
        small_house(),
    ] {
        let s = &ls.scenario;
        let fp = s.robot.radius + s.planner.clearance;
        let prep = plan::MapPrep::new(&w, fp).unwrap();
        let plain = plan::Collider::new(&w, fp);
        let b = w.grid.bounds();
        let mut rng = slipwatch::rng::stream(5, "fast clearance");
        let (mut free, mut free_pts) = (0, 0);
        const N: usize = 6000;
        for _ in 0..N {
            let p = [rng.random_range(b[0]..b[2]), rng.random_range(b[1]..b[3])];
            let fp_free = plain.point_free(p);
            assert_eq!(prep.collider().point_free(p), fp_free, "{} {p:?}", s.name);
            free_pts += usize::from(fp_free);
            let len: f64 = rng.random_range(0.0..4.0);
            let h: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let q = [p[0] + len * h.cos(), p[1] + len * h.sin()];
            let f = plain.segment_free(p, q);
            assert_eq!(
                prep.collider().segment_free(p, q),
                f,
                "{} {p:?} → {q:?}",
                s.name
            );
            free += usize::from(f);
        }
        assert!(
            free > 300 && free < N - 100,
            "{}: {free} of {N} free",
            s.name
        );
        assert!(
            free_pts > 600 && free_pts < N - 100,
            "{}: {free_pts} points free",
            s.name
        );
    }
}

//! Path quality: planned length against an independently computed near-shortest
//! path, on random start/goal pairs.
//!
//! The reference does not use the planner: cells whose centre is farther than
//! the footprint (+ the planner's 1 mm f32 margin) from every blocked cell and
//! the map edge (`World::clearance`) are free; a 16-connected Dijkstra (knight
//! moves too, so the metric error is ≤ 2.7 %) finds the shortest cell path,
//! which is then pulled taut with line of sight on that grid (segment samples
//! every quarter cell must fall in free cells): greedy skips, vertex pulls
//! towards the neighbours' chord and corner cuts. A sample in a free cell may
//! be up to half a cell diagonal closer to an obstacle than the footprint, so
//! the reference can only be slightly *shorter* than what is feasible.
//!
//! Maps: the project's two, the four Nav2 maps (skipped when absent), three
//! public ROS maps kept in `maps/public/` (AWS RoboMaker small house and
//! bookstore, the TurtleBot3 world) and three generated ones (a maze, rooms
//! joined by doors from 0.55 to 1.3 m wide, a field of random clutter), all
//! with a 0.22 m robot and 0.05 m clearance at the default planner settings.
//! Pairs come from a seeded stream apart from the planner's. Every pair is
//! connected for the reference, so a planning error is a false "no path".
//! The grid search fallback ([`plan::Plan::grid_fallback`]) is counted, and the
//! roadmap-only figures are given apart.
//!
//! The default test checks a subset (five maps × 8 pairs) and the pairs that
//! used to go round a narrow gap on depot and warehouse;
//! `cargo test --release --test suite path_quality:: -- --ignored --nocapture` runs the
//! full measurement (twelve maps × 30 pairs) and prints the table.

use crate::common::{nav2_maps, root};
use rand::RngExt;
use slipwatch::plan::{self, Collider, MapPrep};
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::{OccupancyGrid, World};
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

const FOOTPRINT: f64 = 0.27;
const MARGIN: f64 = 1e-3;

/// Footprint-inflated free grid and its geometry.
struct Grid {
    w: usize,
    h: usize,
    res: f64,
    origin: [f64; 2],
    free: Vec<bool>,
}

impl Grid {
    fn new(world: &World, fp: f64) -> Grid {
        let g = &world.grid;
        let (w, h) = (g.width, g.height);
        let mut free = vec![false; w * h];
        for j in 0..h {
            for i in 0..w {
                if world.blocked_cell(i, j) {
                    continue;
                }
                let c = g.cell_center(i, j);
                free[j * w + i] = world.clearance(c[0], c[1], fp + 0.01) > fp + MARGIN;
            }
        }
        Grid {
            w,
            h,
            res: g.resolution,
            origin: g.origin,
            free,
        }
    }

    fn cell(&self, p: [f64; 2]) -> Option<(usize, usize)> {
        let i = ((p[0] - self.origin[0]) / self.res).floor();
        let j = ((p[1] - self.origin[1]) / self.res).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.w && (j as usize) < self.h)
            .then_some((i as usize, j as usize))
    }

    fn free_at(&self, p: [f64; 2]) -> bool {
        self.cell(p).is_some_and(|(i, j)| self.free[j * self.w + i])
    }

    fn center(&self, k: usize) -> [f64; 2] {
        let (i, j) = (k % self.w, k / self.w);
        [
            self.origin[0] + (i as f64 + 0.5) * self.res,
            self.origin[1] + (j as f64 + 0.5) * self.res,
        ]
    }

    fn los(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let d = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (d / (0.25 * self.res)).ceil().max(1.0) as usize;
        (0..=n).all(|s| {
            let t = s as f64 / n as f64;
            self.free_at([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t])
        })
    }

    /// 16-connected Dijkstra from the cell of `a` to the cell of `b`: [a, centres…, b].
    fn dijkstra(&self, a: [f64; 2], b: [f64; 2]) -> Option<Vec<[f64; 2]>> {
        #[derive(PartialEq)]
        struct E(f64, usize);
        impl Eq for E {}
        impl Ord for E {
            fn cmp(&self, o: &Self) -> Ordering {
                o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
            }
        }
        impl PartialOrd for E {
            fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
                Some(self.cmp(o))
            }
        }
        let (ca, cb) = (self.cell(a)?, self.cell(b)?);
        let (sa, sb) = (ca.1 * self.w + ca.0, cb.1 * self.w + cb.0);
        if !self.free[sa] || !self.free[sb] {
            return None;
        }
        let mut moves: Vec<(isize, isize, f64)> = Vec::new();
        for (di, dj) in [(1, 0), (1, 1), (2, 1), (1, 2)] {
            for (si, sj) in [(1, 1), (-1, 1), (1, -1), (-1, -1)] {
                let m = (di * si, dj * sj);
                for m in [m, (m.1, m.0)] {
                    if !moves.iter().any(|x| (x.0, x.1) == m) {
                        moves.push((m.0, m.1, ((m.0 * m.0 + m.1 * m.1) as f64).sqrt()));
                    }
                }
            }
        }
        let mut dist = vec![f64::INFINITY; self.free.len()];
        let mut prev = vec![usize::MAX; self.free.len()];
        let mut heap = BinaryHeap::from([E(0.0, sa)]);
        dist[sa] = 0.0;
        while let Some(E(d, k)) = heap.pop() {
            if d > dist[k] {
                continue;
            }
            if k == sb {
                break;
            }
            let (i, j) = ((k % self.w) as isize, (k / self.w) as isize);
            for &(di, dj, c) in &moves {
                let (ni, nj) = (i + di, j + dj);
                if ni < 0 || nj < 0 || ni >= self.w as isize || nj >= self.h as isize {
                    continue;
                }
                let nk = nj as usize * self.w + ni as usize;
                // The cells a move passes through must be free too.
                let through = |x: isize, y: isize| self.free[y as usize * self.w + x as usize];
                let ok = self.free[nk]
                    && match (di.abs(), dj.abs()) {
                        (1, 1) => through(i + di, j) && through(i, j + dj),
                        (2, 1) => through(i + di / 2, j) && through(i + di / 2, j + dj),
                        (1, 2) => through(i, j + dj / 2) && through(i + di, j + dj / 2),
                        _ => true,
                    };
                let nd = d + c * self.res;
                if ok && nd < dist[nk] {
                    dist[nk] = nd;
                    prev[nk] = k;
                    heap.push(E(nd, nk));
                }
            }
        }
        if !dist[sb].is_finite() {
            return None;
        }
        let mut cells = vec![sb];
        while *cells.last().unwrap() != sa {
            cells.push(prev[*cells.last().unwrap()]);
        }
        cells.reverse();
        let mut path = vec![a];
        path.extend(cells[1..cells.len() - 1].iter().map(|&k| self.center(k)));
        path.push(b);
        Some(path)
    }

    /// Pull a grid path taut with grid line of sight.
    fn taut(&self, p: &[[f64; 2]]) -> Vec<[f64; 2]> {
        let lerp =
            |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
        let skip = |p: &[[f64; 2]]| {
            let mut out = vec![p[0]];
            let mut i = 0;
            while i + 1 < p.len() {
                let mut j = i + 1;
                while j + 1 < p.len() && self.los(p[i], p[j + 1]) {
                    j += 1;
                }
                out.push(p[j]);
                i = j;
            }
            out
        };
        let mut p = skip(p);
        for _ in 0..8 {
            for i in 1..p.len().saturating_sub(1) {
                let (a, v, b) = (p[i - 1], p[i], p[i + 1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let l2 = dx * dx + dy * dy;
                let t = if l2 > 0.0 {
                    (((v[0] - a[0]) * dx + (v[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let target = lerp(a, b, t);
                let ok = |q| self.los(a, q) && self.los(q, b);
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..10 {
                    let m = 0.5 * (lo + hi);
                    if ok(lerp(v, target, m)) {
                        lo = m;
                    } else {
                        hi = m;
                    }
                }
                p[i] = lerp(v, target, lo);
            }
            p = skip(&p);
            let mut cut = vec![p[0]];
            for i in 1..p.len().saturating_sub(1) {
                let (a, v, b) = (p[i - 1], p[i], p[i + 1]);
                let (t1, t2) = (lerp(v, a, 0.2), lerp(v, b, 0.2));
                if self.los(t1, t2) {
                    cut.extend([t1, t2]);
                } else {
                    cut.push(v);
                }
            }
            cut.push(*p.last().unwrap());
            p = cut;
        }
        skip(&p)
    }
}

struct MapCase {
    name: String,
    ls: LoadedScenario,
    world: World,
}

fn our_map(name: &str, rel: &str) -> MapCase {
    let ls = LoadedScenario::from_path(&root().join(rel)).expect("scenario loads");
    let world = World::build(&ls).expect("world builds");
    MapCase {
        name: name.into(),
        ls,
        world,
    }
}

fn yaml_scenario(dir: &Path, yaml: &str) -> LoadedScenario {
    let text = format!(
        "name = \"{yaml}\"\n[map]\nyaml = \"{yaml}.yaml\"\nunknown = \"occupied\"\n[task]\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\n"
    );
    LoadedScenario::from_text(dir.join("pq.toml"), Source::Dir(dir.to_path_buf()), text)
        .expect("scenario parses")
}

fn nav2_map(dir: &Path, yaml: &str) -> MapCase {
    let ls = yaml_scenario(dir, yaml);
    let world = World::build(&ls).expect("world builds");
    MapCase {
        name: yaml.into(),
        ls,
        world,
    }
}

/// A generated map: `grid` with the scenario of a map file (whose map is not loaded).
fn generated(name: &str, grid: OccupancyGrid) -> MapCase {
    let ls = yaml_scenario(&root().join("maps/public"), "small_house");
    let world = World::with_grid(&ls, grid).expect("world builds");
    MapCase {
        name: name.into(),
        ls,
        world,
    }
}

/// Mark cells whose centre lies in `[x0, y0, x1, y1]` (m) occupied.
fn fill(g: &mut OccupancyGrid, r: [f64; 4]) {
    let res = g.resolution;
    let i0 = ((r[0] - g.origin[0]) / res).round().max(0.0) as usize;
    let j0 = ((r[1] - g.origin[1]) / res).round().max(0.0) as usize;
    let i1 = (((r[2] - g.origin[0]) / res).round().max(0.0) as usize).min(g.width);
    let j1 = (((r[3] - g.origin[1]) / res).round().max(0.0) as usize).min(g.height);
    for j in j0..j1 {
        for i in i0..i1 {
            g.set(i, j, 100);
        }
    }
}

/// A perfect maze (depth-first, seeded) of 12 × 12 cells of 1.2 m, 0.1 m walls.
fn maze() -> OccupancyGrid {
    let (n, cell, wall) = (12usize, 1.2, 0.1);
    let side = n as f64 * cell + wall;
    let mut g = OccupancyGrid::filled(
        (side / 0.05).round() as usize,
        (side / 0.05).round() as usize,
        0.05,
        [0.0, 0.0],
        0,
    );
    // Walls: right (east) and top (north) of every cell, removed where the maze opens.
    let mut east = vec![true; n * n];
    let mut north = vec![true; n * n];
    let mut seen = vec![false; n * n];
    let mut rng = slipwatch::rng::stream(3, "path-quality maze");
    let mut stack = vec![0usize];
    seen[0] = true;
    while let Some(&c) = stack.last() {
        let (i, j) = (c % n, c / n);
        let mut next = Vec::new();
        if i + 1 < n && !seen[c + 1] {
            next.push(c + 1);
        }
        if i > 0 && !seen[c - 1] {
            next.push(c - 1);
        }
        if j + 1 < n && !seen[c + n] {
            next.push(c + n);
        }
        if j > 0 && !seen[c - n] {
            next.push(c - n);
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let m = next[rng.random_range(0..next.len())];
        match m {
            m if m == c + 1 => east[c] = false,
            m if m + 1 == c => east[m] = false,
            m if m == c + n => north[c] = false,
            _ => north[m] = false,
        }
        seen[m] = true;
        stack.push(m);
    }
    fill(&mut g, [0.0, 0.0, side, wall]);
    fill(&mut g, [0.0, 0.0, wall, side]);
    for c in 0..n * n {
        let (x, y) = ((c % n) as f64 * cell + wall, (c / n) as f64 * cell + wall);
        if east[c] {
            fill(&mut g, [x + cell - wall, y - wall, x + cell, y + cell]);
        }
        if north[c] {
            fill(&mut g, [x - wall, y + cell - wall, x + cell, y + cell]);
        }
    }
    g
}

/// 6 × 4 rooms of 5 × 5 m with 0.15 m walls; every inner wall has a door whose
/// width is drawn from 0.55–1.3 m (the footprint disc is 0.54 m wide).
fn rooms() -> OccupancyGrid {
    let (nx, ny, room, wall) = (6usize, 4usize, 5.0, 0.15);
    let (wm, hm) = (nx as f64 * room + wall, ny as f64 * room + wall);
    let mut g = OccupancyGrid::filled(
        (wm / 0.05).round() as usize,
        (hm / 0.05).round() as usize,
        0.05,
        [0.0, 0.0],
        0,
    );
    let mut rng = slipwatch::rng::stream(5, "path-quality rooms");
    let door = |rng: &mut slipwatch::rng::Stream| {
        let w: f64 = rng.random_range(0.55..1.3);
        let at: f64 = rng.random_range(0.5..room - 0.5 - w);
        (at, w)
    };
    for i in 0..=nx {
        let x = i as f64 * room;
        for j in 0..ny {
            let y = j as f64 * room;
            if i == 0 || i == nx {
                fill(&mut g, [x, y, x + wall, y + room + wall]);
                continue;
            }
            let (at, w) = door(&mut rng);
            fill(&mut g, [x, y, x + wall, y + at]);
            fill(&mut g, [x, y + at + w, x + wall, y + room + wall]);
        }
    }
    for j in 0..=ny {
        let y = j as f64 * room;
        for i in 0..nx {
            let x = i as f64 * room;
            if j == 0 || j == ny {
                fill(&mut g, [x, y, x + room + wall, y + wall]);
                continue;
            }
            let (at, w) = door(&mut rng);
            fill(&mut g, [x, y, x + at, y + wall]);
            fill(&mut g, [x + at + w, y, x + room + wall, y + wall]);
        }
    }
    g
}

/// A 25 × 25 m field with 90 random boxes of 0.2–2 m sides.
fn clutter() -> OccupancyGrid {
    let side = 25.0;
    let mut g = OccupancyGrid::filled(500, 500, 0.05, [0.0, 0.0], 0);
    let mut rng = slipwatch::rng::stream(9, "path-quality clutter");
    for _ in 0..90 {
        let (w, h): (f64, f64) = (rng.random_range(0.2..2.0), rng.random_range(0.2..2.0));
        let (x, y): (f64, f64) = (
            rng.random_range(0.0..side - w),
            rng.random_range(0.0..side - h),
        );
        fill(&mut g, [x, y, x + w, y + h]);
    }
    g
}

#[derive(Debug)]
struct Row {
    map: String,
    cells: usize,
    pairs: usize,
    median: f64,
    p90: f64,
    max: f64,
    /// False "no path" (every pair is connected for the reference).
    failures: usize,
    /// Pairs the grid search planned (the roadmap left them apart).
    fallbacks: usize,
    /// Roadmap-only p90 and max (pairs without the fallback).
    prm_p90: f64,
    prm_max: f64,
    /// Mean warm plan time (map preprocessing reused), ms.
    ms: f64,
    /// Map preprocessing (collider, distance transform, passages), ms.
    prep_ms: f64,
    passages: usize,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[k]
}

/// Plan `pairs` random pairs (with a reference path) on `m` with the default planner.
fn measure(m: &MapCase, pairs: usize) -> Row {
    let mut s = m.ls.scenario.clone();
    s.robot.radius = FOOTPRINT - 0.05;
    s.planner = Default::default();
    s.planner.clearance = 0.05;
    assert_eq!(s.planner.samples, 500);
    let grid = Grid::new(&m.world, FOOTPRINT);
    let t0 = Instant::now();
    let prep = Arc::new(MapPrep::new(&m.world, FOOTPRINT).expect("preprocesses"));
    let prep_ms = t0.elapsed().as_secs_f64() * 1e3;
    let col = Collider::new(&m.world, FOOTPRINT);
    let b = m.world.grid.bounds();
    let mut rng = slipwatch::rng::stream(11, &format!("path-quality pairs {}", m.name));
    let point = |rng: &mut slipwatch::rng::Stream| loop {
        let p = [rng.random_range(b[0]..b[2]), rng.random_range(b[1]..b[3])];
        if grid.free_at(p) && col.point_free(p) {
            return p;
        }
    };
    let (mut ratios, mut prm_ratios, mut failures, mut fallbacks, mut ms) =
        (Vec::new(), Vec::new(), 0, 0, 0.0);
    let mut tries = 0;
    while ratios.len() + failures < pairs {
        tries += 1;
        assert!(tries < 40 * pairs, "{}: too few connected pairs", m.name);
        let (a, g) = (point(&mut rng), point(&mut rng));
        if (a[0] - g[0]).hypot(a[1] - g[1]) < 1.0 {
            continue;
        }
        let Some(cells) = grid.dijkstra(a, g) else {
            continue; // different free regions: no path exists
        };
        let reference = plan::path_length(&grid.taut(&cells));
        let straight = (a[0] - g[0]).hypot(a[1] - g[1]);
        assert!(reference >= straight - 1e-9);
        if grid.los(a, g) {
            assert!(
                (reference - straight).abs() < 1e-9,
                "{reference} vs {straight}"
            );
        }
        s.task.start = [a[0], a[1], 0.0];
        s.task.goal = g;
        s.seed = tries as u64;
        let t0 = Instant::now();
        match plan::plan_with(&s, &m.world, &prep) {
            Ok(p) => {
                ms += t0.elapsed().as_secs_f64() * 1e3;
                let r = p.length / reference;
                if r > 1.03 || p.grid_fallback {
                    println!(
                        "  {}: {a:.2?} → {g:.2?}: {:.2} m vs reference {reference:.2} m ({r:.3}){}",
                        m.name,
                        p.length,
                        if p.grid_fallback {
                            " grid fallback"
                        } else {
                            ""
                        }
                    );
                }
                if let Some(dir) = std::env::var_os("PATH_QUALITY_PNG").filter(|_| r > 1.05) {
                    // Figures of the worst pairs, for looking into them.
                    let png = Path::new(&dir).join(format!("{}-{tries}.png", m.name));
                    let img = plan::render_roadmap(&m.world, &p, &s);
                    plan::write_png_atomic(&png, &img).expect("png written");
                }
                if p.grid_fallback {
                    fallbacks += 1;
                } else {
                    prm_ratios.push(r);
                }
                ratios.push(r);
            }
            Err(e) => {
                println!("  {}: {a:.2?} → {g:.2?} FAILED: {e}", m.name);
                failures += 1;
            }
        }
    }
    ratios.sort_by(f64::total_cmp);
    prm_ratios.sort_by(f64::total_cmp);
    let n = ratios.len().max(1);
    Row {
        map: m.name.clone(),
        cells: m.world.grid.width * m.world.grid.height,
        pairs,
        median: quantile(&ratios, 0.5),
        p90: quantile(&ratios, 0.9),
        max: *ratios.last().unwrap_or(&f64::NAN),
        failures,
        fallbacks,
        prm_p90: quantile(&prm_ratios, 0.9),
        prm_max: *prm_ratios.last().unwrap_or(&f64::NAN),
        ms: ms / n as f64,
        prep_ms,
        passages: prep.passages().len(),
    }
}

const NAV2: [&str; 4] = ["depot", "depot_speed", "tb3_sandbox", "warehouse"];
const PUBLIC: [&str; 3] = ["small_house", "bookstore", "tb3_world"];

/// The maps named in `names` (our two, Nav2, public, generated), in that order.
fn maps(names: &[&str]) -> Vec<MapCase> {
    let want = |n: &str| names.contains(&n);
    let mut v = Vec::new();
    if want("shelves") {
        v.push(our_map("shelves", "maps/default.toml"));
    }
    if want("office") {
        v.push(our_map("office", "maps/office.toml"));
    }
    if NAV2.iter().any(|n| want(n)) {
        match nav2_maps() {
            Some(dir) => v.extend(NAV2.iter().filter(|n| want(n)).map(|y| nav2_map(&dir, y))),
            None => slipwatch::shared_data::report_skip("path quality on the Nav2 maps"),
        }
    }
    let public = root().join("maps/public");
    v.extend(
        PUBLIC
            .iter()
            .filter(|n| want(n))
            .map(|y| nav2_map(&public, y)),
    );
    if want("maze") {
        v.push(generated("maze", maze()));
    }
    if want("rooms") {
        v.push(generated("rooms", rooms()));
    }
    if want("clutter") {
        v.push(generated("clutter", clutter()));
    }
    v
}

fn check(cases: &[MapCase], pairs: usize) {
    let rows: Vec<Row> = cases.iter().map(|m| measure(m, pairs)).collect();
    println!(
        "| map | cells | pairs | false no-path | grid fallback | median | p90 | max | PRM-only p90 | PRM-only max | warm plan ms | prep ms | passage nodes |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} | {:.1} | {} |",
            r.map,
            r.cells,
            r.pairs,
            r.failures,
            r.fallbacks,
            r.median,
            r.p90,
            r.max,
            r.prm_p90,
            r.prm_max,
            r.ms,
            r.prep_ms,
            r.passages
        );
    }
    let mut all: Vec<f64> = Vec::new();
    for r in &rows {
        all.push(r.max);
    }
    let total: usize = rows.iter().map(|r| r.pairs).sum();
    let fails: usize = rows.iter().map(|r| r.failures).sum();
    let falls: usize = rows.iter().map(|r| r.fallbacks).sum();
    println!(
        "all: {} maps, {total} pairs, {fails} false no-path, {falls} grid fallbacks",
        rows.len()
    );
    for r in &rows {
        assert_eq!(r.failures, 0, "{r:?}");
        assert!(r.median <= 1.02 && r.p90 <= 1.03 && r.max <= 1.15, "{r:?}");
    }
}

#[test]
fn paths_are_near_shortest_on_a_subset() {
    check(
        &maps(&["shelves", "office", "depot", "small_house", "rooms"]),
        8,
    );
}

/// The pairs whose paths went round before the roadmap had narrow-passage nodes
/// (ratios 1.35 on depot and 1.31 on warehouse), over several planner seeds.
#[test]
fn former_detours_through_narrow_gaps_are_gone() {
    let Some(dir) = nav2_maps() else {
        slipwatch::shared_data::report_skip("former detours on depot and warehouse");
        return;
    };
    let cases = [
        ("depot", [25.09, 4.56], [15.13, 1.05]),
        ("warehouse", [0.40, 24.02], [-9.84, 4.36]),
    ];
    for (map, a, g) in cases {
        let m = nav2_map(&dir, map);
        let grid = Grid::new(&m.world, FOOTPRINT);
        let reference = plan::path_length(&grid.taut(&grid.dijkstra(a, g).expect("connected")));
        let mut s = m.ls.scenario.clone();
        s.robot.radius = FOOTPRINT - 0.05;
        s.planner = Default::default();
        s.planner.clearance = 0.05;
        s.task.start = [a[0], a[1], 0.0];
        s.task.goal = g;
        for seed in 0..4 {
            s.seed = seed;
            let p = plan::plan(&s, &m.world).expect("plans");
            let r = p.length / reference;
            println!(
                "{map} seed {seed}: {:.2} m vs {reference:.2} m ({r:.3})",
                p.length
            );
            assert!(r <= 1.15, "{map} seed {seed}: ratio {r:.3}");
        }
    }
}

/// `PATH_QUALITY_MAPS=depot,warehouse` restricts the full measurement to some
/// maps, `PATH_QUALITY_PAIRS=N` sets the pairs per map; `PATH_QUALITY_PNG=DIR`
/// writes the roadmap figure of every pair over 1.05 there.
#[test]
#[ignore = "full measurement: twelve maps × 30 pairs (the default suite runs the subset)"]
fn paths_are_near_shortest_on_twelve_maps() {
    let all = [
        "shelves",
        "office",
        "depot",
        "depot_speed",
        "tb3_sandbox",
        "warehouse",
        "small_house",
        "bookstore",
        "tb3_world",
        "maze",
        "rooms",
        "clutter",
    ];
    let only = std::env::var("PATH_QUALITY_MAPS").unwrap_or_default();
    let names: Vec<&str> = if only.is_empty() {
        all.to_vec()
    } else {
        only.split(',').collect()
    };
    let pairs = std::env::var("PATH_QUALITY_PAIRS")
        .ok()
        .and_then(|p| p.parse().ok())
        .unwrap_or(30);
    check(&maps(&names), pairs);
}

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
//! The default test checks a subset (two of our maps and depot, 12 pairs each)
//! and the pairs that used to go round a narrow gap on depot and warehouse;
//! `cargo test --release --test path_quality -- --ignored --nocapture` runs the
//! full measurement (five maps × 30 pairs) and prints the table.

use rand::RngExt;
use slipwatch::plan::{self, Collider};
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::World;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::path::Path;
use std::time::Instant;

const FOOTPRINT: f64 = 0.27;
const MARGIN: f64 = 1e-3;

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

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
    let ls = LoadedScenario::from_path(&manifest().join(rel)).expect("scenario loads");
    let world = World::build(&ls).expect("world builds");
    MapCase {
        name: name.into(),
        ls,
        world,
    }
}

fn nav2_map(dir: &Path, yaml: &str) -> MapCase {
    let text = format!(
        "name = \"{yaml}\"\n[map]\nyaml = \"{yaml}.yaml\"\nunknown = \"occupied\"\n[task]\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\n"
    );
    let ls = LoadedScenario::from_text(dir.join("pq.toml"), Source::Dir(dir.to_path_buf()), text)
        .expect("scenario parses");
    let world = World::build(&ls).expect("world builds");
    MapCase {
        name: yaml.into(),
        ls,
        world,
    }
}

#[derive(Debug)]
struct Row {
    map: String,
    pairs: usize,
    median: f64,
    p90: f64,
    max: f64,
    failures: usize,
    ms: f64,
    /// Narrow-passage nodes the roadmap starts with, and the ms to find them.
    passages: usize,
    passage_ms: f64,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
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
    let passages = plan::passages::passage_nodes(&m.world, FOOTPRINT, 250).len();
    let passage_ms = t0.elapsed().as_secs_f64() * 1e3;
    let col = Collider::new(&m.world, FOOTPRINT);
    let b = m.world.grid.bounds();
    let mut rng = slipwatch::rng::stream(7, &format!("path-quality {}", m.name));
    let point = |rng: &mut slipwatch::rng::Stream| loop {
        let p = [rng.random_range(b[0]..b[2]), rng.random_range(b[1]..b[3])];
        if grid.free_at(p) && col.point_free(p) {
            return p;
        }
    };
    let (mut ratios, mut failures, mut ms) = (Vec::new(), 0, 0.0);
    let mut tries = 0;
    while ratios.len() + failures < pairs {
        tries += 1;
        assert!(tries < 20 * pairs, "{}: too few connected pairs", m.name);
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
        match plan::plan(&s, &m.world) {
            Ok(p) => {
                ms += t0.elapsed().as_secs_f64() * 1e3;
                let r = p.length / reference;
                if r > 1.05 {
                    println!(
                        "  {}: {a:.2?} → {g:.2?}: {:.2} m vs reference {reference:.2} m ({r:.3})",
                        m.name, p.length
                    );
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
    let n = ratios.len().max(1);
    Row {
        map: m.name.clone(),
        pairs,
        median: quantile(&ratios, 0.5),
        p90: quantile(&ratios, 0.9),
        max: *ratios.last().unwrap_or(&f64::NAN),
        failures,
        ms: ms / n as f64,
        passages,
        passage_ms,
    }
}

fn maps(nav2: &[&str]) -> Vec<MapCase> {
    let mut v = vec![
        our_map("shelves", "maps/default.toml"),
        our_map("office", "maps/office.toml"),
    ];
    match slipwatch::shared_data::nav2_maps(manifest()) {
        Some(dir) => v.extend(nav2.iter().map(|y| nav2_map(&dir, y))),
        None => slipwatch::shared_data::report_skip("path quality on the Nav2 maps"),
    }
    v
}

fn check(cases: &[MapCase], pairs: usize) {
    println!("| map | pairs | median | p90 | max | failures | mean plan ms | passage nodes (ms) |");
    println!("|---|---|---|---|---|---|---|---|");
    let rows: Vec<Row> = cases.iter().map(|m| measure(m, pairs)).collect();
    for r in &rows {
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {} | {:.1} | {} ({:.1}) |",
            r.map, r.pairs, r.median, r.p90, r.max, r.failures, r.ms, r.passages, r.passage_ms
        );
    }
    for r in &rows {
        assert_eq!(r.failures, 0, "{r:?}");
        assert!(r.median <= 1.02 && r.p90 <= 1.05 && r.max <= 1.15, "{r:?}");
    }
}

#[test]
fn paths_are_near_shortest_on_a_subset() {
    check(&maps(&["depot"]), 12);
}

/// The pairs whose paths went round before the roadmap had narrow-passage nodes
/// (ratios 1.35 on depot and 1.31 on warehouse), over several planner seeds.
#[test]
fn former_detours_through_narrow_gaps_are_gone() {
    let Some(dir) = slipwatch::shared_data::nav2_maps(manifest()) else {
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

/// `PATH_QUALITY_MAPS=depot,warehouse` restricts the full measurement to some maps.
#[test]
#[ignore = "full measurement: five maps × 30 pairs (~30 s; the default suite runs the subset)"]
fn paths_are_near_shortest_on_five_maps() {
    let mut cases = maps(&["depot", "tb3_sandbox", "warehouse"]);
    if let Ok(only) = std::env::var("PATH_QUALITY_MAPS") {
        cases.retain(|m| only.split(',').any(|n| n == m.name));
    }
    check(&cases, 30);
}

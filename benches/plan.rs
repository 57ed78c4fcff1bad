//! PRM benchmarks on the Nav2 depot map (falls back to maps/default.toml when
//! ../shared/maps/nav2 is absent), footprint 0.27 m, start (1.5, 1.5), goal
//! (28, 13.5):
//!
//! - `prm` / `prm_star`: roadmap build (the full budget) + A* query, at 500
//!   and 4000 samples, on the collider `plan()` uses (the map preprocessing's:
//!   parry2d with the distance transform's clearance bounds; built once,
//!   outside the timing, as OMPL's validity checker is) — the figure to
//!   compare with OMPL's PRM on depot with the same disc
//!   (`benches/ompl/prm_depot.cpp`, run beside this bench: docs/BENCHMARKS.md).
//!   `prm_passages` / `prm_star_passages`: the same
//!   roadmap starting with the narrow-passage nodes `plan()` uses (found once
//!   outside the timing, like the collider; `passage_nodes` times that step).
//!   `prm_any_angle`: build + Lazy Theta* instead.
//! - `planner_new` / `planner_new_star`: everything `plan()` does cold
//!   (map preprocessing — collider, distance transform, passage nodes, cell
//!   classes — then roadmap, query, taut pulling, corner arcs);
//!   `plan_warm` / `plan_warm_star`: the same with the map preprocessing
//!   reused ([`MapPrep`], built once); `map_prep`: that preprocessing alone.
//! - `kdtree` / `brute_force`: build + A* with the kiddo k-d tree vs a
//!   brute-force neighbour baseline, 250 … 4000 samples, k = 10.
//!
//! `cargo bench --bench plan`

use slipwatch::plan::prm::{self, NeighborSearch, PrmConfig};
use slipwatch::plan::{Collider, MapPrep, astar, passages};
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::World;
use std::path::{Path, PathBuf};
use std::sync::{Arc, LazyLock};

fn main() {
    divan::main();
}

struct Setup {
    world: World,
    start: [f64; 2],
    goal: [f64; 2],
}

fn nav2_dir() -> Option<PathBuf> {
    slipwatch::shared_data::nav2_maps(Path::new(env!("CARGO_MANIFEST_DIR")))
}

static SETUP: LazyLock<Setup> = LazyLock::new(|| {
    let (ls, start, goal) = match nav2_dir() {
        Some(dir) => {
            let text = "name = \"depot\"\n[map]\nyaml = \"depot.yaml\"\n[task]\nstart = [1.5, 1.5, 0.0]\ngoal = [28.0, 13.5]\n";
            let ls =
                LoadedScenario::from_text(dir.join("bench.toml"), Source::Dir(dir), text.into())
                    .expect("bench scenario");
            (ls, [1.5, 1.5], [28.0, 13.5])
        }
        None => {
            eprintln!("Nav2 maps absent: benchmarking on maps/default.toml instead of depot");
            let ls = LoadedScenario::from_path(
                &Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/default.toml"),
            )
            .unwrap();
            (ls, [1.0, 1.0], [18.0, 10.0])
        }
    };
    let world = World::build(&ls).expect("world");
    Setup { world, start, goal }
});

fn build_and_query(samples: usize, search: NeighborSearch) -> Option<Vec<usize>> {
    let s = &*SETUP;
    let cfg = PrmConfig {
        search,
        ..PrmConfig::new(false, samples, 10, false)
    };
    let mut rng = slipwatch::rng::stream(42, "planner");
    let b = prm::build(PREP.collider(), s.start, s.goal, &[], &cfg, &mut rng);
    astar::astar(&b.nodes, &b.edges, 0, 1)
}

/// The narrow-passage nodes of depot, found once (map preprocessing, like the
/// collider; timed alone in `passage_nodes`).
static SEEDS: LazyLock<Vec<[f64; 2]>> =
    LazyLock::new(|| passages::passage_nodes(&SETUP.world, 0.27, 250));

/// Roadmap build (full budget) + a query: A* (as OMPL's PRM) or the any-angle one;
/// `seeded`: the roadmap starts with the narrow-passage nodes, as `plan()`'s does.
fn build_and(samples: usize, star: bool, any_angle: bool, seeded: bool) -> Option<Vec<usize>> {
    let s = &*SETUP;
    let cfg = PrmConfig::new(star, samples, 10, false);
    let seeds: &[[f64; 2]] = if seeded { &SEEDS } else { &[] };
    let mut rng = slipwatch::rng::stream(42, "planner");
    let col = PREP.collider();
    let b = prm::build(col, s.start, s.goal, seeds, &cfg, &mut rng);
    if any_angle {
        astar::lazy_theta_star(&b.nodes, &b.edges, 0, 1, col)
    } else {
        astar::astar(&b.nodes, &b.edges, 0, 1)
    }
}

const OMPL_SIZES: [usize; 2] = [500, 4000];

/// Build + A*: the figure comparable with OMPL's PRM (roadmap + graph search).
#[divan::bench(args = OMPL_SIZES, sample_count = 30)]
fn prm(samples: usize) -> Option<Vec<usize>> {
    build_and(divan::black_box(samples), false, false, false)
}

/// As `prm`, the roadmap starting with the narrow-passage nodes (found outside the
/// timing: add `passage_nodes`): the default roadmap.
#[divan::bench(args = OMPL_SIZES, sample_count = 30)]
fn prm_passages(samples: usize) -> Option<Vec<usize>> {
    build_and(divan::black_box(samples), false, false, true)
}

#[divan::bench(args = OMPL_SIZES, sample_count = 30)]
fn prm_star(samples: usize) -> Option<Vec<usize>> {
    build_and(divan::black_box(samples), true, false, false)
}

#[divan::bench(args = OMPL_SIZES, sample_count = 30)]
fn prm_star_passages(samples: usize) -> Option<Vec<usize>> {
    build_and(divan::black_box(samples), true, false, true)
}

/// The narrow-passage nodes alone: distance transform + gap cells + thinning.
#[divan::bench(sample_count = 30)]
fn passage_nodes() -> usize {
    passages::passage_nodes(&SETUP.world, divan::black_box(0.27), 250).len()
}

/// Build + Lazy Theta* (the planner runs both queries).
#[divan::bench(args = OMPL_SIZES, sample_count = 30)]
fn prm_any_angle(samples: usize) -> Option<Vec<usize>> {
    build_and(divan::black_box(samples), false, true, false)
}

fn scenario_text(samples: usize, kind: &str) -> String {
    match nav2_dir() {
        Some(_) => format!(
            "name = \"depot\"\n[map]\nyaml = \"depot.yaml\"\n[task]\nstart = [1.5, 1.5, 0.0]\ngoal = [28.0, 13.5]\n[planner]\nsamples = {samples}\nkind = \"{kind}\"\n"
        ),
        None => format!(
            "name = \"d\"\n[map]\nyaml = \"shelves.yaml\"\n[task]\nstart = [1.0, 1.0, 0.0]\ngoal = [18.0, 10.0]\n[planner]\nsamples = {samples}\nkind = \"{kind}\"\n"
        ),
    }
}

fn planner_new_with(samples: usize, kind: &str) -> usize {
    let s = &*SETUP;
    let sc: slipwatch::scenario::Scenario = toml::from_str(&scenario_text(samples, kind)).unwrap();
    slipwatch::plan::Planner::new(&sc, &s.world)
        .map(|p| p.plan().path.len())
        .unwrap_or(0)
}

/// The whole `plan()` cold (the first plan on a loaded map): map preprocessing
/// (collider, distance transform, passages, cell classes), roadmap, query, taut
/// pulling, corner arcs.
#[divan::bench(args = OMPL_SIZES, sample_count = 20)]
fn planner_new(samples: usize) -> usize {
    planner_new_with(divan::black_box(samples), "prm")
}

#[divan::bench(args = OMPL_SIZES, sample_count = 20)]
fn planner_new_star(samples: usize) -> usize {
    planner_new_with(divan::black_box(samples), "prm-star")
}

/// The map preprocessing of depot for the default footprint, built once for the warm rows.
static PREP: LazyLock<Arc<MapPrep>> =
    LazyLock::new(|| Arc::new(MapPrep::new(&SETUP.world, 0.27).expect("prep")));

fn plan_warm_with(samples: usize, kind: &str) -> usize {
    let s = &*SETUP;
    let sc: slipwatch::scenario::Scenario = toml::from_str(&scenario_text(samples, kind)).unwrap();
    slipwatch::plan::plan_with(&sc, &s.world, &PREP)
        .map(|p| p.path.len())
        .unwrap_or(0)
}

/// The whole `plan()` warm: the map preprocessing reused (as every run of a
/// sweep on one map and every replan can).
#[divan::bench(args = OMPL_SIZES, sample_count = 20)]
fn plan_warm(samples: usize) -> usize {
    plan_warm_with(divan::black_box(samples), "prm")
}

#[divan::bench(args = OMPL_SIZES, sample_count = 20)]
fn plan_warm_star(samples: usize) -> usize {
    plan_warm_with(divan::black_box(samples), "prm-star")
}

/// The map preprocessing alone: collider + distance transform, passage nodes, cell classes.
#[divan::bench(sample_count = 20)]
fn map_prep() -> usize {
    MapPrep::new(&SETUP.world, divan::black_box(0.27))
        .map(|p| p.passages().len())
        .unwrap_or(0)
}

const SIZES: [usize; 5] = [250, 500, 1000, 2000, 4000];

#[divan::bench(args = SIZES, sample_count = 20)]
fn kdtree(samples: usize) -> Option<Vec<usize>> {
    build_and_query(divan::black_box(samples), NeighborSearch::KdTree)
}

#[divan::bench(args = SIZES, sample_count = 20)]
fn brute_force(samples: usize) -> Option<Vec<usize>> {
    build_and_query(divan::black_box(samples), NeighborSearch::BruteForce)
}

/// Map preprocessing: obstacle rectangles → parry compound (BVH), without the
/// clearance bounds.
#[divan::bench(sample_count = 20)]
fn collider_build() -> Collider {
    let s = &*SETUP;
    Collider::new(&s.world, 0.27)
}

fn random_nodes(n: usize) -> Vec<[f64; 2]> {
    use rand::RngExt;
    let mut rng = slipwatch::rng::stream(7, "bench");
    (0..n)
        .map(|_| [rng.random_range(0.0..30.0), rng.random_range(0.0..15.0)])
        .collect()
}

/// Neighbour search alone (no collision checks): k = 10 for every node.
#[divan::bench(args = SIZES, sample_count = 20)]
fn knn_only_kdtree(n: usize) -> usize {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    let nodes = random_nodes(n);
    let t = ImmutableKdTree::<f64, 2>::new_from_slice(&nodes).unwrap();
    let k = std::num::NonZero::new(11).unwrap();
    nodes
        .iter()
        .map(|p| {
            t.query(p)
                .nearest_n::<SquaredEuclidean<f64>>(k)
                .execute()
                .len()
        })
        .sum()
}

#[divan::bench(args = SIZES, sample_count = 20)]
fn knn_only_brute_force(n: usize) -> usize {
    let nodes = random_nodes(n);
    let mut d: Vec<(f64, usize)> = Vec::with_capacity(n);
    let mut total = 0;
    for q in &nodes {
        d.clear();
        d.extend(
            nodes
                .iter()
                .enumerate()
                .map(|(i, p)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2), i)),
        );
        d.select_nth_unstable_by(10, |a, b| a.0.total_cmp(&b.0));
        total += d[..11].len();
    }
    total
}

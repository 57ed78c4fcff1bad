//! Planning on a generated 8000 × 8000-cell map (400 m square at 0.05 m)
//! within the memory budget: the map's preprocessing ([`plan::MapPrep`]: the
//! collider, the exact distance transform with its passage nodes, the cell
//! classes) and a plan. The peak resident set (`getrusage`'s `ru_maxrss`) is the
//! whole test process's: run with the rest of the suite it bounds this test's own
//! peak from above (a failure then may be another test's memory: run it alone,
//! `cargo test --release --test suite plan_large::`, to tell).
//!
//! The budget: 16 bytes per cell over the whole process (the grid itself
//! takes one), 1 GiB here. A wall crosses the map with one doorway 0.7 m wide
//! (the footprint disc is 0.54 m) near its end, so the route must find it;
//! the plan is checked for collisions against the grid.

use crate::common::root;
use slipwatch::plan::{self, MapPrep};
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::{OccupancyGrid, World};
use std::sync::Arc;
use std::time::Instant;

const SIDE: usize = 8000;
const RES: f64 = 0.05;
const BYTES_PER_CELL: u64 = 16;

/// Peak resident set of this process, bytes (Linux reports KiB).
fn peak_rss() -> u64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage fills the struct it is given.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    assert_eq!(rc, 0, "getrusage failed");
    ru.ru_maxrss as u64 * 1024
}

#[test]
fn a_8000_square_map_plans_within_the_memory_budget() {
    plan_large(500);
}

/// With 2 samples the roadmap cannot connect the map: the grid search (its
/// cost and parent arrays over all 64 M cells) plans within the budget too.
#[test]
#[ignore = "a grid search over 64 M cells (tens of seconds); run alone for its peak"]
fn a_8000_square_map_falls_back_to_the_grid_search_within_the_memory_budget() {
    let p = plan_large(2);
    assert!(p.grid_fallback);
}

fn plan_large(samples: usize) -> plan::Plan {
    let mut g = OccupancyGrid::filled(SIDE, SIDE, RES, [0.0, 0.0], 0);
    // A wall at x ∈ [200, 200.5] m from y = 0 to 400 m, with a 0.7 m doorway at y ∈ [380, 380.7].
    let (i0, i1) = (4000, 4010);
    let (d0, d1) = (7600, 7614);
    for j in (0..SIDE).filter(|j| !(d0..d1).contains(j)) {
        for i in i0..i1 {
            g.set(i, j, 100);
        }
    }
    // Some shelves on both sides.
    for k in 0..40 {
        let (ci, cj) = (400 + (k % 8) * 900, 300 + (k / 8) * 1400);
        if (3800..4200).contains(&ci) {
            continue;
        }
        for j in cj..cj + 600 {
            for i in ci..ci + 40 {
                g.set(i, j, 100);
            }
        }
    }
    let dir = root().join("maps/public");
    let text = "name = \"large\"\n[map]\nyaml = \"small_house.yaml\"\n[task]\nstart = [20.0, 200.0, 0.0]\ngoal = [380.0, 200.0]\n".to_string();
    let ls = LoadedScenario::from_text(dir.join("large.toml"), Source::Dir(dir), text)
        .expect("scenario parses");
    let world = World::with_grid(&ls, g).expect("world");
    let mut s = ls.scenario.clone();
    s.planner.samples = samples;
    let s = &s;
    let fp = s.robot.radius + s.planner.clearance;
    let t0 = Instant::now();
    let prep = Arc::new(MapPrep::new(&world, fp).expect("preprocesses"));
    let prep_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let p = plan::plan_with(s, &world, &prep).expect("plans");
    let plan_s = t1.elapsed().as_secs_f64();
    let rss = peak_rss();
    let budget = BYTES_PER_CELL * (SIDE * SIDE) as u64;
    println!(
        "{SIDE}² cells: preprocessing {prep_s:.2} s ({} passage nodes), plan {plan_s:.2} s \
         ({:.1} m, grid fallback {}), peak RSS {:.0} MiB of {:.0} MiB",
        prep.passages().len(),
        p.length,
        p.grid_fallback,
        rss as f64 / 1048576.0,
        budget as f64 / 1048576.0
    );
    assert!(rss <= budget, "peak RSS {rss} B over the budget {budget} B");
    // Through the doorway: up to y ≈ 380 and back, ≥ 2·√(180² + 180²) ≈ 509 m.
    assert!(
        p.path
            .iter()
            .any(|q| (q[0] - 200.25).abs() < 1.0 && q[1] > 379.5 && q[1] < 381.0)
    );
    assert!(p.length > 500.0 && p.length < 530.0, "{}", p.length);
    for w in p.path.windows(2) {
        let (a, b) = (w[0], w[1]);
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.01).ceil().max(1.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
            assert!(world.clearance(x, y, fp + 0.1) >= fp, "({x:.3}, {y:.3})");
        }
    }
    p
}

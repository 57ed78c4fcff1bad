//! Cost of the physics simulation: one simulated second (physics_hz = 500, 10 control
//! steps of 50 substeps) of the robot driving an arc, on maps of growing size, beside a
//! bare-rapier baseline (one ball among the same merged wall colliders, 500 steps).
//!
//! Steady state: the first control step (which builds rapier's broad phase) is run
//! before timing; `first_step` measures that one-off cost. `cargo bench --bench sim`. The
//! Nav2 maps are read from ../shared/maps/nav2 (or `$SLIPWATCH_SHARED`); maps that are
//! absent are skipped with a printed line.

#[path = "support/sim_maps.rs"]
mod sim_maps;

use sim_maps::{bare_world, load};
use slipwatch::sim::{Sim, resolve_faults};

fn main() {
    for name in MAPS {
        match load(name) {
            Some((ls, w)) => println!(
                "map {name}: {}×{} cells, {} wall rectangles, start {:?}",
                w.grid.width,
                w.grid.height,
                w.obstacle_rects().len(),
                ls.scenario.task.start
            ),
            None => println!("map {name}: not found, skipped"),
        }
    }
    divan::main();
}

const MAPS: [&str; 4] = ["default", "tb3_sandbox", "depot", "warehouse"];

/// One simulated second of the robot (500 substeps).
#[divan::bench(args = MAPS, sample_count = 30)]
fn robot_one_second(bencher: divan::Bencher, map: &str) {
    let Some((ls, w)) = load(map) else {
        return;
    };
    let faults = resolve_faults(&ls.scenario);
    bencher
        .with_inputs(|| {
            // Warm-up control step outside the timing: rapier builds its broad phase over
            // all wall colliders on the first step (a one-off cost, see first_step).
            let mut sim = Sim::new(&ls.scenario, &w, &faults);
            sim.step([8.0, 9.0]);
            sim
        })
        .bench_local_values(|mut sim| {
            for _ in 0..10 {
                divan::black_box(sim.step([8.0, 9.0]));
            }
            sim
        });
}

/// Bare rapier: one ball (same radius) among the same wall colliders, 500 steps.
#[divan::bench(args = MAPS, sample_count = 30)]
fn bare_rapier_one_second(bencher: divan::Bencher, map: &str) {
    let Some((ls, w)) = load(map) else {
        return;
    };
    bencher
        .with_inputs(|| bare_world(&ls, &w))
        .bench_local_values(|mut pw| {
            for _ in 0..500 {
                pw.step();
            }
            pw
        });
}

/// One-off cost: building the simulation and its first control step (broad-phase build).
#[divan::bench(args = MAPS, sample_count = 10)]
fn first_step(bencher: divan::Bencher, map: &str) {
    let Some((ls, w)) = load(map) else {
        return;
    };
    bencher.bench_local(|| {
        let mut sim = Sim::new(&ls.scenario, &w, &[]);
        divan::black_box(sim.step([8.0, 9.0]));
    });
}

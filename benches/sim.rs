//! Cost of the physics simulation: one simulated second (physics_hz = 500, 10 control
//! steps of 50 substeps) of the robot driving an arc, on maps of growing size, beside a
//! bare-rapier baseline (one ball among the same merged wall colliders, 500 steps).
//!
//! Steady state: the first control step (which builds rapier's broad phase) is run
//! before timing; `first_step` measures that one-off cost. `cargo bench --bench sim`. The Nav2 maps are read from ../shared/maps/nav2 (or
//! /work/shared/maps/nav2); maps that are absent are skipped with a printed line.

use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::sim::{Sim, resolve_faults};
use slipwatch::world::World;
use std::path::{Path, PathBuf};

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

fn nav2_dir() -> Option<PathBuf> {
    slipwatch::shared_data::nav2_maps(Path::new(env!("CARGO_MANIFEST_DIR")))
}

/// Scenario on map `name`, robot started at the free cell with most clearance near the centre.
fn load(name: &str) -> Option<(LoadedScenario, World)> {
    let (dir, yaml) = if name == "default" {
        (
            Path::new(env!("CARGO_MANIFEST_DIR")).join("maps"),
            "shelves.yaml".to_string(),
        )
    } else {
        (nav2_dir()?, format!("{name}.yaml"))
    };
    let text = |start: [f64; 2]| {
        format!(
            "name = \"bench\"\nseed = 1\nphysics_hz = 500\n[map]\nyaml = \"{yaml}\"\n[task]\nstart = [{}, {}, 0.0]\ngoal = [0.0, 0.0]\n",
            start[0], start[1]
        )
    };
    let ls = LoadedScenario::from_text(
        PathBuf::from("bench.toml"),
        Source::Dir(dir.clone()),
        text([0.0, 0.0]),
    )
    .ok()?;
    let w = World::build(&ls).ok()?;
    let b = w.grid.bounds();
    let (cx, cy) = (0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3]));
    let mut best = (f64::NEG_INFINITY, [cx, cy]);
    let step = 0.25;
    let mut y = b[1] + 1.0;
    while y < b[3] - 1.0 {
        let mut x = b[0] + 1.0;
        while x < b[2] - 1.0 {
            let c = w.clearance(x, y, 1.5);
            let score = c - 0.01 * ((x - cx).hypot(y - cy));
            if c >= 1.0 && score > best.0 {
                best = (score, [x, y]);
            }
            x += step;
        }
        y += step;
    }
    let ls = LoadedScenario::from_text(PathBuf::from("bench.toml"), Source::Dir(dir), text(best.1))
        .ok()?;
    let w = World::build(&ls).ok()?;
    Some((ls, w))
}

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
    use rapier2d::prelude::*;
    let Some((ls, w)) = load(map) else {
        return;
    };
    let start = ls.scenario.task.start;
    bencher
        .with_inputs(|| {
            let mut pw = slipwatch::sim::world::walls(&w, 500);
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(start[0] as f32, start[1] as f32))
                .linvel(Vector::new(0.4, 0.1))
                .can_sleep(false)
                .build();
            let h = pw.bodies.insert(body);
            pw.colliders
                .insert_with_parent(ColliderBuilder::ball(0.22).build(), h, &mut pw.bodies);
            pw.step();
            pw
        })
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

//! Instruction-count harness for the physics simulation (what `benches/sim.rs` times):
//! `valgrind --tool=callgrind target/release/examples/sim_profile MAP [SECONDS [REPEAT]]`
//! runs the bench's robot (wheel commands [8, 9] rad/s from the bench's start cell) for
//! SECONDS simulated seconds (default 1) after one warm-up control step, then the
//! bare-rapier baseline for as long, REPEAT times (default 1), and prints the median wall
//! times. MAP: `default` or a Nav2 map name (`tb3_sandbox`, `depot`, …).
//! Each phase is a separate function (`robot`, `bare`) so callgrind's inclusive counts
//! compare them directly; the final line prints the end pose as a determinism check.

use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::sim::Sim;
use slipwatch::world::World;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let map = args.first().map(String::as_str).unwrap_or("tb3_sandbox");
    let secs: usize = args
        .get(1)
        .map(|s| s.parse().expect("SECONDS"))
        .unwrap_or(1);
    let repeat: usize = args.get(2).map(|s| s.parse().expect("REPEAT")).unwrap_or(1);
    let (ls, w) = load(map).expect("map loads");
    let (mut t_robot, mut t_bare) = (vec![], vec![]);
    for _ in 0..repeat {
        let mut sim = Sim::new(&ls.scenario, &w, &[]);
        sim.step([8.0, 9.0]);
        let t0 = Instant::now();
        robot(&mut sim, secs);
        t_robot.push(t0.elapsed().as_secs_f64());
        let mut pw = bare_world(&ls, &w);
        let t0 = Instant::now();
        bare(&mut pw, secs);
        t_bare.push(t0.elapsed().as_secs_f64());
        if t_robot.len() == repeat {
            let p = sim.pose();
            println!(
                "{map}: rapier substeps {} of {}; pose {:?}",
                sim.rapier_substeps(),
                (10 * secs + 1) as u64 * sim.substeps_per_step(),
                (p.x, p.y, p.theta)
            );
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2] * 1e3
    };
    let (r, b) = (median(&mut t_robot), median(&mut t_bare));
    println!(
        "median of {repeat}: robot {r:.3} ms, bare {b:.3} ms, ratio {:.2}",
        r / b
    );
}

#[inline(never)]
fn robot(sim: &mut Sim, secs: usize) {
    for _ in 0..10 * secs {
        std::hint::black_box(sim.step([8.0, 9.0]));
    }
}

#[inline(never)]
fn bare(pw: &mut rapier2d::prelude::PhysicsWorld, secs: usize) {
    for _ in 0..500 * secs {
        pw.step();
    }
}

/// The bench's baseline: one ball among the same walls, stepped once.
fn bare_world(ls: &LoadedScenario, w: &World) -> rapier2d::prelude::PhysicsWorld {
    use rapier2d::prelude::*;
    let start = ls.scenario.task.start;
    let mut pw = slipwatch::sim::world::walls(w, 500);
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
}

/// The bench's scenario on map `name` (see `benches/sim.rs`).
fn load(name: &str) -> Option<(LoadedScenario, World)> {
    let (dir, yaml) = if name == "default" {
        (
            Path::new(env!("CARGO_MANIFEST_DIR")).join("maps"),
            "shelves.yaml".to_string(),
        )
    } else {
        (
            slipwatch::shared_data::nav2_maps(Path::new(env!("CARGO_MANIFEST_DIR")))?,
            format!("{name}.yaml"),
        )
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

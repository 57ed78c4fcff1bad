//! Instruction-count harness for the physics simulation (what `benches/sim.rs` times):
//! `valgrind --tool=callgrind target/release/examples/sim_profile MAP [SECONDS [REPEAT]]`
//! runs the bench's robot (wheel commands [8, 9] rad/s from the bench's start cell) for
//! SECONDS simulated seconds (default 1) after one warm-up control step, then the
//! bare-rapier baseline for as long, REPEAT times (default 1), and prints the median wall
//! times. MAP: `default` or a Nav2 map name (`tb3_sandbox`, `depot`, …).
//! Each phase is a separate function (`robot`, `bare`) so callgrind's inclusive counts
//! compare them directly; the final line prints the end pose as a determinism check.

#[path = "../benches/support/sim_maps.rs"]
mod sim_maps;

use sim_maps::{bare_world, load};
use slipwatch::sim::Sim;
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

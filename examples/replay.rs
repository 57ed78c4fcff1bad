//! Replay runs of a sweep with their drawn faults and zones and print what happened.
//! `cargo run --release --example replay -- SCENARIO POINT RUN [RUN…]`
//! (POINT: the `[sweep.grid]` point number, 0 without a grid; RUN: the run within it).

use slipwatch::run::{LoopOptions, simulate};
use slipwatch::scenario::validate;
use slipwatch::sweep::{grid, monte_carlo, zones};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ls = validate::load(std::path::Path::new(&args[0])).expect("scenario loads");
    let (world, _) = validate::validate(&ls).expect("scenario validates");
    let points = grid::points(&ls, &world).expect("grid points");
    let point = &points[args[1].parse::<usize>().unwrap()];
    for r in &args[2..] {
        let r: u64 = r.parse().unwrap();
        let s = monte_carlo::run_scenario(&point.scenario.scenario, r);
        let mut w = point.world.clone();
        if let Some(d) = &s.sweep.zones {
            let path = slipwatch::plan::plan(&s, &w)
                .map(|p| p.path)
                .unwrap_or_default();
            let z = zones::draw(&s, &w, d, &path, s.seed).expect("sweep zones");
            for z in &z {
                println!("  zone {:?} μ {:.3}", z.geometry, z.friction);
            }
            w = zones::with_zones(&w, &z);
        }
        let data = simulate(&s, &w, &LoopOptions::default()).expect("run");
        println!("run {r}:\n{}", data.summary.text());
        let diagnosis = data
            .summary
            .detection
            .as_ref()
            .and_then(|d| d.diagnosis.as_ref());
        if let Some(d) = diagnosis {
            let mut post: Vec<_> = d.posterior.iter().collect();
            post.sort_by(|a, b| b.1.total_cmp(a.1));
            let top: Vec<String> = post
                .iter()
                .take(4)
                .map(|(k, p)| format!("{k} {p:.3}"))
                .collect();
            println!("  posterior {}", top.join(", "));
        }
        if std::env::var_os("REPLAY_TRACK").is_some() {
            for (k, r) in data.replanned.iter().enumerate() {
                println!("  route {k}: {:?}", r);
            }
            println!("  learned {:?}", data.learned);
            let first = data.rows.iter().position(|row| row.in_contact);
            if let Some(f) = first {
                for row in &data.rows[f.saturating_sub(40)..(f + 5).min(data.rows.len())] {
                    println!(
                        "    {} true ({:.3}, {:.3}, {:.3}) cmd ({:.2}, {:.2}) slick {} contact {}",
                        row.step,
                        row.true_pose[0],
                        row.true_pose[1],
                        row.true_pose[2],
                        row.cmd[0],
                        row.cmd[1],
                        row.on_slippery_floor as u8,
                        row.in_contact as u8
                    );
                }
            }
        }
        let gap = data
            .rows
            .iter()
            .map(|row| w.clearance(row.true_pose[0], row.true_pose[1], 1.0) - s.robot.radius)
            .fold(f64::INFINITY, f64::min);
        println!("  closest to a wall: {gap:.3} m between chassis and wall");
        for row in data.rows.iter().filter(|row| row.in_contact) {
            println!(
                "  wall contact at step {} ({:.1} s), true ({:.2}, {:.2}), estimate ({:.2}, {:.2}), \
                 {:.3} m from the nearest wall",
                row.step,
                row.t,
                row.true_pose[0],
                row.true_pose[1],
                row.est[0],
                row.est[1],
                w.clearance(row.true_pose[0], row.true_pose[1], 1.0)
            );
        }
    }
}

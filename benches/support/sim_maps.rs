//! The sim bench's maps and bare-rapier baseline, shared by `benches/sim.rs` and
//! `examples/sim_profile.rs` (included with `#[path]`): the Nav2 maps come from
//! ../shared/maps/nav2 (or `$SLIPWATCH_SHARED`).

use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::World;
use std::path::{Path, PathBuf};

/// The sim bench's scenario on map `name` (`default` or a Nav2 map name), the robot started at
/// the free cell with most clearance near the centre; `None` when the map is absent.
pub fn load(name: &str) -> Option<(LoadedScenario, World)> {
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

/// The bench's baseline: one ball among the same walls, stepped once.
pub fn bare_world(ls: &LoadedScenario, w: &World) -> rapier2d::prelude::PhysicsWorld {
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

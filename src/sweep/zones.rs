//! Random slip zones for sweeps (`[sweep] zones`: each run draws its own, unknown to the planner).
//!
//! Each run draws its own circular zones from its own stream: how many, their
//! radius and μ, and where — centred on the route the robot will plan (when
//! `on_route`) or anywhere free on the map. They go on the floor only: the
//! planner does not know them, so a sweep measures the whole loop (detection,
//! diagnosis, replanning, goal reached). No zone covers the start or the goal.
//! [`route_around`] tells whether a route around the drawn zones exists at all,
//! so goal-reached rates can be given over the runs where reaching it was possible.
//! A zone that cannot be placed (too large for the map, or no free cell far enough
//! from the start and goal) is an error of the run, never left out silently.

use crate::plan;
use crate::rng;
use crate::scenario::{Scenario, ZoneDraw};
use crate::world::{FrictionField, World, Zone};
use rand::RngExt;

/// Draws tried per zone before the run fails (start and goal too close everywhere).
const TRIES: usize = 64;
/// Clearance between a zone and the start or goal footprint, m.
const END_CLEARANCE: f64 = 0.2;

/// The zones of the run with seed `seed`, along `path` (the planned route).
pub fn draw(
    s: &Scenario,
    world: &World,
    d: &ZoneDraw,
    path: &[[f64; 2]],
    seed: u64,
) -> Result<Vec<Zone>, String> {
    let mut r = rng::stream(seed, "sweep-zones");
    let count = r.random_range(d.count[0]..=d.count[1].max(d.count[0]));
    let start = [s.task.start[0], s.task.start[1]];
    let ends = [start, s.task.goal];
    let length = plan::path_length(path);
    let b = world.grid.bounds();
    let mut zones = Vec::with_capacity(count);
    for k in 0..count {
        let radius = d.radius[0] + (d.radius[1] - d.radius[0]) * r.random::<f64>();
        let friction = d.friction[0] + (d.friction[1] - d.friction[0]) * r.random::<f64>();
        let keep_off = radius + s.robot.radius + END_CLEARANCE;
        let center = (0..TRIES).find_map(|_| {
            let c = if d.on_route && length > 0.0 {
                point_along(path, length * r.random::<f64>())
            } else {
                [
                    b[0] + (b[2] - b[0]) * r.random::<f64>(),
                    b[1] + (b[3] - b[1]) * r.random::<f64>(),
                ]
            };
            let free = world
                .grid
                .world_to_cell(c[0], c[1])
                .is_some_and(|(i, j)| world.grid.cell(i, j) == crate::world::Cell::Free);
            let off_ends = ends
                .iter()
                .all(|e| (e[0] - c[0]).hypot(e[1] - c[1]) > keep_off);
            (free && off_ends).then_some(c)
        });
        let Some(center) = center else {
            return Err(format!(
                "sweep.zones: zone {} of {count} (radius {radius:.2} m) could not be placed in {TRIES} \
                 draws on a free cell {keep_off:.2} m from the start and the goal; lower sweep.zones.radius",
                k + 1
            ));
        };
        zones.push(Zone::circle(
            format!("sweep zone {k}"),
            center,
            radius,
            friction,
        ));
    }
    Ok(zones)
}

/// `world` with `zones` added to its floor.
pub fn with_zones(world: &World, zones: &[Zone]) -> World {
    let mut w = world.clone();
    let mut all = w.friction.zones.clone();
    all.extend_from_slice(zones);
    w.friction = FrictionField::new(w.friction.nominal, all, w.grid.bounds());
    w
}

/// Whether a route from start to goal exists that keeps the footprint out of `zones`.
pub fn route_around(s: &Scenario, world: &World, zones: &[Zone]) -> bool {
    let mut w = world.clone();
    w.avoid.extend_from_slice(zones);
    plan::plan(s, &w).is_ok()
}

/// The point at arc length `at` along `path`.
fn point_along(path: &[[f64; 2]], mut at: f64) -> [f64; 2] {
    for w in path.windows(2) {
        let l = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
        if at <= l && l > 0.0 {
            let t = at / l;
            return [
                w[0][0] + (w[1][0] - w[0][0]) * t,
                w[0][1] + (w[1][1] - w[0][1]) * t,
            ];
        }
        at -= l;
    }
    path.last().copied().unwrap_or([0.0, 0.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_along_a_polyline() {
        let p = [[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]];
        assert_eq!(point_along(&p, 1.0), [1.0, 0.0]);
        assert_eq!(point_along(&p, 3.0), [2.0, 1.0]);
        assert_eq!(point_along(&p, 99.0), [2.0, 3.0]);
    }
}

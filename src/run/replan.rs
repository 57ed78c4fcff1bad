//! Replanning around learned slip zones, from where the robot stands.
//!
//! The supervisor hands over the robot's own pose (its camera's) and the keep-out
//! circles its slip map gives (one per risky cell, [`super::slipmap::SlipMap::keep_out`])
//! in nested tiers, strictest first: near-risky, risky, slippery. The route goes
//! around the first tier that leaves a way; it always keeps out of the last, the
//! cells learned slippery. If the robot stands inside a risky cell, the route first leaves them
//! ([`Route::exit`], driven slowly) by the quickest collision-free straight way
//! out (length plus the in-place turn to face it; straight back towards where the
//! floor last gripped is one of the ways tried);
//! the rest of the route is planned by the PRM on the map with every learned zone
//! as an obstacle, re-querying the roadmap built at the start (the nodes and edges
//! the zones cover are dropped; see [`plan::Planner::replan`]).

use super::supervisor::{Circle, Route, RoutePlanner};
use crate::model::Pose;
use crate::plan::{self, collision::Collider};
use crate::scenario::Scenario;
use crate::world::{World, Zone};

/// How far past a zone's edge the way out ends, m.
const EXIT_MARGIN: f64 = 0.05;
/// Directions tried for the way out, both sides of straight out from the centre.
const EXIT_DIRECTIONS: usize = 36;
/// What turning in place costs against driving, m per rad (turns on a slick floor
/// are slow and slip).
const TURN_COST: f64 = 0.5;

/// Replans with the scenario's own roadmap around the learned zones.
pub struct WorldPlanner<'a> {
    pub scenario: &'a Scenario,
    pub world: &'a World,
    pub planner: plan::Planner,
}

impl RoutePlanner for WorldPlanner<'_> {
    fn replan(
        &mut self,
        from: Pose,
        tiers: &[Vec<Circle>],
        back: Option<[f64; 2]>,
    ) -> Result<Route, String> {
        // The slow way out leaves the risky cells (the next-to-last tier): stopping at
        // the edge of what was learned slippery leaves the robot on the same ice.
        let avoid: &[Circle] = tiers
            .len()
            .checked_sub(2)
            .or(tiers.len().checked_sub(1))
            .map_or(&[], |k| tiers[k].as_slice());
        let footprint = self.scenario.robot.radius + self.scenario.planner.clearance;
        let walls = Collider::new(self.world, footprint);
        // The planner keeps the footprint out of a zone: so must the way out.
        let grown: Vec<Circle> = avoid
            .iter()
            .map(|c| Circle {
                center: c.center,
                radius: c.radius + footprint,
            })
            .collect();
        let Ok(exit) = way_out(&walls, from, &grown, back) else {
            // Hemmed in by walls with the full clearance: the planner's own way out
            // (the bare robot disc, further afield) leads the route instead.
            let plan = self.plan_from([from.x, from.y], tiers)?;
            return Ok(Route {
                exit: None,
                path: plan.path,
            });
        };
        let start = exit.as_ref().map_or([from.x, from.y], |e| e[e.len() - 1]);
        let plan = self.plan_from(start, tiers)?;
        Ok(Route {
            exit,
            path: plan.path,
        })
    }
}

impl WorldPlanner<'_> {
    /// The first route of a run that starts from a saved slip map: from `task.start`
    /// around what the map finds risky (as a replan would), or `None` when the map
    /// keeps nothing out or no route goes round (the plain plan is driven then).
    pub fn first_route(&self, map: &super::slipmap::SlipMap) -> Option<Vec<[f64; 2]>> {
        use super::slipmap::{HARD_RISK, SOFT_RISK};
        let s = self.scenario;
        let footprint = s.robot.radius + s.planner.clearance;
        let spare = |v: Vec<Circle>| -> Vec<Circle> {
            v.into_iter()
                .filter(|z| !z.hits_point(s.task.goal, footprint))
                .collect()
        };
        let hard = spare(map.keep_out(HARD_RISK));
        if hard.is_empty() {
            return None;
        }
        let soft = spare(map.keep_out(SOFT_RISK));
        let start = [s.task.start[0], s.task.start[1]];
        let tiers = [soft, hard, spare(map.slippery_keep_out())];
        self.plan_from(start, &tiers).ok().map(|p| p.path)
    }

    /// The roadmap's route from `start` around the first of `tiers` (nested keep-out
    /// sets, strictest first) that leaves a way: a lexicographic cost, the riskier
    /// cells given up last.
    fn plan_from(&self, start: [f64; 2], tiers: &[Vec<Circle>]) -> Result<plan::Plan, String> {
        let mut last = Err("no keep-out tiers".to_string());
        for (k, t) in tiers.iter().enumerate() {
            if k > 0 && t.len() == tiers[k - 1].len() {
                continue;
            }
            last = self.planner.replan(start, t).map_err(|e| e.to_string());
            if last.is_ok() {
                break;
            }
        }
        last
    }
}

/// The straight way out of the zones the robot at `pose` stands in (`None` when it
/// stands in none): the collision-free segment to a point outside every zone that
/// costs least, its length plus [`TURN_COST`] per radian of turn to face it.
/// Directions: a fan around straight out from the centre, and towards `back`.
fn way_out(
    walls: &Collider,
    pose: Pose,
    zones: &[Circle],
    back: Option<[f64; 2]>,
) -> Result<Option<Vec<[f64; 2]>>, String> {
    let from = [pose.x, pose.y];
    let inside = |p: [f64; 2]| {
        zones
            .iter()
            .any(|c| (p[0] - c.center[0]).hypot(p[1] - c.center[1]) < c.radius)
    };
    if !inside(from) {
        return Ok(None);
    }
    // Straight out from the centre of the zone it is deepest in, first.
    let deepest = zones
        .iter()
        .max_by(|a, b| {
            let depth =
                |c: &Circle| c.radius - (from[0] - c.center[0]).hypot(from[1] - c.center[1]);
            depth(a).total_cmp(&depth(b))
        })
        .ok_or("no zones")?;
    let out = (from[1] - deepest.center[1]).atan2(from[0] - deepest.center[0]);
    let reach: f64 = zones.iter().map(|c| 2.0 * c.radius).sum::<f64>() + EXIT_MARGIN;
    let clear = |p: [f64; 2]| walls.point_free(p) && walls.segment_free(from, p);
    let fan = (0..EXIT_DIRECTIONS).map(|i| {
        // 0, +1, −1, +2, −2, … steps of 360°/EXIT_DIRECTIONS.
        let k = (i as f64 / 2.0).ceil() * if i % 2 == 1 { 1.0 } else { -1.0 };
        out + k * std::f64::consts::TAU / EXIT_DIRECTIONS as f64
    });
    let toward_back = back.map(|b| (b[1] - from[1]).atan2(b[0] - from[0]));
    let mut best: Option<(f64, [f64; 2])> = None;
    for a in toward_back.into_iter().chain(fan) {
        let dir = [a.cos(), a.sin()];
        let Some(d) = exit_distance(from, dir, zones, reach) else {
            continue;
        };
        let cost = d + TURN_COST * crate::model::wrap_angle(a - pose.theta).abs();
        if best.is_some_and(|(c, _)| c <= cost) {
            continue;
        }
        let p = [from[0] + dir[0] * d, from[1] + dir[1] * d];
        if clear(p) {
            best = Some((cost, p));
        }
    }
    best.map(|(_, p)| Some(vec![from, p]))
        .ok_or_else(|| "no collision-free straight way out of the learned zone".to_string())
}

/// Distance along `dir` from `from` to the first point (with margin) outside every zone.
fn exit_distance(from: [f64; 2], dir: [f64; 2], zones: &[Circle], reach: f64) -> Option<f64> {
    // Leaving one circle can enter another: step from exit to exit.
    let mut d = 0.0;
    for _ in 0..=zones.len() {
        let p = [from[0] + dir[0] * d, from[1] + dir[1] * d];
        let Some(c) = zones.iter().find(|c| {
            (p[0] - c.center[0]).hypot(p[1] - c.center[1]) < c.radius + EXIT_MARGIN / 2.0
        }) else {
            return Some(d);
        };
        // Far intersection of the ray p + t·dir with circle c.
        let (ox, oy) = (p[0] - c.center[0], p[1] - c.center[1]);
        let b = ox * dir[0] + oy * dir[1];
        let r = c.radius + EXIT_MARGIN;
        let disc = b * b - (ox * ox + oy * oy - r * r);
        d += -b + disc.max(0.0).sqrt();
        if d > reach {
            return None;
        }
    }
    None
}

/// A learned circle as a planner keep-out zone.
pub(crate) fn keep_out(k: usize, c: &Circle) -> Zone {
    Zone::circle(format!("learned {k}"), c.center, c.radius, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_room() -> Collider {
        Collider::from_rects(&[], [0.0, 0.0, 10.0, 10.0], 0.2)
    }

    #[test]
    fn leaves_a_zone_straight_out_from_its_centre() {
        let c = Circle {
            center: [5.0, 5.0],
            radius: 1.0,
        };
        let e = way_out(&open_room(), Pose::new(5.5, 5.0, 0.0), &[c], None)
            .unwrap()
            .unwrap();
        let p = e[1];
        assert!(
            (p[1] - 5.0).abs() < 1e-9 && p[0] > 6.0 && p[0] < 6.1,
            "{p:?}"
        );
        let still = Pose::new(8.0, 8.0, 0.0);
        assert!(way_out(&open_room(), still, &[c], None).unwrap().is_none());
        // Facing back the way it came (west), it leaves that way: no turn needed.
        let west = Pose::new(5.2, 5.0, std::f64::consts::PI);
        let e = way_out(&open_room(), west, &[c], Some([2.0, 5.0]))
            .unwrap()
            .unwrap();
        assert!(e[1][0] < 4.0 && (e[1][1] - 5.0).abs() < 1e-9, "{e:?}");
    }

    #[test]
    fn a_wall_turns_the_way_out_aside_and_overlapping_zones_are_all_left() {
        // Wall just right of the zone: straight out is blocked.
        let walls = Collider::from_rects(&[[6.1, 0.0, 7.0, 10.0]], [0.0, 0.0, 10.0, 10.0], 0.2);
        let zones = [
            Circle {
                center: [5.0, 5.0],
                radius: 1.0,
            },
            Circle {
                center: [5.0, 6.5],
                radius: 1.0,
            },
        ];
        let e = way_out(&walls, Pose::new(5.8, 5.0, 0.0), &zones, None)
            .unwrap()
            .unwrap();
        let p = e[1];
        for z in &zones {
            assert!((p[0] - z.center[0]).hypot(p[1] - z.center[1]) >= z.radius);
        }
        assert!(walls.segment_free(e[0], p));
    }
}

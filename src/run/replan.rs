//! Replanning around learned slip zones, from where the robot stands.
//!
//! The supervisor hands over the robot's own pose (its camera's) and the keep-out
//! circles its slip map gives (one per risky cell, [`super::slipmap::SlipMap::keep_out`])
//! in nested tiers, strictest first: near-risky, risky, slippery. The route goes
//! around the first tier that leaves a way; it always keeps out of the last, the
//! cells learned slippery. If the robot stands inside a risky cell, the route first leaves them
//! ([`Route::exit`], driven slowly) by the planner's straight way out
//! ([`plan::Planner::way_out_of`], the one the planner's own replan uses), ranked by
//! its length plus the in-place turn to face it; straight back towards where the floor
//! last gripped is one of the ways tried;
//! the rest of the route is planned by the PRM on the map with every learned zone
//! as an obstacle, re-querying the roadmap built at the start (the nodes and edges
//! the zones cover are dropped; see [`plan::Planner::replan`]).

use super::supervisor::{Circle, Route, RoutePlanner};
use crate::model::Pose;
use crate::plan;
use crate::scenario::Scenario;
use crate::world::{World, Zone};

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
        // The slow way out leaves the risky cells (the second tier, risk ≥ HARD_RISK):
        // stopping at the edge of what was learned slippery leaves the robot on the same
        // ice.
        let avoid: &[Circle] = tiers.get(1).or(tiers.last()).map_or(&[], |t| t.as_slice());
        let prefs = plan::ExitPrefs {
            heading: Some(from.theta),
            turn_cost: TURN_COST,
            toward: back,
        };
        let Ok(exit) = self.planner.way_out_of([from.x, from.y], avoid, prefs) else {
            // Hemmed in by walls with the full clearance: the planner's own way out
            // (the bare robot disc, further afield) leads the route instead.
            let plan = self.plan_from([from.x, from.y], tiers)?;
            return Ok(Route {
                exit: None,
                path: plan.path,
            });
        };
        let exit = exit.map(|p| vec![[from.x, from.y], p]);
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
        use super::slipmap::HARD_RISK;
        let s = self.scenario;
        let footprint = s.robot.radius + s.planner.clearance;
        let spare = |v: Vec<Circle>| -> Vec<Circle> {
            v.into_iter()
                .filter(|z| !z.hits_point(s.task.goal, footprint))
                .collect()
        };
        if map.keep_out(HARD_RISK).is_empty() {
            return None;
        }
        let start = [s.task.start[0], s.task.start[1]];
        let tiers: Vec<Vec<Circle>> = map.tiers().into_iter().map(spare).collect();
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

/// A learned circle as a planner keep-out zone.
pub(crate) fn keep_out(k: usize, c: &Circle) -> Zone {
    Zone::circle(format!("learned {k}"), c.center, c.radius, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;

    #[test]
    fn the_way_out_leaves_every_zone_for_the_footprint_facing_the_way_the_robot_faces() {
        let ls = LoadedScenario::embedded_default();
        let s = &ls.scenario;
        let world = World::build(&ls).unwrap();
        let planner = plan::Planner::new(s, &world).unwrap();
        let from = [s.task.start[0], s.task.start[1]];
        let zone = Circle {
            center: from,
            radius: 0.3,
        };
        let footprint = s.robot.radius + s.planner.clearance;
        assert_eq!(
            planner.way_out_of(
                [from[0] + 3.0, from[1]],
                &[zone],
                plan::ExitPrefs::default()
            ),
            Ok(None)
        );
        for heading in [s.task.start[2], s.task.start[2] + std::f64::consts::PI] {
            let prefs = plan::ExitPrefs {
                heading: Some(heading),
                turn_cost: TURN_COST,
                toward: None,
            };
            let exit = planner.way_out_of(from, &[zone], prefs).unwrap().unwrap();
            let d = (exit[0] - from[0]).hypot(exit[1] - from[1]);
            assert!(d >= zone.radius + footprint - 1e-9, "{exit:?}");
            let dir = (exit[1] - from[1]).atan2(exit[0] - from[0]);
            assert!(
                crate::model::wrap_angle(dir - heading).abs() < 0.2,
                "heading {heading}: exit {exit:?}"
            );
        }
    }
}

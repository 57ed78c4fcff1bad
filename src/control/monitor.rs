//! Collision monitor: a safety check of every wheel command before it is sent.
//!
//! Why: the route keeps `planner.clearance` (5 cm by default) between the chassis
//! and every wall, but the robot does not drive the route exactly. Right after a
//! replan, at a pivot, or on a route that starts a little off the robot's pose, the
//! tracking law's transient can carry the chassis towards a wall (the issue: 9 mm
//! from a wall on a route planned with 5 cm, after a replan, on the Nav2 TurtleBot3
//! sandbox). A real robot runs a collision monitor for this (Nav2's
//! `collision_monitor`: a footprint projected along the commanded velocity over a
//! time horizon, the speed scaled down when the projection hits). This one does the
//! same on the robot's own estimate and the map it plans on (never the true pose):
//! the chassis disc grown by [`KEEP`] is projected along the commanded arc
//! `(v, ω)` (Eq. 1) over the distance it takes to stop — one control period at
//! `v`, then braking at `task.max_accel`, |v|·dt + v²/(2a); if any projected pose comes closer to a wall than the robot
//! stands now (or than [`KEEP`]), the forward speed is halved until it does not,
//! down to zero. The yaw rate is kept: turning in place does not move a disc, so
//! the tracking law can always turn the robot back towards its route, and the
//! forward motion resumes once it heads away from the wall.
//!
//! A command that drives *away* from a wall the robot is already too close to
//! (after a slide) passes: what is checked is that no projected pose is closer
//! than the current one, by levels of [`LEVELS`] steps of [`KEEP`].

use crate::model::{DiffDrive, Pose};
use crate::plan::collision::Collider;
use crate::scenario::Scenario;

/// Gap to a wall the monitor keeps beyond the chassis, m (of the route's 5 cm
/// clearance: the rest is the tracking bound).
pub const KEEP: f64 = 0.025;
/// Intrusion levels the clearance short of [`KEEP`] is judged by.
pub const LEVELS: usize = 5;
/// Arc-length step of the projection, m.
const STEP: f64 = 0.02;
/// Halvings of the forward speed tried before it is set to zero.
const HALVINGS: usize = 4;

/// The collision monitor of one robot on one map.
#[derive(Clone)]
pub struct Monitor {
    /// One checker per level: the chassis grown by `KEEP·(LEVELS − k)/LEVELS`.
    levels: Vec<Collider>,
    /// The chassis grown by `KEEP` and the longest stopping distance: a pose free here
    /// needs no projection.
    wide: Collider,
    dd: DiffDrive,
    dt: f64,
    brake: f64,
}

impl std::fmt::Debug for Monitor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Monitor")
            .field("levels", &self.levels.len())
            .field("dt", &self.dt)
            .field("brake", &self.brake)
            .finish_non_exhaustive()
    }
}

impl Monitor {
    /// The monitor for the robot of `s` on the map of `walls` (any footprint radius:
    /// only its obstacles are used).
    pub fn new(walls: &Collider, s: &Scenario) -> Monitor {
        let r = s.robot.radius;
        let levels = (0..=LEVELS)
            .map(|k| walls.with_radius(r + KEEP * (LEVELS - k) as f64 / LEVELS as f64))
            .collect();
        let brake = s.task.max_accel.max(1e-3);
        let v_max = s.robot.max_wheel_speed * s.robot.wheel_radius;
        let reach = v_max * s.dt + v_max * v_max / (2.0 * brake);
        Monitor {
            levels,
            wide: walls.with_radius(r + KEEP + reach),
            dd: DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle),
            dt: s.dt,
            brake,
        }
    }

    /// The strictest level (0 = the full [`KEEP`]) at which the chassis at `p` is free;
    /// `levels.len()` when it touches even the bare disc.
    fn level(&self, p: [f64; 2]) -> usize {
        self.levels
            .iter()
            .position(|c| c.point_free(p))
            .unwrap_or(self.levels.len())
    }

    /// Whether driving `(v, ω)` from `pose` keeps every projected pose at `level` or better.
    fn clear(&self, pose: Pose, v: f64, omega: f64, level: usize) -> bool {
        let horizon = self.dt + v.abs() / (2.0 * self.brake);
        let reach = v.abs() * horizon;
        let n = (reach / STEP).ceil().max(1.0) as usize;
        (1..=n).all(|i| {
            let t = horizon * i as f64 / n as f64;
            let p = self.dd.propagate(pose, self.dd.wheel_speeds(v, omega), t);
            level >= self.levels.len() || self.levels[level].point_free([p.x, p.y])
        })
    }

    /// Wheel commands `u` (rad/s) at `estimate`, their forward speed scaled down so
    /// the chassis gets no closer to a wall than [`KEEP`] or than it stands now.
    pub fn check(&self, estimate: Pose, u: [f64; 2]) -> [f64; 2] {
        let (v, omega) = self.dd.twist(u);
        if v.abs() < 1e-9 || self.wide.point_free([estimate.x, estimate.y]) {
            return u;
        }
        let level = self.level([estimate.x, estimate.y]);
        let mut k = 1.0;
        for _ in 0..=HALVINGS {
            if self.clear(estimate, k * v, omega, level) {
                return if k == 1.0 {
                    u
                } else {
                    self.dd.wheel_speeds(k * v, omega)
                };
            }
            k *= 0.5;
        }
        self.dd.wheel_speeds(0.0, omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;

    fn setup() -> (Monitor, DiffDrive) {
        let s = LoadedScenario::embedded_default().scenario;
        // A wall along x = 2 (from x = 2 to 3), open room otherwise.
        let walls = Collider::from_rects(&[[2.0, 0.0, 3.0, 10.0]], [0.0, 0.0, 10.0, 10.0], 0.2);
        let dd = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
        (Monitor::new(&walls, &s), dd)
    }

    #[test]
    fn slows_down_and_stops_short_of_a_wall_but_lets_the_robot_turn_and_back_off() {
        let (m, dd) = setup();
        let fast = dd.wheel_speeds(0.5, 0.0);
        // Far from the wall: untouched.
        assert_eq!(m.check(Pose::new(0.5, 5.0, 0.0), fast), fast);
        // Heading straight at it, 5 cm to spare beyond the chassis: stopped or slowed
        // so that no projected pose gets within KEEP.
        let r = LoadedScenario::embedded_default().scenario.robot.radius;
        let p = Pose::new(2.0 - r - 0.05, 5.0, 0.0);
        let (v, _) = dd.twist(m.check(p, fast));
        assert!(v < 0.5, "not slowed: {v}");
        // Driven by the monitored command, the robot never comes within KEEP.
        let mut q = Pose::new(1.0, 5.0, 0.0);
        for _ in 0..100 {
            q = dd.propagate(q, m.check(q, fast), 0.1);
        }
        assert!(
            2.0 - q.x - r >= KEEP - 1e-3,
            "{} m from the wall",
            2.0 - q.x - r
        );
        assert!(2.0 - q.x - r < 0.05, "stopped too early: {}", 2.0 - q.x - r);
        // Turning in place and driving away pass untouched.
        let turn = dd.wheel_speeds(0.0, 1.0);
        assert_eq!(m.check(q, turn), turn);
        let away = dd.wheel_speeds(-0.3, 0.0);
        assert_eq!(m.check(q, away), away);
        // Too close already (after a slide): away passes, closer does not.
        let near = Pose::new(2.0 - r - 0.01, 5.0, std::f64::consts::PI);
        assert_eq!(m.check(near, fast), fast);
        let (v, _) = dd.twist(m.check(Pose::new(near.x, near.y, 0.0), fast));
        assert_eq!(v, 0.0);
    }
}

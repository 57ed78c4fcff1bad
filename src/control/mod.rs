//! Trajectory tracking: wheel-speed commands from the state estimate.
//!
//! [`Controller::update`] runs once per control period on the particle
//! filter's pose estimate (never the true pose) and returns wheel-speed
//! commands `[left, right]` in rad/s for the physics PI loops. The law is
//! Kanayama et al.'s (1990) tracking controller for the unicycle of Eq. 1:
//! with the reference (x_r, y_r, θ_r, v_r, ω_r) and the error in the robot
//! frame
//!
//! ```text
//! [e_x, e_y] = R(−θ)·[x_r − x, y_r − y],   e_θ = wrap(θ_r − θ)
//! v = v_r·cos e_θ + k_x·e_x
//! ω = ω_r + v_r·k_y·e_y + (v_r·k_θ + k_θ0)·sin e_θ
//! ```
//!
//! (`k_θ0` keeps the heading loop closed during in-place turns, where v_r = 0),
//! mapped to wheel speeds by the inverse of Eq. 1, φ̇_{L,R} = (v ∓ ωL)/R, and
//! scaled down together (same curvature) to `robot.max_wheel_speed`.
//!
//! Robustness: the gains are modest so the 1–3 cm noise of a filter estimate
//! gives centimetre-per-second command noise; and the reference clock slows
//! down, then pauses, when the position error grows (a robot that slipped
//! is not asked to sprint after a runaway reference). At a vertex where the
//! reference turns in place the clock also waits until the robot stands at the
//! pivot (along-track error within [`PIVOT_TOL`]): with v_r = 0 the law above
//! still drives k_x·e_x along the *robot's* heading while it turns, so a robot
//! that arrives behind its reference would round the corner on the inside and
//! leave the path's clearance at the wall there. After the reference
//! ends, a go-to-point law closes the remaining distance. The goal counts as
//! reached when the estimate is within `task.goal_tolerance` of the goal on
//! the final segment; the controller then latches and commands `[0, 0]`.

pub mod monitor;

pub use monitor::Monitor;

use crate::model::{DiffDrive, Pose, wrap_angle};
use crate::plan::Trajectory;
use crate::scenario::Scenario;

/// Tracking gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// 1/s, along-track.
    pub kx: f64,
    /// 1/m², lateral (multiplied by v_r).
    pub ky: f64,
    /// heading, multiplied by v_r, 1/m.
    pub ktheta: f64,
    /// heading, speed-independent, 1/s.
    pub ktheta0: f64,
}

impl Default for Gains {
    fn default() -> Self {
        // Lateral loop at v_r = 0.5 m/s: ω_n = v_r·√k_y ≈ 1.2 rad/s, ζ = k_θ/(2√k_y) ≈ 0.8.
        Gains {
            kx: 1.5,
            ky: 6.0,
            ktheta: 4.0,
            ktheta0: 2.0,
        }
    }
}

/// Position error below which the reference clock runs at full rate, m.
pub const WARP_FULL: f64 = 0.15;
/// Position error at which the reference clock stops, m.
pub const WARP_STOP: f64 = 0.5;

/// Along-track distance from a pivot within which an in-place turn may begin, m.
pub const PIVOT_TOL: f64 = 0.01;
/// Longest wait for the robot at one pivot, s (then the turn begins anyway).
pub const PIVOT_WAIT_MAX: f64 = 4.0;

/// Kanayama tracking controller with a time-warped reference.
#[derive(Debug, Clone)]
pub struct Controller {
    traj: Trajectory,
    dd: DiffDrive,
    max_wheel: f64,
    tolerance: f64,
    pub gains: Gains,
    /// Reference time (≤ wall time when the robot lags).
    tau: f64,
    last_t: Option<f64>,
    reached: bool,
    last_error: [f64; 3],
    /// Time waited so far at the current pivot, s.
    pivot_wait: f64,
    /// The pivot (its turn's start time) the reference last went on from.
    released: Option<f64>,
}

impl Controller {
    pub fn new(s: &Scenario, traj: Trajectory) -> Controller {
        Controller {
            traj,
            dd: DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle),
            max_wheel: s.robot.max_wheel_speed,
            tolerance: s.task.goal_tolerance,
            gains: Gains::default(),
            tau: 0.0,
            last_t: None,
            reached: false,
            last_error: [0.0; 3],
            pivot_wait: 0.0,
            released: None,
        }
    }

    /// Wheel-speed commands `[left, right]` (rad/s) at time `t` for pose estimate `estimate`.
    pub fn update(&mut self, t: f64, estimate: Pose) -> [f64; 2] {
        if self.reached {
            return [0.0, 0.0];
        }
        let dt = self.last_t.map_or(0.0, |l| (t - l).max(0.0));
        self.last_t = Some(t);
        let goal = self.traj.goal();
        let to_goal = (goal[0] - estimate.x).hypot(goal[1] - estimate.y);
        if to_goal <= self.tolerance && self.tau >= self.traj.final_approach_start() {
            self.reached = true;
            return [0.0, 0.0];
        }
        // Advance the reference clock, slowed by the current error.
        let r0 = self.traj.reference(self.tau);
        let e_pos = (r0.pose.x - estimate.x).hypot(r0.pose.y - estimate.y);
        let rate = ((WARP_STOP - e_pos) / (WARP_STOP - WARP_FULL)).clamp(0.0, 1.0);
        let mut tau = (self.tau + dt * rate).min(self.traj.duration());
        let pivot = self.traj.turn_start_between(self.tau, tau);
        if let Some(t0) = pivot.filter(|&t0| self.released != Some(t0)) {
            let p = self.traj.reference(t0).pose;
            let (sn, cs) = p.theta.sin_cos();
            let along = cs * (p.x - estimate.x) + sn * (p.y - estimate.y);
            if along.abs() > PIVOT_TOL && self.pivot_wait < PIVOT_WAIT_MAX {
                tau = t0;
                self.pivot_wait += dt;
            } else {
                self.released = Some(t0);
                self.pivot_wait = 0.0;
            }
        }
        self.tau = tau;
        let r = self.traj.reference(self.tau);

        let (v, omega) = if self.tau >= self.traj.duration() && to_goal > 0.5 * self.tolerance {
            // Reference finished but not at the goal: drive to the point.
            let bearing = (goal[1] - estimate.y).atan2(goal[0] - estimate.x);
            let alpha = wrap_angle(bearing - estimate.theta);
            let v = (self.gains.kx * to_goal).min(self.traj.v_max) * alpha.cos().max(0.0);
            (v, 2.0 * self.gains.ktheta0 * alpha)
        } else {
            let (s, c) = estimate.theta.sin_cos();
            let (dx, dy) = (r.pose.x - estimate.x, r.pose.y - estimate.y);
            let ex = c * dx + s * dy;
            let ey = -s * dx + c * dy;
            let eth = wrap_angle(r.pose.theta - estimate.theta);
            self.last_error = [ex, ey, eth];
            let g = self.gains;
            let v = r.v * eth.cos() + g.kx * ex;
            let omega = r.omega + r.v * g.ky * ey + (r.v * g.ktheta + g.ktheta0) * eth.sin();
            (v, omega)
        };
        let w = self.dd.wheel_speeds(v, omega);
        let m = w[0].abs().max(w[1].abs());
        if m > self.max_wheel {
            let k = self.max_wheel / m;
            [w[0] * k, w[1] * k]
        } else {
            w
        }
    }

    /// Whether the goal was reached (commands are `[0, 0]` from then on).
    pub fn goal_reached(&self) -> bool {
        self.reached
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.traj
    }

    /// Current reference time (lags wall time when the robot fell behind).
    pub fn reference_time(&self) -> f64 {
        self.tau
    }

    /// Last tracking error `[e_x, e_y, e_θ]` in the robot frame.
    pub fn last_error(&self) -> [f64; 3] {
        self.last_error
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;

    /// Largest distance from the polyline of a kinematic robot driven by the
    /// controller that starts `behind` m short of the path's start along its heading.
    fn max_offset(path: &[[f64; 2]], heading: f64, behind: f64) -> f64 {
        let mut s = LoadedScenario::embedded_default().scenario;
        s.task.start = [path[0][0], path[0][1], heading];
        let mut c = Controller::new(&s, Trajectory::new(path, &s));
        let dd = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
        let (sn, cs) = heading.sin_cos();
        let mut p = Pose::new(path[0][0] - behind * cs, path[0][1] - behind * sn, heading);
        let dt = 0.1;
        let mut worst: f64 = 0.0;
        for k in 0..400 {
            let w = c.update(k as f64 * dt, p);
            p = dd.propagate(p, w, dt);
            let d = path
                .windows(2)
                .map(|w| {
                    let (a, b) = (w[0], w[1]);
                    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                    let t = (((p.x - a[0]) * dx + (p.y - a[1]) * dy) / (dx * dx + dy * dy))
                        .clamp(0.0, 1.0);
                    (p.x - a[0] - t * dx).hypot(p.y - a[1] - t * dy)
                })
                .fold(f64::INFINITY, f64::min);
            // The stretch before the path's start lies on the extension of the first heading.
            if k > 0 {
                worst = worst.max(d.min(
                    if (p.x - path[0][0]) * cs + (p.y - path[0][1]) * sn < 0.0 {
                        ((p.x - path[0][0]) * sn - (p.y - path[0][1]) * cs).abs()
                    } else {
                        f64::INFINITY
                    },
                ));
            }
        }
        assert!(c.goal_reached(), "goal not reached");
        worst
    }

    #[test]
    fn a_robot_behind_its_pivot_drives_to_it_before_turning() {
        // The hand-over of issue 14's wall contacts: the route starts with a 0.91 rad
        // in-place turn and a short leg past a corner, the robot stands 14 cm short of it.
        let path = [[0.0, 0.0], [0.235, 0.269], [0.5, 1.2]];
        let off = max_offset(&path, -0.06, 0.14);
        assert!(off < 0.012, "cut the corner by {off} m");
        // On the path from the start it tracks to within millimetres.
        assert!(max_offset(&path, -0.06, 0.0) < 0.01);
    }
}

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
//! is not asked to sprint after a runaway reference). After the reference
//! ends, a go-to-point law closes the remaining distance. The goal counts as
//! reached when the estimate is within `task.goal_tolerance` of the goal on
//! the final segment; the controller then latches and commands `[0, 0]`.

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
        self.tau = (self.tau + dt * rate).min(self.traj.duration());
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

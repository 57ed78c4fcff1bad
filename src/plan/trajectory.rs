//! The smoothed path as a timed reference.
//!
//! The path is a polyline; the robot drives each segment straight with a
//! trapezoidal speed profile (acceleration `task.max_accel`, top speed
//! `task.cruise_speed`) and turns in place at every vertex (and at the start,
//! from `task.start[2]` to the first segment's heading) with a trapezoidal
//! yaw-rate profile. In-place turns keep the reference exactly on the
//! collision-checked polyline. Both limits are capped so the wheel speeds of
//! the reference (inverse of Eq. 1: φ̇ = (v ∓ ωL)/R) stay within 80 % of
//! `robot.max_wheel_speed`, leaving the controller room to correct.

use crate::model::{Pose, wrap_angle};
use crate::scenario::Scenario;

/// Reference state at one instant: pose, forward speed, yaw rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefState {
    pub pose: Pose,
    pub v: f64,
    pub omega: f64,
}

/// Yaw-rate cap of in-place turns, rad/s (before the wheel-speed cap).
pub const TURN_RATE: f64 = 1.0;
/// Fraction of `max_wheel_speed` the reference may use.
pub const WHEEL_HEADROOM: f64 = 0.8;

/// A rest-to-rest trapezoidal profile over distance `d`.
#[derive(Debug, Clone, Copy)]
struct Profile {
    d: f64,
    vpeak: f64,
    a: f64,
    t_acc: f64,
    total: f64,
}

impl Profile {
    fn new(d: f64, vmax: f64, a: f64) -> Profile {
        let vpeak = vmax.min((d * a).sqrt());
        let t_acc = vpeak / a;
        let d_acc = 0.5 * vpeak * t_acc;
        let t_cruise = (d - 2.0 * d_acc).max(0.0) / vpeak.max(1e-12);
        Profile {
            d,
            vpeak,
            a,
            t_acc,
            total: 2.0 * t_acc + t_cruise,
        }
    }

    /// (distance covered, speed) at time `t` into the profile.
    fn at(&self, t: f64) -> (f64, f64) {
        let t = t.clamp(0.0, self.total);
        if t < self.t_acc {
            (0.5 * self.a * t * t, self.a * t)
        } else if t > self.total - self.t_acc {
            let r = self.total - t;
            (self.d - 0.5 * self.a * r * r, self.a * r)
        } else {
            (
                0.5 * self.vpeak * self.t_acc + self.vpeak * (t - self.t_acc),
                self.vpeak,
            )
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    Turn {
        at: [f64; 2],
        theta0: f64,
        /// Signed turn angle.
        dtheta: f64,
        prof: Profile,
    },
    Line {
        from: [f64; 2],
        heading: f64,
        prof: Profile,
    },
}

impl Phase {
    fn duration(&self) -> f64 {
        match self {
            Phase::Turn { prof, .. } | Phase::Line { prof, .. } => prof.total,
        }
    }

    fn at(&self, t: f64) -> RefState {
        match *self {
            Phase::Turn {
                at,
                theta0,
                dtheta,
                prof,
            } => {
                let (s, w) = prof.at(t);
                let sg = dtheta.signum();
                RefState {
                    pose: Pose::new(at[0], at[1], wrap_angle(theta0 + sg * s)),
                    v: 0.0,
                    omega: sg * w,
                }
            }
            Phase::Line {
                from,
                heading,
                prof,
            } => {
                let (s, v) = prof.at(t);
                let (sn, cs) = heading.sin_cos();
                RefState {
                    pose: Pose::new(from[0] + s * cs, from[1] + s * sn, heading),
                    v,
                    omega: 0.0,
                }
            }
        }
    }
}

/// A timed reference along a polyline: turn, line, turn, line, …
#[derive(Debug, Clone)]
pub struct Trajectory {
    phases: Vec<Phase>,
    /// Start time of each phase.
    starts: Vec<f64>,
    duration: f64,
    start: Pose,
    goal: [f64; 2],
    path: Vec<[f64; 2]>,
    /// Start time of the last straight segment (the final approach).
    last_line_start: f64,
    /// Speed and yaw-rate limits used.
    pub v_max: f64,
    pub omega_max: f64,
}

impl Trajectory {
    /// Time the polyline `path` (start..goal) for scenario `s`. The start pose is
    /// `(path[0], task.start[2])`. A path of one point is a stationary reference.
    pub fn new(path: &[[f64; 2]], s: &Scenario) -> Trajectory {
        let r = &s.robot;
        let wheel_v = WHEEL_HEADROOM * r.max_wheel_speed * r.wheel_radius;
        let v_max = s.task.cruise_speed.min(wheel_v).max(1e-3);
        let omega_max = TURN_RATE.min(wheel_v / r.half_axle).max(1e-3);
        let a = s.task.max_accel.max(1e-3);
        // Yaw acceleration with the same wheel-rim acceleration as driving.
        let alpha = a / r.half_axle;
        let start_xy = path
            .first()
            .copied()
            .unwrap_or([s.task.start[0], s.task.start[1]]);
        let start = Pose::new(start_xy[0], start_xy[1], s.task.start[2]);
        let mut phases = Vec::new();
        let mut heading = s.task.start[2];
        let mut last_line_start_idx = 0;
        for w in path.windows(2) {
            let (p, q) = (w[0], w[1]);
            let d = (q[0] - p[0]).hypot(q[1] - p[1]);
            if d < 1e-9 {
                continue;
            }
            let h = (q[1] - p[1]).atan2(q[0] - p[0]);
            let dth = wrap_angle(h - heading);
            if dth.abs() > 1e-6 {
                phases.push(Phase::Turn {
                    at: p,
                    theta0: heading,
                    dtheta: dth,
                    prof: Profile::new(dth.abs(), omega_max, alpha),
                });
            }
            last_line_start_idx = phases.len();
            phases.push(Phase::Line {
                from: p,
                heading: h,
                prof: Profile::new(d, v_max, a),
            });
            heading = h;
        }
        let mut starts = Vec::with_capacity(phases.len());
        let mut t = 0.0;
        for ph in &phases {
            starts.push(t);
            t += ph.duration();
        }
        let goal = path
            .last()
            .copied()
            .unwrap_or([s.task.goal[0], s.task.goal[1]]);
        Trajectory {
            last_line_start: starts.get(last_line_start_idx).copied().unwrap_or(0.0),
            phases,
            starts,
            duration: t,
            start,
            goal,
            path: path.to_vec(),
            v_max,
            omega_max,
        }
    }

    /// Total time of the reference, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Reference at time `t` (clamped to `[0, duration]`; at rest outside).
    pub fn reference(&self, t: f64) -> RefState {
        if self.phases.is_empty() {
            return RefState {
                pose: Pose::new(self.goal[0], self.goal[1], self.start.theta),
                v: 0.0,
                omega: 0.0,
            };
        }
        let t = t.clamp(0.0, self.duration);
        let k = self.starts.partition_point(|&s| s <= t).saturating_sub(1);
        let ph = &self.phases[k];
        let mut r = ph.at(t - self.starts[k]);
        if t >= self.duration {
            r.v = 0.0;
            r.omega = 0.0;
        }
        r
    }

    /// Final point of the path.
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// Start pose (path start, `task.start[2]`).
    pub fn start(&self) -> Pose {
        self.start
    }

    /// The polyline being followed.
    pub fn path(&self) -> &[[f64; 2]] {
        &self.path
    }

    /// Time at which the last straight segment starts.
    pub fn final_approach_start(&self) -> f64 {
        self.last_line_start
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;

    #[test]
    fn profile_is_continuous_and_limited() {
        let s = LoadedScenario::embedded_default().scenario;
        let path = [[1.0, 1.0], [5.0, 1.0], [5.0, 4.0], [5.2, 4.1]];
        let tr = Trajectory::new(&path, &s);
        let dt = 0.01;
        let mut prev = tr.reference(0.0);
        assert!((prev.pose.theta - s.task.start[2]).abs() < 1e-12);
        let mut t = dt;
        while t <= tr.duration() + 0.5 {
            let r = tr.reference(t);
            assert!(r.pose.distance(&prev.pose) < s.task.cruise_speed * dt + 1e-9);
            assert!(
                (r.v - prev.v).abs() <= s.task.max_accel * dt + 1e-9,
                "t={t}"
            );
            assert!(r.v <= s.task.cruise_speed + 1e-12);
            let w = crate::model::DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle)
                .wheel_speeds(r.v, r.omega);
            assert!(w[0].abs().max(w[1].abs()) <= s.robot.max_wheel_speed);
            prev = r;
            t += dt;
        }
        let end = tr.reference(tr.duration());
        assert!((end.pose.x - 5.2).abs() < 1e-9 && (end.pose.y - 4.1).abs() < 1e-9);
        assert_eq!((end.v, end.omega), (0.0, 0.0));
    }
}

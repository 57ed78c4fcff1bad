//! The smoothed path as a timed reference.
//!
//! The path is a polyline. At a vertex whose turn angle |Δ| is at most
//! [`SMOOTH_MAX`] the reference does not stop: the corner is rounded by a
//! circular arc tangent to both segments, its size limited so that the arc
//! deviates at most [`MAX_DEVIATION`] from the polyline (deviation
//! ρ·(1 − cos(|Δ|/2)) with ρ = d / tan(|Δ|/2), d the tangent distance) — the
//! reference stays within 5 mm of the collision-checked path. At sharper
//! vertices, and at the start (from `task.start[2]` to the first segment's
//! heading), the robot stops and turns in place. (The planner itself
//! replaces sharp corners by collision-checked arcs of short chords where
//! the free space allows, see `plan::round_corners`, so in-place turns are
//! rare.)
//!
//! Between in-place turns the robot drives a chain of lines and arcs with a
//! speed profile from forward/backward passes (tangential acceleration
//! `task.max_accel`, top speed `task.cruise_speed`; on arcs also lateral
//! acceleration v²/ρ ≤ `max_accel`, yaw rate ≤ [`TURN_RATE`]), rest to rest.
//! Every limit is capped so the reference wheel speeds (inverse of Eq. 1:
//! φ̇ = (v ∓ ωL)/R) stay within [`WHEEL_HEADROOM`] of `robot.max_wheel_speed`,
//! leaving the controller room to correct.

use crate::model::{Pose, wrap_angle};
use crate::scenario::Scenario;

/// Reference state at one instant: pose, forward speed, yaw rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefState {
    pub pose: Pose,
    pub v: f64,
    pub omega: f64,
}

/// Yaw-rate cap, rad/s (before the wheel-speed cap).
pub const TURN_RATE: f64 = 1.0;
/// Fraction of `max_wheel_speed` the reference may use.
pub const WHEEL_HEADROOM: f64 = 0.85;
/// Largest turn angle rounded on the fly, rad.
pub const SMOOTH_MAX: f64 = 0.35;
/// Largest distance of the rounded reference from the polyline, m.
pub const MAX_DEVIATION: f64 = 0.005;
/// Arc-length step of the speed profile, m.
const DS: f64 = 0.01;

/// A rest-to-rest trapezoidal profile over distance `d` (in-place turns).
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

/// A piece of a drive chain.
#[derive(Debug, Clone, Copy)]
enum Piece {
    Line {
        from: [f64; 2],
        heading: f64,
        len: f64,
    },
    Arc {
        center: [f64; 2],
        rho: f64,
        /// +1 left turn, −1 right turn.
        sign: f64,
        h0: f64,
        len: f64,
    },
}

impl Piece {
    fn len(&self) -> f64 {
        match *self {
            Piece::Line { len, .. } | Piece::Arc { len, .. } => len,
        }
    }

    /// (pose, curvature) at arc length `s` into the piece.
    fn at(&self, s: f64) -> (Pose, f64) {
        match *self {
            Piece::Line { from, heading, .. } => {
                let (sn, cs) = heading.sin_cos();
                (
                    Pose::new(from[0] + s * cs, from[1] + s * sn, wrap_angle(heading)),
                    0.0,
                )
            }
            Piece::Arc {
                center,
                rho,
                sign,
                h0,
                ..
            } => {
                let h = h0 + sign * s / rho;
                let (sn, cs) = h.sin_cos();
                // Position = centre − sign·ρ·n(h), n(h) = (−sin h, cos h).
                (
                    Pose::new(
                        center[0] + sign * rho * sn,
                        center[1] - sign * rho * cs,
                        wrap_angle(h),
                    ),
                    sign / rho,
                )
            }
        }
    }
}

/// Lines and arcs driven rest to rest with one speed profile.
#[derive(Debug, Clone)]
struct Drive {
    pieces: Vec<Piece>,
    /// Arc length at which each piece starts.
    piece_s0: Vec<f64>,
    total: f64,
    /// Profile samples: arc length, speed, time.
    s: Vec<f64>,
    v: Vec<f64>,
    t: Vec<f64>,
}

impl Drive {
    fn new(pieces: Vec<Piece>, limits: &[f64], a: f64) -> Drive {
        let mut piece_s0 = Vec::with_capacity(pieces.len());
        let mut total = 0.0;
        for p in &pieces {
            piece_s0.push(total);
            total += p.len();
        }
        let n = ((total / DS).ceil() as usize).max(1);
        let s: Vec<f64> = (0..=n).map(|k| total * k as f64 / n as f64).collect();
        let ds = total / n as f64;
        // A sample takes the limits of every piece within one step of it, so
        // the speed interpolated between two samples respects both pieces.
        let mut lim = vec![f64::INFINITY; n + 1];
        for (i, p) in pieces.iter().enumerate() {
            let (s0, s1) = (piece_s0[i], piece_s0[i] + p.len());
            let k0 = ((s0 / ds).floor() as usize).min(n);
            let k1 = ((s1 / ds).ceil() as usize).min(n);
            for l in &mut lim[k0..=k1] {
                *l = l.min(limits[i]);
            }
        }
        let mut v = vec![0.0; n + 1];
        for k in 1..=n {
            v[k] = lim[k].min((v[k - 1] * v[k - 1] + 2.0 * a * ds).sqrt());
        }
        v[n] = 0.0;
        for k in (0..n).rev() {
            v[k] = v[k].min((v[k + 1] * v[k + 1] + 2.0 * a * ds).sqrt());
        }
        v[0] = 0.0;
        let mut t = vec![0.0; n + 1];
        for k in 1..=n {
            let vs = v[k - 1] + v[k];
            t[k] = t[k - 1] + if vs > 0.0 { 2.0 * ds / vs } else { 0.0 };
        }
        Drive {
            pieces,
            piece_s0,
            total,
            s,
            v,
            t,
        }
    }

    fn duration(&self) -> f64 {
        *self.t.last().expect("non-empty profile")
    }

    fn pose_at(&self, s: f64) -> (Pose, f64) {
        let s = s.clamp(0.0, self.total);
        let i = self
            .piece_s0
            .partition_point(|&s0| s0 <= s)
            .saturating_sub(1);
        self.pieces[i].at(s - self.piece_s0[i])
    }

    /// Time at which arc length `s` is reached.
    fn time_at(&self, s: f64) -> f64 {
        let k = self.s.partition_point(|&x| x < s).min(self.s.len() - 1);
        self.t[k]
    }

    fn at(&self, t: f64) -> RefState {
        let t = t.clamp(0.0, self.duration());
        let k = self
            .t
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(self.t.len() - 2);
        let dt = self.t[k + 1] - self.t[k];
        let tau = t - self.t[k];
        let acc = if dt > 0.0 {
            (self.v[k + 1] - self.v[k]) / dt
        } else {
            0.0
        };
        let v = (self.v[k] + acc * tau).max(0.0);
        let s = self.s[k] + self.v[k] * tau + 0.5 * acc * tau * tau;
        let (pose, kappa) = self.pose_at(s);
        RefState {
            pose,
            v,
            omega: v * kappa,
        }
    }
}

#[derive(Debug, Clone)]
enum Phase {
    Turn {
        at: [f64; 2],
        theta0: f64,
        /// Signed turn angle.
        dtheta: f64,
        prof: Profile,
    },
    Drive(Drive),
}

impl Phase {
    fn duration(&self) -> f64 {
        match self {
            Phase::Turn { prof, .. } => prof.total,
            Phase::Drive(d) => d.duration(),
        }
    }

    fn at(&self, t: f64) -> RefState {
        match self {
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
            Phase::Drive(d) => d.at(t),
        }
    }
}

/// A timed reference along a polyline: in-place turns and drive chains.
#[derive(Debug, Clone)]
pub struct Trajectory {
    phases: Vec<Phase>,
    /// Start time of each phase.
    starts: Vec<f64>,
    duration: f64,
    start: Pose,
    goal: [f64; 2],
    path: Vec<[f64; 2]>,
    final_approach: f64,
    /// Speed and yaw-rate limits used.
    pub v_max: f64,
    pub omega_max: f64,
    /// Number of in-place turns (including the initial one).
    pub in_place_turns: usize,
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
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(path.len());
        for &p in path {
            if pts
                .last()
                .is_none_or(|q: &[f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]) > 1e-9)
            {
                pts.push(p);
            }
        }
        let start_xy = pts
            .first()
            .copied()
            .unwrap_or([s.task.start[0], s.task.start[1]]);
        let start = Pose::new(start_xy[0], start_xy[1], s.task.start[2]);
        let goal = pts
            .last()
            .copied()
            .unwrap_or([s.task.goal[0], s.task.goal[1]]);
        let n = pts.len();
        let seg = |i: usize| {
            let (p, q) = (pts[i], pts[i + 1]);
            (
                (q[1] - p[1]).atan2(q[0] - p[0]),
                (q[0] - p[0]).hypot(q[1] - p[1]),
            )
        };
        let segs: Vec<(f64, f64)> = (0..n.saturating_sub(1)).map(seg).collect();
        // Per vertex: None = in-place turn, Some(d) = rounded with tangent distance d (0 = straight).
        let mut cut: Vec<Option<f64>> = vec![Some(0.0); n];
        for i in 1..n.saturating_sub(1) {
            let dth = wrap_angle(segs[i].0 - segs[i - 1].0);
            let half = 0.5 * dth.abs();
            cut[i] = if dth.abs() < 1e-9 {
                Some(0.0)
            } else if dth.abs() <= SMOOTH_MAX {
                let dev_d = MAX_DEVIATION * half.tan() / (1.0 - half.cos());
                Some(dev_d.min(0.45 * segs[i - 1].1).min(0.45 * segs[i].1))
            } else {
                None
            };
        }
        let arc_limit = |rho: f64| {
            v_max
                .min((a * rho).sqrt())
                .min(omega_max * rho)
                .min(wheel_v / (1.0 + r.half_axle / rho))
        };
        let mut phases = Vec::new();
        let mut in_place_turns = 0;
        let mut heading = s.task.start[2];
        let mut chain: Vec<Piece> = Vec::new();
        let mut limits: Vec<f64> = Vec::new();
        let flush = |chain: &mut Vec<Piece>, limits: &mut Vec<f64>, phases: &mut Vec<Phase>| {
            if !chain.is_empty() {
                phases.push(Phase::Drive(Drive::new(
                    std::mem::take(chain),
                    &std::mem::take(limits),
                    a,
                )));
            }
        };
        let mut turn = |at: [f64; 2], from: f64, to: f64, phases: &mut Vec<Phase>| {
            let dth = wrap_angle(to - from);
            if dth.abs() > 1e-6 {
                in_place_turns += 1;
                phases.push(Phase::Turn {
                    at,
                    theta0: from,
                    dtheta: dth,
                    prof: Profile::new(dth.abs(), omega_max, alpha),
                });
            }
        };
        if let Some(&(h0, _)) = segs.first() {
            turn(pts[0], heading, h0, &mut phases);
            heading = h0;
        }
        for i in 0..segs.len() {
            let (h, l) = segs[i];
            let (sn, cs) = h.sin_cos();
            let s0 = cut[i].unwrap_or(0.0);
            let s1 = l - cut[i + 1].unwrap_or(0.0);
            if s1 - s0 > 1e-12 {
                chain.push(Piece::Line {
                    from: [pts[i][0] + s0 * cs, pts[i][1] + s0 * sn],
                    heading: h,
                    len: s1 - s0,
                });
                limits.push(v_max);
            }
            heading = h;
            if i + 1 >= segs.len() {
                break;
            }
            let h_next = segs[i + 1].0;
            let dth = wrap_angle(h_next - h);
            match cut[i + 1] {
                None => {
                    flush(&mut chain, &mut limits, &mut phases);
                    turn(pts[i + 1], h, h_next, &mut phases);
                }
                Some(d) if d > 0.0 => {
                    let sign = dth.signum();
                    let rho = d / (0.5 * dth.abs()).tan();
                    let t1 = [pts[i + 1][0] - d * cs, pts[i + 1][1] - d * sn];
                    chain.push(Piece::Arc {
                        center: [t1[0] - sign * rho * sn, t1[1] + sign * rho * cs],
                        rho,
                        sign,
                        h0: h,
                        len: rho * dth.abs(),
                    });
                    limits.push(arc_limit(rho));
                }
                Some(_) => {}
            }
        }
        let _ = heading;
        let last_len = match chain.iter().rev().find(|p| matches!(p, Piece::Line { .. })) {
            Some(p) => p.len(),
            None => 0.0,
        };
        flush(&mut chain, &mut limits, &mut phases);
        let mut starts = Vec::with_capacity(phases.len());
        let mut t = 0.0;
        for ph in &phases {
            starts.push(t);
            t += ph.duration();
        }
        let final_approach = match (phases.last(), starts.last()) {
            (Some(Phase::Drive(d)), Some(&t0)) => {
                t0 + d.time_at((d.total - last_len.max(0.5)).max(0.0))
            }
            (_, Some(&t0)) => t0,
            _ => 0.0,
        };
        Trajectory {
            phases,
            starts,
            duration: t,
            start,
            goal,
            path: pts,
            final_approach,
            v_max,
            omega_max,
            in_place_turns,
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
        let mut r = self.phases[k].at(t - self.starts[k]);
        if t >= self.duration {
            r.v = 0.0;
            r.omega = 0.0;
        }
        r
    }

    /// Start time of the first in-place turn beginning in `[from, to]`, if any: where
    /// the reference pivots at a vertex (see `control`, which waits there for the robot).
    pub fn turn_start_between(&self, from: f64, to: f64) -> Option<f64> {
        self.phases
            .iter()
            .zip(&self.starts)
            .find(|&(ph, &t0)| matches!(ph, Phase::Turn { .. }) && t0 >= from && t0 <= to)
            .map(|(_, &t0)| t0)
    }

    /// Final point of the path.
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// Start pose (path start, `task.start[2]`).
    pub fn start(&self) -> Pose {
        self.start
    }

    /// The polyline being followed (consecutive duplicates removed).
    pub fn path(&self) -> &[[f64; 2]] {
        &self.path
    }

    /// Time from which the reference is on its final approach to the goal
    /// (the last straight piece, or the last 0.5 m if longer).
    pub fn final_approach_start(&self) -> f64 {
        self.final_approach
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;

    fn dist_to_polyline(path: &[[f64; 2]], x: f64, y: f64) -> f64 {
        path.windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let t = (((x - a[0]) * dx + (y - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
                (x - a[0] - t * dx).hypot(y - a[1] - t * dy)
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn profile_is_continuous_limited_and_near_the_path() {
        let s = LoadedScenario::embedded_default().scenario;
        // A sharp corner (in-place), a gentle one (rounded) and a short tail.
        let path = [[1.0, 1.0], [5.0, 1.0], [5.0, 4.0], [5.5, 5.8], [5.6, 6.0]];
        let tr = Trajectory::new(&path, &s);
        assert_eq!(tr.in_place_turns, 1); // the 90° corner; start heading is 0 already
        let dd = crate::model::DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
        let dt = 0.01;
        let mut prev = tr.reference(0.0);
        assert!((prev.pose.theta - s.task.start[2]).abs() < 1e-12);
        let mut t = dt;
        while t <= tr.duration() + 0.5 {
            let r = tr.reference(t);
            assert!(r.pose.distance(&prev.pose) < s.task.cruise_speed * dt + 1e-9);
            assert!(
                (r.v - prev.v).abs() <= s.task.max_accel * dt + 1e-6,
                "t={t} {} {}",
                r.v,
                prev.v
            );
            assert!(r.v <= s.task.cruise_speed + 1e-12);
            let w = dd.wheel_speeds(r.v, r.omega);
            assert!(w[0].abs().max(w[1].abs()) <= WHEEL_HEADROOM * s.robot.max_wheel_speed + 1e-9);
            let dev = dist_to_polyline(&path, r.pose.x, r.pose.y);
            assert!(dev <= MAX_DEVIATION + 1e-9, "t={t}: {dev}");
            // Heading continuous while moving.
            if r.v > 0.0 && prev.v > 0.0 {
                assert!(
                    wrap_angle(r.pose.theta - prev.pose.theta).abs() < 0.05,
                    "t={t}"
                );
            }
            prev = r;
            t += dt;
        }
        let end = tr.reference(tr.duration());
        assert!((end.pose.x - 5.6).abs() < 1e-9 && (end.pose.y - 6.0).abs() < 1e-9);
        assert_eq!((end.v, end.omega), (0.0, 0.0));
        assert!(tr.final_approach_start() < tr.duration());
    }
}

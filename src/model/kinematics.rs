//! The kinematic model of the differential-drive robot, paper Eq. 1–4.
//!
//! Wheel quantities are `[left, right]` everywhere in slipwatch; the paper
//! writes `[φ̇_R, φ̇_L]`. The pose is that of the axle centre.

use serde::{Deserialize, Serialize};

/// Planar pose of the axle centre: position \[m\] and heading \[rad\].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose {
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// Euclidean distance between positions.
    pub fn distance(&self, o: &Pose) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }
}

/// Wrap an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let mut w = a.rem_euclid(tau);
    if w > std::f64::consts::PI {
        w -= tau;
    }
    w
}

/// The geometry Eq. 1 needs: wheel radius R and half axle L.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiffDrive {
    /// R, m.
    pub wheel_radius: f64,
    /// L, m (centre to wheel).
    pub half_axle: f64,
}

impl DiffDrive {
    pub fn new(wheel_radius: f64, half_axle: f64) -> Self {
        Self {
            wheel_radius,
            half_axle,
        }
    }

    /// Body forward speed v and yaw rate ω from wheel speeds `[left, right]` (Eq. 1).
    #[inline]
    pub fn twist(&self, wheels: [f64; 2]) -> (f64, f64) {
        let r = self.wheel_radius;
        let v = r / 2.0 * (wheels[1] + wheels[0]);
        let omega = r / (2.0 * self.half_axle) * (wheels[1] - wheels[0]);
        (v, omega)
    }

    /// Eq. 1: [ẋ, ẏ, θ̇] = J(θ) [φ̇_R, φ̇_L]ᵀ.
    #[inline]
    pub fn body_velocity(&self, theta: f64, wheels: [f64; 2]) -> [f64; 3] {
        let (v, omega) = self.twist(wheels);
        [v * theta.cos(), v * theta.sin(), omega]
    }

    /// Inverse of Eq. 1: wheel speeds `[left, right]` for a body twist (v, ω).
    #[inline]
    pub fn wheel_speeds(&self, v: f64, omega: f64) -> [f64; 2] {
        let r = self.wheel_radius;
        let l = self.half_axle;
        [(v - omega * l) / r, (v + omega * l) / r]
    }

    /// Integrate Eq. 1 exactly over `dt` with constant wheel speeds (a circular arc).
    #[inline]
    pub fn propagate(&self, p: Pose, wheels: [f64; 2], dt: f64) -> Pose {
        let (v, omega) = self.twist(wheels);
        arc(p, v, omega, dt)
    }
}

/// Exact motion along an arc of constant (v, ω) for `dt`.
#[inline]
pub fn arc(p: Pose, v: f64, omega: f64, dt: f64) -> Pose {
    let dth = omega * dt;
    let (s0, c0) = p.theta.sin_cos();
    if dth.abs() < 1e-9 {
        // Second-order expansion avoids 0/0.
        let mid = p.theta + 0.5 * dth;
        return Pose::new(
            p.x + v * dt * mid.cos(),
            p.y + v * dt * mid.sin(),
            wrap_angle(p.theta + dth),
        );
    }
    let th1 = p.theta + dth;
    let (s1, c1) = th1.sin_cos();
    let rad = v / omega;
    Pose::new(
        p.x + rad * (s1 - s0),
        p.y - rad * (c1 - c0),
        wrap_angle(th1),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_speeds_drive_straight_opposite_turn_in_place() {
        let dd = DiffDrive::new(0.05, 0.15);
        let p = dd.propagate(Pose::new(0.0, 0.0, 0.3), [10.0, 10.0], 2.0);
        assert!(
            (p.x - 1.0 * 0.3f64.cos()).abs() < 1e-12 && (p.y - 1.0 * 0.3f64.sin()).abs() < 1e-12
        );
        assert!((p.theta - 0.3).abs() < 1e-12);
        // Opposite speeds: ω = R/(2L)·(φ_R − φ_L) = 0.05/0.3·2 = 1/3 rad/s.
        let p = dd.propagate(Pose::default(), [-1.0, 1.0], 1.5);
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12);
        assert!((p.theta - 0.5).abs() < 1e-12);
    }

    #[test]
    fn inverse_kinematics_round_trips() {
        let dd = DiffDrive::new(0.05, 0.15);
        let w = dd.wheel_speeds(0.4, -0.7);
        let (v, om) = dd.twist(w);
        assert!((v - 0.4).abs() < 1e-12 && (om + 0.7).abs() < 1e-12);
    }

    #[test]
    fn arc_matches_fine_euler_integration() {
        let dd = DiffDrive::new(0.05, 0.15);
        let w = [6.0, 9.0];
        let exact = dd.propagate(Pose::new(1.0, 2.0, 0.5), w, 1.0);
        let mut p = Pose::new(1.0, 2.0, 0.5);
        let n = 100_000;
        for _ in 0..n {
            let v = dd.body_velocity(p.theta, w);
            p = Pose::new(
                p.x + v[0] / n as f64,
                p.y + v[1] / n as f64,
                p.theta + v[2] / n as f64,
            );
        }
        assert!(exact.distance(&p) < 1e-5, "{exact:?} vs {p:?}");
    }

    #[test]
    fn wrap_angle_range() {
        for a in [-10.0, -3.2, 0.0, 3.2, 7.0] {
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI - 1e-12 && w <= std::f64::consts::PI);
            assert!(
                ((a - w) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((a - w) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}

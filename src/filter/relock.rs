//! When to re-seed the cloud from the camera (sensor resetting, Lenser & Veloso 2000;
//! see [`crate::filter`]).
//!
//! Two tests, both on what the robot has — camera poses, encoder readings and its own
//! detector's verdict:
//! - **Steady** (always on): NIS > [`RELOCK_NIS`] on [`RELOCK_STEPS`] consecutive measured
//!   steps, and the camera's own motion between frames agrees with Eq. 1 from the encoders
//!   (the motion model is right again, so the fault is over and only the cloud is off).
//!   Comparing *motions* rather than innovations also accepts a cloud that is off in
//!   heading: its position offset grows every step, but it moves like the robot.
//! - **Tracking** (after a declared fault, [`Relock::fault_declared`]): while a wheel is
//!   blocked by a wall or still sliding the encoder-driven model is wrong, so the filter
//!   leans on the camera: it re-seeds on every measured step of a disagreement beyond noise
//!   that has lasted [`RELOCK_STEPS`] steps, and keeps doing so while it persists. It is
//!   off until the detector has declared the fault, so the disagreement a fault causes is
//!   never reset away before a detector (the paper's 2 m one included) has seen it.

use super::linalg::{self, Mat3};
use crate::model::{DiffDrive, Pose, wrap_angle};

/// NIS above which a step counts as a disagreement for re-locking: the χ²₃
/// upper quantile at 10⁻⁹.
pub const RELOCK_NIS: f64 = 44.841_275;
/// Consecutive measured steps of disagreement before a re-lock.
pub const RELOCK_STEPS: u32 = 3;
/// Bound on the one-step motion mismatch statistic dᵀC⁻¹d, d = (camera motion between
/// the last two measured steps) ⊖ (Eq. 1 motion from the encoders over the same steps),
/// C its noise covariance (both frames' R and the wheel-speed noise): the χ²₃ upper
/// quantile at 10⁻⁴.
pub const STEADY_INCREMENT: f64 = 21.107_513;
/// Bound on the same statistic over [`STEADY_STEPS`] measured steps: the χ²₃ upper
/// quantile at 10⁻², so a motion that departs from the model by less than the noise per
/// step but steadily (a slip seen by a coarse camera) does not count as steady.
pub const STEADY_WINDOW: f64 = 11.344_867;
/// Measured steps over which the motion must agree with the model before a re-lock.
pub const STEADY_STEPS: usize = 3;

/// What the re-lock test decided for a measured step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Reseed {
    No,
    /// A steady disagreement: the motion model is right again.
    Steady,
    /// A persisting disagreement after a declared fault.
    Track,
}

/// One measured step: the camera pose, its R, and the dead-reckoned pose then.
#[derive(Clone, Copy, Debug)]
struct Mark {
    z: Pose,
    r: Mat3,
    dr: Pose,
    step: u64,
}

/// State of the re-lock tests.
#[derive(Clone, Debug)]
pub(super) struct Relock {
    pub enabled: bool,
    /// The detector has declared a fault: track the camera (see the module docs).
    pub fault_declared: bool,
    /// Consecutive measured steps with NIS > [`RELOCK_NIS`].
    bad: u32,
    /// Eq. 1 from the encoder readings alone, from an arbitrary origin: only motions
    /// between two of its poses are used.
    dr: Pose,
    step: u64,
    /// The last measured steps, newest last (at most [`STEADY_STEPS`] + 1).
    marks: Vec<Mark>,
    /// Per-step variance of the Eq. 1 motion from the wheel-speed noise: along/lateral, m², and heading, rad².
    q_pos: f64,
    q_th: f64,
    pub count: usize,
}

impl Relock {
    pub fn new(robot: &DiffDrive, sigma_u: f64, dt: f64) -> Self {
        // v = R(ω_l + ω_r)/2 and ω = R(ω_r − ω_l)/2L with independent N(0, σ_u²) per wheel.
        let s = robot.wheel_radius * sigma_u * dt;
        let q_pos = 0.5 * s * s;
        let q_th = q_pos / (robot.half_axle * robot.half_axle);
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        Relock {
            enabled: true,
            fault_declared: false,
            bad: 0,
            dr: Pose::default(),
            step: 0,
            marks: Vec::with_capacity(STEADY_STEPS + 2),
            q_pos: finite(q_pos),
            q_th: finite(q_th),
            count: 0,
        }
    }

    /// Every step, measured or not: dead-reckon with the wheel speeds `u`.
    pub fn advance(&mut self, robot: &DiffDrive, u: [f64; 2], dt: f64) {
        let p = robot.propagate(self.dr, u, dt);
        if p.x.is_finite() && p.y.is_finite() && p.theta.is_finite() {
            self.dr = Pose::new(p.x, p.y, wrap_angle(p.theta));
        }
        self.step += 1;
    }

    /// Record a measured step's camera pose `z`, its `r` and the step's NIS; what to do.
    pub fn observe(&mut self, z: Pose, r: &Mat3, nis: Option<f64>) -> Reseed {
        let bad = nis.is_none_or(|v| v > RELOCK_NIS);
        self.bad = if bad { self.bad + 1 } else { 0 };
        if self.marks.len() > STEADY_STEPS {
            self.marks.remove(0);
        }
        let now = Mark {
            z,
            r: *r,
            dr: self.dr,
            step: self.step,
        };
        let steady = self.marks.len() == STEADY_STEPS
            && self
                .marks
                .last()
                .is_some_and(|m| self.mismatch(m, &now) < STEADY_INCREMENT)
            && self.mismatch(&self.marks[0], &now) < STEADY_WINDOW;
        self.marks.push(now);
        if !self.enabled || self.bad < RELOCK_STEPS {
            Reseed::No
        } else if self.fault_declared {
            Reseed::Track
        } else if steady {
            Reseed::Steady
        } else {
            Reseed::No
        }
    }

    /// A re-seed happened: a steady one starts the count afresh; while tracking, the
    /// disagreement counts on (the next step's NIS says whether it persists).
    pub fn reseeded(&mut self, how: Reseed) {
        if how == Reseed::Steady {
            self.bad = 0;
        }
        self.count += 1;
    }

    /// The cloud was given up and re-initialised: the disagreement starts afresh.
    pub fn reset(&mut self) {
        self.bad = 0;
    }

    /// dᵀC⁻¹d of the camera's motion from `a` to `b` against Eq. 1's (in `a`'s body frame).
    fn mismatch(&self, a: &Mark, b: &Mark) -> f64 {
        let seen = between(a.z, b.z);
        let model = between(a.dr, b.dr);
        let d = [
            seen.x - model.x,
            seen.y - model.y,
            wrap_angle(seen.theta - model.theta),
        ];
        // Both frames' R, in `a`'s body frame; `a`'s heading noise moves the seen motion
        // sideways by |Δp|·δθ; the wheel noise adds per step.
        let (s, c) = libm::sincos(a.z.theta);
        let rot = |m: &Mat3| -> Mat3 {
            let j = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
            let mut out = [[0.0; 3]; 3];
            for (i, row) in out.iter_mut().enumerate() {
                for (k, o) in row.iter_mut().enumerate() {
                    *o = (0..3)
                        .map(|p| (0..3).map(|q| j[i][p] * m[p][q] * j[k][q]).sum::<f64>())
                        .sum();
                }
            }
            out
        };
        let mut cov = rot(&linalg::add(&a.r, &b.r));
        let lever = a.r[2][2] * (seen.x * seen.x + seen.y * seen.y);
        let k = b.step.saturating_sub(a.step) as f64;
        cov[0][0] += lever + k * self.q_pos;
        cov[1][1] += lever + k * self.q_pos;
        cov[2][2] += k * self.q_th;
        linalg::inverse_spd(&linalg::symmetrize(&cov))
            .map_or(f64::INFINITY, |ci| linalg::quad(&ci, &d))
    }
}

/// b expressed in a's frame: a⁻¹ ∘ b.
fn between(a: Pose, b: Pose) -> Pose {
    let (s, c) = libm::sincos(a.theta);
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    Pose::new(
        c * dx + s * dy,
        -s * dx + c * dy,
        wrap_angle(b.theta - a.theta),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const DD: DiffDrive = DiffDrive {
        wheel_radius: 0.05,
        half_axle: 0.15,
    };
    const R: Mat3 = [[2.5e-7, 0.0, 0.0], [0.0, 2.5e-7, 0.0], [0.0, 0.0, 4e-6]];

    /// The camera sees a robot that moves as its encoders say, but the cloud (NIS) is off.
    fn feed(rl: &mut Relock, truth: &mut Pose, u: [f64; 2], grip: f64) -> Reseed {
        rl.advance(&DD, u, 0.1);
        *truth = DD.propagate(*truth, u.map(|w| w * grip), 0.1);
        rl.observe(*truth, &R, Some(1e5))
    }

    #[test]
    fn steady_needs_the_motion_to_match_the_encoders() {
        let mut rl = Relock::new(&DD, 0.05, 0.1);
        let mut truth = Pose::new(3.0, -2.0, 2.5);
        // Turning while the body moves at half the wheels' speed: never steady.
        for _ in 0..20 {
            assert_eq!(feed(&mut rl, &mut truth, [8.0, 10.0], 0.5), Reseed::No);
        }
        // Grip again: steady once the window's STEADY_STEPS intervals are all gripping.
        let got: Vec<Reseed> = (0..3)
            .map(|_| feed(&mut rl, &mut truth, [8.0, 10.0], 1.0))
            .collect();
        assert_eq!(got, [Reseed::No, Reseed::No, Reseed::Steady], "{got:?}");
        rl.reseeded(got[2]);
        assert_eq!(rl.count, 1);
    }

    #[test]
    fn tracking_reseeds_while_the_disagreement_persists() {
        let mut rl = Relock::new(&DD, 0.05, 0.1);
        let mut truth = Pose::new(1.0, 1.0, 0.0);
        rl.fault_declared = true;
        // Pinned: the wheels turn, the body does not.
        let got: Vec<Reseed> = (0..6)
            .map(|_| {
                let r = feed(&mut rl, &mut truth, [10.0, 10.0], 0.0);
                if r != Reseed::No {
                    rl.reseeded(r);
                }
                r
            })
            .collect();
        assert_eq!(got[..2], [Reseed::No; 2]);
        assert!(got[2..].iter().all(|&r| r == Reseed::Track), "{got:?}");
        // Disabled: nothing.
        rl.enabled = false;
        assert_eq!(feed(&mut rl, &mut truth, [10.0, 10.0], 0.0), Reseed::No);
    }
}

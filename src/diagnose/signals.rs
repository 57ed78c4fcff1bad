//! The residual channels every hypothesis is scored on, built from what a real robot has:
//! camera poses z_t, encoder speeds, commanded wheel speeds a_t and motor effort.
//!
//! **Kinematic channel** (camera vs encoders). Two consecutive camera poses give the body's
//! motion over step t: v = Δp·e(θ̄)/dt along the mid-step heading θ̄, the lateral speed
//! v⊥ = Δp·e⊥(θ̄)/dt and ω = Δθ/dt. Through Eq. 1 the body's ground speed at each wheel,
//! in wheel-speed units, is b_{l,r} = (v ∓ L ω)/R. The encoder reading of step t is the
//! average spin over the same interval, so under grip b = encoder. σ of b comes from the
//! perception's own covariance of the two poses (projected exactly onto b), times
//! [`CAMERA_INFLATE`], plus the encoder's tick quantisation (uniform, one tick per step).
//!
//! **Wheel-loop channel** (effort vs encoders). Newton–Euler of the wheels and chassis
//! (paper Eq. 5–8 reduced to the wheel coordinates): a wheel of inertia I_w spun by motor
//! torque τ against its rolling resistance τ_rr and the tyre force F,
//! `I_w φ̈ = τ + τ_rr − R F`; under grip both tyre forces move the chassis,
//! `m v̇ = F_l + F_r + C_∥` and `I ω̇ = L (F_r − F_l) + T_c` with the caster drag C and its
//! torque T_c (the same caster model as the simulation; known robot parameters). With the
//! wheels' true speeds and accelerations this gives the torque each motor *should* deliver,
//! τ̂ (grip). A free wheel (μ → 0 under it) needs only `I_w φ̈ − τ_rr + R μN tanh(·)`. The
//! effort is a step average, encoder readings are step averages, so the acceleration over
//! [t−2, t] is `(enc_t − enc_{t−1})/dt` and is compared with the mean effort of steps t−1
//! and t (both window the same interval). σ_M = [`LOOP_SIGMA`] · max_torque: the model's
//! residual on fault-free runs (caster swivel, tyre compliance), calibrated below; plus
//! [`LOOP_TRANSIENT`] times the change of the torque command across the steps involved,
//! because a step average cannot say *when* inside the step the torque acted (a command step
//! at a corner makes the PI torque jump at the start of a step).

use crate::filter::Observation;
use crate::scenario::Scenario;
use crate::sim::G;

/// Scale on the perception's covariance: a safety margin on its σ (chosen, not fitted; with
/// it nominal kinematic residuals on the default scenario sit around 1 σ, e.g. 0.05–0.26 rad/s
/// against σ ≈ 0.3 rad/s while cruising).
pub const CAMERA_INFLATE: f64 = 1.5;
/// σ of the wheel-loop residual as a fraction of max torque. Measured on the default
/// scenario (seed 42, after the 2 s warm-up): the nominal χ²(2) statistic at this σ stays
/// below ~0.5 outside command steps, i.e. residuals of a few tenths of a percent; 1 % is a
/// deliberate margin for other maps and speeds.
pub const LOOP_SIGMA: f64 = 0.01;
/// Extra σ of the wheel-loop residual per unit change of the torque command between
/// consecutive steps (fraction): the timing uncertainty inside a step.
pub const LOOP_TRANSIENT: f64 = 0.4;
/// Caster drag and rolling resistance constants of the simulation (`sim::SimParams`
/// defaults): the robot knows its own rolling losses.
const CASTER: f64 = 0.01;
const ROLLING: f64 = 0.01;
const SLIP_SPEED: f64 = 0.01;

/// Kinematic residual inputs of one step.
#[derive(Debug, Clone, Copy)]
pub struct Kin {
    /// Encoder readings [left, right], rad/s.
    pub enc: [f64; 2],
    /// Body ground speed at each wheel from the camera, rad/s.
    pub body: [f64; 2],
    /// σ of `body − enc` under grip, rad/s.
    pub sigma: [f64; 2],
    /// Lateral speed of the axle centre from the camera, in wheel-speed units (v⊥/R).
    pub lat: f64,
    pub sigma_lat: f64,
    /// The axle's acceleration from three consecutive camera positions,
    /// `(p_t − 2 p_{t−1} + p_{t−2}) / dt²`, m/s², with its σ (isotropic), when the previous
    /// step had a kinematic channel too.
    pub accel: Option<([f64; 2], f64)>,
}

/// Wheel-loop inputs of one step.
#[derive(Debug, Clone, Copy)]
pub struct Loop {
    /// Mean encoder speed over steps t−1 and t, rad/s.
    pub w: [f64; 2],
    /// Encoder acceleration `(enc_t − enc_{t−1})/dt`, rad/s².
    pub acc: [f64; 2],
    /// Mean torque command of steps t−1 and t, N m.
    pub tau: [f64; 2],
    /// σ of the torque residual, N m: `floor` and `transient` in quadrature.
    pub sigma: f64,
    /// The model's own residual, N m ([`LOOP_SIGMA`] · max torque).
    pub floor: f64,
    /// The part of σ from when, inside the steps, the torque command changed
    /// ([`LOOP_TRANSIENT`] × the change × max torque), N m.
    pub transient: f64,
}

impl Loop {
    /// σ of the torque residual when the motor delivers `gain` times its command. The
    /// timing part belongs to the torque the motor *delivers* (its change is what moves the
    /// wheel inside the step), so a motor at gain g has g times it: a dead motor's torque is
    /// 0 at every instant of the step, and its residual is as tight as the model. Without
    /// this a push the loop fights at full torque, whose effort jumps, left the weak-motor
    /// pair a σ of a third of max torque, wide enough to hide a deceleration no motor of
    /// that sign can give (a push along the wheels called two weak motors).
    pub fn sigma_at(&self, gain: f64) -> f64 {
        if gain == 1.0 {
            self.sigma
        } else {
            self.floor.hypot(gain * self.transient)
        }
    }
}

/// Everything one step offers the bank.
#[derive(Debug, Clone, Copy, Default)]
pub struct Channels {
    pub kin: Option<Kin>,
    pub wheel_loop: Option<Loop>,
}

/// The robot's own physical parameters (what its designer knows).
#[derive(Debug, Clone, Copy)]
pub struct Physics {
    pub r: f64,
    pub l: f64,
    pub m: f64,
    pub inertia: f64,
    pub iw: f64,
    pub max_torque: f64,
    /// Centre of mass ahead of the axle, m.
    pub com_offset: f64,
    /// Normal force per wheel, N.
    pub normal: f64,
    /// Width of a diffuse kinematic channel, rad/s ([`DIFFUSE_KIN`](super::score::DIFFUSE_KIN)
    /// × max wheel speed).
    pub diffuse_kin: f64,
    caster_force: f64,
    caster_back: f64,
    dt: f64,
    quant: f64,
    enc_noise: f64,
}

impl Physics {
    pub fn new(s: &Scenario) -> Self {
        let rb = &s.robot;
        let ticks = rb.encoder_ticks as f64;
        Self {
            r: rb.wheel_radius,
            l: rb.half_axle,
            m: rb.mass,
            inertia: rb.inertia,
            iw: rb.wheel_inertia,
            max_torque: rb.max_torque.max(1e-9),
            com_offset: rb.com_offset,
            normal: rb.mass * G / 2.0,
            diffuse_kin: super::score::DIFFUSE_KIN * rb.max_wheel_speed.max(1e-3),
            caster_force: CASTER * rb.mass * G,
            caster_back: 0.7 * rb.radius,
            dt: s.dt,
            quant: if ticks > 0.0 {
                std::f64::consts::TAU / ticks / s.dt
            } else {
                0.0
            },
            enc_noise: rb.encoder_noise.max(0.0),
        }
    }

    /// The step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Variance of one encoder reading under grip, (rad/s)²: tick quantisation (uniform,
    /// one tick per step) and the encoder's noise.
    pub fn wheel_noise_var(&self) -> f64 {
        self.quant * self.quant / 6.0 + self.enc_noise * self.enc_noise
    }

    /// Rolling-resistance torque on a wheel spinning at `w` (as the simulation's wheel).
    fn rolling(&self, w: f64) -> f64 {
        -ROLLING * self.normal * self.r * libm::tanh(w / 0.5)
    }

    /// Torques [left, right] the motors must deliver for true wheel speeds `w` and
    /// accelerations `acc` when both wheels grip.
    pub fn grip_torques(&self, w: [f64; 2], acc: [f64; 2]) -> [f64; 2] {
        let (r, l) = (self.r, self.l);
        let v = r * (w[0] + w[1]) / 2.0;
        let omega = r * (w[1] - w[0]) / (2.0 * l);
        // Caster point behind the axle: velocity (v, −back·ω) in the body frame.
        let vp = [v, -self.caster_back * omega];
        let sp = libm::hypot(vp[0], vp[1]);
        let (c_long, c_lat) = if sp > 1e-9 {
            let k = -self.caster_force * libm::tanh(sp / SLIP_SPEED) / sp;
            (k * vp[0], k * vp[1])
        } else {
            (0.0, 0.0)
        };
        let t_c = -self.caster_back * c_lat;
        let a_c = (acc[0] + acc[1]) / 2.0;
        let a_d = (acc[1] - acc[0]) / 2.0;
        let sum = self.m * r * a_c - c_long;
        let diff = (self.inertia * r * a_d / l - t_c) / l;
        let f = [(sum - diff) / 2.0, (sum + diff) / 2.0];
        [0, 1].map(|i| self.iw * acc[i] + r * f[i] - self.rolling(w[i]))
    }

    /// The largest acceleration of the axle (m/s²) the floor can give the body when both
    /// wheels slide on friction `mu`: both tyre forces at μN plus the caster's drag, over
    /// the mass (the axle centre taken as the centre of mass).
    pub fn max_sliding_accel(&self, mu: f64) -> f64 {
        (2.0 * mu * self.normal + self.caster_force) / self.m
    }

    /// Torque the gripping wheel needs when the other one slides on friction `mu`, and its
    /// σ from what is not known (N m): only the gripping tyre's force F drives the body, so
    /// its contact accelerates at F (1/m + L²/I)/R (m v̇ = F, I ω̇ = L F; Eq. 5–8), and the
    /// encoder-measured acceleration gives F. The sliding tyre's ±μN and the caster's drag
    /// are left to the σ (each also pushes this contact, through the same inertias).
    pub fn grip_torque_beside_free(&self, w: f64, acc: f64, mu: f64) -> (f64, f64) {
        let (a, b) = (1.0 / self.m, self.l * self.l / self.inertia);
        let f = self.r * acc / (a + b);
        let need = self.iw * acc + self.r * f - self.rolling(w);
        let unknown = (mu * self.normal * (a - b).abs() / (a + b)).hypot(self.caster_force);
        (need, self.r * unknown)
    }

    /// Torque a free wheel (floor friction `mu` under it, the tyre sliding forward by
    /// `slip` m/s) needs.
    pub fn free_torque(&self, w: f64, acc: f64, mu: f64, slip: f64) -> f64 {
        self.iw * acc - self.rolling(w) + self.r * mu * self.normal * libm::tanh(slip / 0.05)
    }
}

/// Builds [`Channels`] step by step (keeps the previous step's signals).
#[derive(Debug, Clone)]
pub struct Extractor {
    phys: Physics,
    prev_z: Option<Observation>,
    /// The camera pose before `prev_z` (for the acceleration), when both were seen.
    prev2_z: Option<Observation>,
    prev_enc: Option<[f64; 2]>,
    prev_effort: [f64; 2],
    prev2_effort: [f64; 2],
}

fn var_along(c: &[[f64; 3]; 3], a: [f64; 3]) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        for k in 0..3 {
            s += a[i] * c[i][k] * a[k];
        }
    }
    s.max(0.0)
}

impl Extractor {
    pub fn new(phys: Physics) -> Self {
        Self {
            phys,
            prev_z: None,
            prev2_z: None,
            prev_enc: None,
            prev_effort: [0.0; 2],
            prev2_effort: [0.0; 2],
        }
    }

    pub fn physics(&self) -> &Physics {
        &self.phys
    }

    /// The channels of one step; `z` is this step's camera pose (if any).
    pub fn push(&mut self, z: Option<&Observation>, enc: [f64; 2], effort: [f64; 2]) -> Channels {
        let p = self.phys;
        let enc_var = p.wheel_noise_var();
        let z =
            z.filter(|z| z.pose.x.is_finite() && z.pose.y.is_finite() && z.pose.theta.is_finite());
        let kin = match (self.prev_z, z) {
            (Some(a), Some(b)) => {
                let dth = crate::model::wrap_angle(b.pose.theta - a.pose.theta);
                let mid = a.pose.theta + 0.5 * dth;
                let (s, c) = libm::sincos(mid);
                let (dx, dy) = (b.pose.x - a.pose.x, b.pose.y - a.pose.y);
                let dt = p.dt;
                let v = (dx * c + dy * s) / dt;
                let lat = (-dx * s + dy * c) / dt;
                let omega = dth / dt;
                let body = [(v - p.l * omega) / p.r, (v + p.l * omega) / p.r];
                let mut cov = [[0.0; 3]; 3];
                for (i, row) in cov.iter_mut().enumerate() {
                    for (k, x) in row.iter_mut().enumerate() {
                        *x = a.cov.map_or(0.0, |m| m[i][k]) + b.cov.map_or(0.0, |m| m[i][k]);
                    }
                }
                let scale = CAMERA_INFLATE * CAMERA_INFLATE / (dt * dt * p.r * p.r);
                let sig = |sign: f64| {
                    (var_along(&cov, [c, s, -sign * p.l]) * scale + enc_var + 1e-4).sqrt()
                };
                let accel = self.prev2_z.map(|a0| {
                    let acc = [0, 1].map(|i| {
                        let q = |o: &Observation| if i == 0 { o.pose.x } else { o.pose.y };
                        (q(b) - 2.0 * q(&a) + q(&a0)) / (dt * dt)
                    });
                    // Var of p_t − 2 p_{t−1} + p_{t−2}: C_t + 4 C_{t−1} + C_{t−2}, per axis.
                    let var = |o: &Observation| o.cov.map_or(0.0, |m| 0.5 * (m[0][0] + m[1][1]));
                    let v = var(b) + 4.0 * var(&a) + var(&a0);
                    let sd = CAMERA_INFLATE * v.max(0.0).sqrt() / (dt * dt);
                    (acc, sd.max(1e-3))
                });
                Some(Kin {
                    enc,
                    body,
                    sigma: [sig(1.0), sig(-1.0)],
                    lat: lat / p.r,
                    sigma_lat: (var_along(&cov, [-s, c, 0.0]) * scale + 1e-4).sqrt(),
                    accel,
                })
            }
            _ => None,
        };
        let change = (0..2)
            .map(|i| {
                (effort[i] - self.prev_effort[i])
                    .abs()
                    .max((self.prev_effort[i] - self.prev2_effort[i]).abs())
            })
            .fold(0.0, f64::max);
        let wheel_loop = self.prev_enc.map(|e0| Loop {
            w: [0, 1].map(|i| 0.5 * (e0[i] + enc[i])),
            acc: [0, 1].map(|i| (enc[i] - e0[i]) / p.dt),
            tau: [0, 1].map(|i| 0.5 * (self.prev_effort[i] + effort[i]) * p.max_torque),
            sigma: p.max_torque * LOOP_SIGMA.hypot(LOOP_TRANSIENT * change),
            floor: p.max_torque * LOOP_SIGMA,
            transient: p.max_torque * LOOP_TRANSIENT * change,
        });
        self.prev2_z = if z.is_some() { self.prev_z } else { None };
        self.prev_z = z.copied();
        self.prev_enc = Some(enc);
        self.prev2_effort = self.prev_effort;
        self.prev_effort = effort;
        Channels { kin, wheel_loop }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_weak_motor_carries_its_share_of_the_timing_sigma() {
        let lp = Loop {
            w: [0.0; 2],
            acc: [0.0; 2],
            tau: [0.0; 2],
            sigma: 0.015f64.hypot(0.6),
            floor: 0.015,
            transient: 0.6,
        };
        assert_eq!(lp.sigma_at(1.0), lp.sigma);
        assert_eq!(lp.sigma_at(0.0), 0.015);
        assert!((lp.sigma_at(0.5) - 0.015f64.hypot(0.3)).abs() < 1e-12);
    }
}

//! Pose tracks: one extended Kalman filter per kinematic model of the bank, so the kinematic
//! evidence of a hypothesis is the predictive likelihood of every camera pose given all the
//! earlier ones (the prediction-error decomposition), not of one difference of two poses.
//!
//! Why: a partial slip (μ = 0.03) makes the body fall behind its encoders by a few mm per
//! step. A difference of consecutive poses sees that against the camera's noise over one
//! step (σ of a few rad/s on a 0.05 m/px camera), well under a nat a step; a track that
//! dead-reckons on the encoders sees the same departure *accumulate* in its innovations, so
//! the evidence grows with the square of the window it builds over.
//!
//! **State** `s = (x, y, θ, δ_l, δ_r, v⊥)`: the pose, the ground speed of each wheel's contact
//! minus what the model says its encoder implies (rad/s), and the axle's lateral speed (m/s).
//! A model fixes the ground speed of each wheel to `enc_i / g_i` (g: an encoder gain, 1 when
//! the encoder reads true) plus δ_i, and says which of δ_l, δ_r, v⊥ are *free* — random walks
//! with process σ per step — and which are held at 0 (a gripping wheel, a held axle). Motion
//! over a step is Eq. 1–2 (the unicycle of the two wheel speeds) at the mid-step heading;
//! encoder quantisation and noise enter as process noise through the same Jacobian. The
//! camera measures (x, y, θ) with the perception's covariance × [`CAMERA_INFLATE`]²; the
//! measurement density has the same 1 % outlier component as [`score::tight`] (a bad frame
//! must not decide a diagnosis), and a frame the outlier component explains better does
//! not update the track.
//!
//! **Onset** (interacting multiple models): a fault's track is mixed, before each step, with
//! the nominal track in the proportion of "already active" to "starting now" — the bank's
//! own change-point weights — so a fault's free states start from the nominal pose with the
//! diffuse spread of the diffuse kinematic width (de Freitas 2002: a bank of filters with
//! the fault's free quantities as states).
//!
//! [`CAMERA_INFLATE`]: super::signals::CAMERA_INFLATE
//! [`score::tight`]: super::score::tight

use super::signals::{CAMERA_INFLATE, Physics};
use crate::filter::Observation;
use nalgebra::{SMatrix, SVector};

type V6 = SVector<f64, 6>;
type M6 = SMatrix<f64, 6, 6>;
type M3 = SMatrix<f64, 3, 3>;

/// Outlier fraction and width (× covariance) of the camera's measurement density.
const OUTLIER: f64 = 0.01;
const OUTLIER_SCALE: f64 = 400.0;
/// Unmodelled wheel-speed error under grip (tyre compliance, caster swivel), as a fraction of
/// the wheel speed, and a floor, rad/s: the odometry's process noise beyond the encoder's.
const GRIP_REL: f64 = 0.02;
const GRIP_FLOOR: f64 = 0.05;
/// Uncertainty of a free contact's offset per unit change of the encoder within a step (the
/// readings are step averages; when the change came is not known).
const TIMING: f64 = 0.2;

/// A kinematic model of the bank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// Encoder gains `[left, right]` (the ground speed is `enc / g + δ`).
    pub gain: [f64; 2],
    /// Free δ_l, δ_r, v⊥.
    pub free: [bool; 3],
    /// The most the world outside the wheel model can accelerate the body, m/s²: a free
    /// state's process σ per step is what that gives in a step (δ: `accel·dt/R`; v⊥:
    /// `accel·dt`).
    pub accel: f64,
    /// Skid of gripping tyres, rad/s per step at full effort (0: none). A tyre passes its
    /// force through a small slip that grows steeply near its grip (the tyre model of the
    /// simulation and of [`Physics::free_torque`]): where a wheel's motor works at full
    /// torque against a load — a push the wheels hold — its contact may fall behind or run
    /// ahead of the wheel by a few cm/s. The offset δ of a wheel that grips follows the
    /// wheel (unlike a free contact's) and walks with σ = `skid`·|effort|⁴ per step, so
    /// nothing skids while the motors are lightly loaded.
    ///
    /// [`Physics::free_torque`]: super::signals::Physics::free_torque
    pub skid: f64,
}

impl Model {
    pub const NOMINAL: Model = Model {
        gain: [1.0; 2],
        free: [false; 3],
        accel: 0.0,
        skid: 0.0,
    };
}

/// One step of a track: the camera pose's log predictive density (0 without a pose) and the
/// posterior of the free wheel offsets δ (mean, σ; rad/s).
#[derive(Debug, Clone, Copy, Default)]
pub struct TrackStep {
    pub ll: f64,
    pub delta: [(f64, f64); 2],
}

/// An extended Kalman filter on one [`Model`].
#[derive(Debug, Clone)]
pub struct Track {
    pub model: Model,
    s: V6,
    p: M6,
    started: bool,
    prev_enc: Option<[f64; 2]>,
}

fn wrap(a: f64) -> f64 {
    crate::model::wrap_angle(a)
}

impl Track {
    pub fn new(model: Model) -> Self {
        Self {
            model,
            s: V6::zeros(),
            p: M6::zeros(),
            started: false,
            prev_enc: None,
        }
    }

    /// Whether the track has its first pose.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Spread of the free states when a fault starts (σ: the diffuse kinematic width for δ,
    /// the same in m/s for v⊥), with the nominal track's pose.
    fn onset(&self, nominal: &Track, ph: &Physics) -> (V6, M6) {
        let mut s = nominal.s;
        let mut p = nominal.p;
        for k in 3..6 {
            s[k] = 0.0;
            for j in 0..6 {
                p[(k, j)] = 0.0;
                p[(j, k)] = 0.0;
            }
        }
        let sd = [ph.diffuse_kin, ph.diffuse_kin, ph.diffuse_kin * ph.r];
        for (k, (&f, sd)) in self.model.free.iter().zip(sd).enumerate() {
            if f {
                p[(3 + k, 3 + k)] = sd * sd;
            }
        }
        (s, p)
    }

    /// IMM mixing before a step: with weight `w_new` the fault starts now (from `nominal`'s
    /// pose and a diffuse spread of its free states), else it was already active (this track as it is).
    pub fn mix(&mut self, nominal: &Track, ph: &Physics, w_new: f64) {
        if !nominal.started || w_new <= 0.0 {
            return;
        }
        let (s0, p0) = self.onset(nominal, ph);
        if !self.started || w_new >= 1.0 {
            (self.s, self.p, self.started) = (s0, p0, true);
            return;
        }
        let w = 1.0 - w_new;
        let mut d0 = s0 - self.s;
        d0[2] = wrap(d0[2]);
        let mean = self.s + d0 * w_new;
        let mut a = self.s - mean;
        a[2] = wrap(a[2]);
        let mut b = s0 - mean;
        b[2] = wrap(b[2]);
        self.p = (self.p + a * a.transpose()) * w + (p0 + b * b.transpose()) * w_new;
        self.s = mean;
    }

    /// Predict over one step with encoder readings `enc` (rad/s) and motor effort `effort`,
    /// then update on camera pose `z` (if any).
    pub fn step(
        &mut self,
        z: Option<&Observation>,
        enc: [f64; 2],
        effort: [f64; 2],
        ph: &Physics,
    ) -> TrackStep {
        let d_enc = self
            .prev_enc
            .map_or([0.0; 2], |e| [enc[0] - e[0], enc[1] - e[1]]);
        self.prev_enc = Some(enc);
        let Some(z) = z else {
            if self.started {
                self.predict(enc, d_enc, effort, ph);
            }
            return self.out(0.0);
        };
        let r = Self::meas_cov(z);
        if !self.started {
            self.s = V6::zeros();
            self.s[0] = z.pose.x;
            self.s[1] = z.pose.y;
            self.s[2] = z.pose.theta;
            self.p = M6::zeros();
            self.p.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            self.started = true;
            return self.out(0.0);
        }
        self.predict(enc, d_enc, effort, ph);
        let nu = nalgebra::Vector3::new(
            z.pose.x - self.s[0],
            z.pose.y - self.s[1],
            wrap(z.pose.theta - self.s[2]),
        );
        let sm: M3 = self.p.fixed_view::<3, 3>(0, 0).into_owned() + r;
        let Some(si) = sm.try_inverse() else {
            return self.out(0.0);
        };
        let det = sm.determinant().max(1e-300);
        let m = (nu.transpose() * si * nu)[(0, 0)].max(0.0);
        let ln_n = |scale: f64| {
            -0.5 * m / scale
                - 0.5 * (libm::log(det) + 3.0 * libm::log(scale))
                - 1.5 * libm::log(2.0 * std::f64::consts::PI)
        };
        let good = libm::log(1.0 - OUTLIER) + ln_n(1.0);
        let bad = libm::log(OUTLIER) + ln_n(OUTLIER_SCALE);
        let hi = good.max(bad);
        let ll = hi + libm::log(libm::exp(good - hi) + libm::exp(bad - hi));
        if good >= bad {
            // K = P Hᵀ S⁻¹ with H = [I₃ 0].
            let ph_t = self.p.fixed_view::<6, 3>(0, 0).into_owned();
            let k = ph_t * si;
            self.s += k * nu;
            self.s[2] = wrap(self.s[2]);
            let kh_p = k * self.p.fixed_view::<3, 6>(0, 0);
            self.p -= kh_p;
            self.p = (self.p + self.p.transpose()) * 0.5;
        }
        self.out(ll)
    }

    fn out(&self, ll: f64) -> TrackStep {
        let d = |k: usize| (self.s[k], self.p[(k, k)].max(0.0).sqrt());
        TrackStep {
            ll,
            delta: [d(3), d(4)],
        }
    }

    fn meas_cov(z: &Observation) -> M3 {
        let c = z
            .cov
            .unwrap_or([[1e-6, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 1e-6]]);
        let k = CAMERA_INFLATE * CAMERA_INFLATE;
        let mut r = M3::from_fn(|i, j| c[i][j] * k);
        for i in 0..3 {
            r[(i, i)] += 1e-8;
        }
        r
    }

    /// `d_enc`: how much the encoder readings changed over the step, rad/s.
    fn predict(&mut self, enc: [f64; 2], d_enc: [f64; 2], effort: [f64; 2], ph: &Physics) {
        let mdl = self.model;
        let dt = ph.dt();
        let (r, l) = (ph.r, ph.l);
        // A free contact's ground speed keeps on while its encoder follows the command; with
        // the other wheel gripping, that wheel's force turns and pushes the body so the free
        // contact's ground speed changes by κ times the gripping wheel's: ḃ_r = F(1/m + L²/I)/R
        // and ḃ_l = F(1/m − L²/I)/R from m v̇ = F, I ω̇ = L F (Eq. 5–8, the free tyre's μN
        // left to the process noise).
        let kappa = {
            let (a, b) = (1.0 / ph.m, l * l / ph.inertia);
            (a - b) / (a + b)
        };
        let de = [0, 1].map(|i| d_enc[i] / mdl.gain[i]);
        for i in 0..2 {
            if mdl.free[i] {
                let other = if mdl.free[1 - i] {
                    0.0
                } else {
                    kappa * de[1 - i]
                };
                self.s[3 + i] += other - de[i];
            }
        }
        let u = [0, 1].map(|i| enc[i] / mdl.gain[i] + self.s[3 + i]);
        let vlat = self.s[5];
        let v = r * (u[0] + u[1]) / 2.0;
        let omega = r * (u[1] - u[0]) / (2.0 * l);
        let th_m = self.s[2] + 0.5 * omega * dt;
        let (sn, cs) = libm::sincos(th_m);
        let a = -v * sn - vlat * cs;
        let b = v * cs - vlat * sn;
        self.s[0] += dt * (v * cs - vlat * sn);
        self.s[1] += dt * (v * sn + vlat * cs);
        self.s[2] = wrap(self.s[2] + omega * dt);
        // Jacobian; the columns of δ are those of the wheel speeds (also the noise input).
        let mut f = M6::identity();
        f[(0, 2)] = dt * a;
        f[(1, 2)] = dt * b;
        let mut g = SMatrix::<f64, 6, 2>::zeros();
        for (i, sign) in [(0usize, -1.0), (1, 1.0)] {
            let dv = r / 2.0;
            let dw = sign * r / (2.0 * l);
            let dth_m = 0.5 * dw * dt;
            g[(0, i)] = dt * (dv * cs + a * dth_m);
            g[(1, i)] = dt * (dv * sn + b * dth_m);
            g[(2, i)] = dt * dw;
        }
        for i in 0..2 {
            if mdl.free[i] || mdl.skid > 0.0 {
                for k in 0..3 {
                    f[(k, 3 + i)] = g[(k, i)];
                }
            }
        }
        if mdl.free[2] {
            f[(0, 5)] = -dt * sn;
            f[(1, 5)] = dt * cs;
        }
        let mut q = M6::zeros();
        for (i, ui) in u.iter().enumerate() {
            let su = ph.wheel_noise_var() + (GRIP_REL * ui).powi(2) + GRIP_FLOOR * GRIP_FLOOR;
            let gi = g.column(i);
            q += gi * gi.transpose() * su;
        }
        for (k, (&free, qk)) in mdl
            .free
            .iter()
            .zip({
                // Plus a fifth of the encoder's change: when in the step it came is unknown.
                let w = |i: usize| (mdl.accel * dt / r).hypot(TIMING * de[i]);
                [w(0), w(1), mdl.accel * dt]
            })
            .enumerate()
        {
            if free {
                q[(3 + k, 3 + k)] += qk * qk;
            }
        }
        if mdl.skid > 0.0 {
            for (i, e) in effort.iter().enumerate() {
                if !mdl.free[i] {
                    q[(3 + i, 3 + i)] += (mdl.skid * e.abs().min(1.0).powi(4)).powi(2);
                }
            }
        }
        self.p = f * self.p * f.transpose() + q;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Pose;
    use crate::scenario::LoadedScenario;

    fn obs(x: f64, sd: f64) -> Observation {
        let v = sd * sd;
        Observation {
            pose: Pose::new(x, 0.0, 0.0),
            cov: Some([[v, 0.0, 0.0], [0.0, v, 0.0], [0.0, 0.0, 1e-3]]),
        }
    }

    #[test]
    fn a_slow_departure_accumulates_against_the_encoders_but_not_a_free_wheel() {
        // Both encoders read 10 rad/s (0.5 m/s): the body makes 4.5 cm a step, 5 mm short,
        // far inside one frame's σ of 2 cm.
        let s = LoadedScenario::embedded_default().scenario;
        let ph = Physics::new(&s);
        let free = Model {
            gain: [1.0; 2],
            free: [true, true, false],
            accel: 0.5,
            skid: 0.0,
        };
        let (mut nom, mut slip) = (Track::new(Model::NOMINAL), Track::new(free));
        let mut noise = crate::rng::stream(1, "test-track");
        let (mut l_nom, mut l_slip) = (0.0, 0.0);
        for k in 0..30 {
            let n: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut noise);
            let x = 0.045 * k as f64 + 0.02 * n;
            let z = obs(x, 0.02 / CAMERA_INFLATE);
            if k == 1 {
                slip.mix(&nom, &ph, 1.0);
            }
            l_nom += nom.step(Some(&z), [10.0; 2], [0.0; 2], &ph).ll;
            let st = slip.step(Some(&z), [10.0; 2], [0.0; 2], &ph);
            l_slip += st.ll;
            if k == 29 {
                // The free wheels' offset is found: 1 rad/s short (±0.5).
                assert!((st.delta[0].0 + 1.0).abs() < 0.6, "{:?}", st.delta);
            }
        }
        assert!(l_slip - l_nom > 5.0, "{l_slip} {l_nom}");
    }
}

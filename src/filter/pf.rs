//! [`ParticleFilter`]: Algorithm 1 over blocks of particles (see the module docs).

use super::chunk::{
    CHUNK, Chunk, ChunkOut, Likelihood, Motion, TAG_PRIOR, TAG_PROPAGATE, TAG_RECOVER, TAG_RELOCK,
    TAG_RESAMPLE, sub_stream, wrap_small,
};
use super::linalg::{self, Mat3};
use super::moments::Moments;
use super::relock::{Relock, Reseed};
use super::resample;
use super::{FilterStep, Observation};
use crate::model::{DiffDrive, Pose, wrap_angle};
use crate::scenario::FilterParams;
use rand::RngExt;
use rayon::prelude::*;

/// Default of [`ParticleFilter::recovery_distance`], m.
pub const DEFAULT_RECOVERY_DISTANCE: f64 = 5.0;

/// Smallest σ accepted for the camera likelihood (a zero σ would make R singular).
const MIN_SIGMA: f64 = 1e-9;
/// Largest wheel speed magnitude accepted, rad/s (keeps arithmetic finite).
const MAX_WHEEL_SPEED: f64 = 1e6;

/// The particle filter of Algorithm 1. See [`crate::filter`].
#[derive(Clone, Debug)]
pub struct ParticleFilter {
    robot: DiffDrive,
    dt: f64,
    n: usize,
    n_threshold: f64,
    sigma_u: f64,
    camera_sigma: [f64; 3],
    r_cam: Mat3,
    base: u64,
    step: u64,
    front: Vec<Chunk>,
    back: Vec<Chunk>,
    outs: Vec<ChunkOut>,
    prefix: Vec<f64>,
    /// Normalised log weight of particle i = la_i − log_norm.
    log_norm: f64,
    estimate: Pose,
    cov: Mat3,
    n_eff: f64,
    recoveries: usize,
    resamples: usize,
    recovery_distance: f64,
    relock: Relock,
}

fn sane_sigma(v: f64, min: f64) -> f64 {
    if v.is_finite() { v.abs().max(min) } else { min }
}

impl ParticleFilter {
    /// A filter of `params.particles` particles (at least 1) drawn from the
    /// prior N(start, diag(`prior_sigma`²)). `seed` is the run seed; the
    /// filter's draws come from `rng::stream(seed, "filter")`. Out-of-range
    /// parameters are clamped (σ < 0 → |σ|, non-finite σ → 0 or 1e-9,
    /// `resample_threshold` to [0, 1]) — validating the scenario is the
    /// loader's job; this never panics.
    pub fn new(params: &FilterParams, robot: DiffDrive, dt: f64, start: Pose, seed: u64) -> Self {
        let n = params.particles.max(1);
        let rt = if params.resample_threshold.is_finite() {
            params.resample_threshold.clamp(0.0, 1.0)
        } else {
            0.5
        };
        let camera_sigma = params.camera_sigma.map(|s| sane_sigma(s, MIN_SIGMA));
        let prior_sigma = params.prior_sigma.map(|s| sane_sigma(s, 0.0));
        let base: u64 = crate::rng::stream(seed, "filter").random();
        let mut front: Vec<Chunk> = (0..n.div_ceil(CHUNK))
            .map(|c| Chunk::new(CHUNK.min(n - c * CHUNK)))
            .collect();
        let back = front.clone();
        let start = Pose::new(start.x, start.y, wrap_angle(start.theta));
        for_each_chunk(&mut front, |ci, ch| {
            let mut rng = sub_stream(base, 0, ci as u64, TAG_PRIOR);
            ch.sample_gaussian(&mut rng, start, prior_sigma, n);
        });
        let sigma_u = sane_sigma(params.wheel_speed_noise, 0.0);
        let dt = if dt.is_finite() { dt } else { 0.0 };
        let mut pf = Self {
            robot,
            dt,
            n,
            n_threshold: rt * n as f64,
            sigma_u,
            camera_sigma,
            r_cam: linalg::diag_sq(camera_sigma),
            base,
            step: 0,
            outs: Vec::with_capacity(front.len()),
            prefix: Vec::with_capacity(front.len()),
            front,
            back,
            log_norm: (n as f64).ln(),
            estimate: start,
            cov: linalg::diag_sq(prior_sigma),
            n_eff: n as f64,
            recoveries: 0,
            resamples: 0,
            recovery_distance: DEFAULT_RECOVERY_DISTANCE,
            relock: Relock::new(),
        };
        if let Some((m, c)) = pf.cloud_moments(start).finish(start) {
            pf.estimate = m;
            pf.cov = c;
        }
        pf
    }

    /// Convenience: the filter of a scenario — `[filter]`, the robot's R and L,
    /// `dt`, and `task.start` as the prior mean.
    pub fn for_scenario(sc: &crate::scenario::Scenario, seed: u64) -> Self {
        let [x, y, th] = sc.task.start;
        Self::new(
            &sc.filter,
            DiffDrive::new(sc.robot.wheel_radius, sc.robot.half_axle),
            sc.dt,
            Pose::new(x, y, th),
            seed,
        )
    }

    /// One step of Algorithm 1: propagate with wheel speeds `u` = [left, right]
    /// rad/s over `dt`, then update with `z` if there is one.
    pub fn step(&mut self, u: [f64; 2], z: Option<&Observation>) -> FilterStep {
        self.step += 1;
        let step = self.step;
        let u = u.map(|w| {
            if w.is_finite() {
                w.clamp(-MAX_WHEEL_SPEED, MAX_WHEEL_SPEED)
            } else {
                0.0
            }
        });
        let z =
            z.filter(|o| o.pose.x.is_finite() && o.pose.y.is_finite() && o.pose.theta.is_finite());
        let zpose = z.map(|o| Pose::new(o.pose.x, o.pose.y, wrap_angle(o.pose.theta)));
        // Eq. 1 constants; a degenerate robot (L = 0, non-finite R) must not
        // turn the particles into NaN — validating the robot is the loader's job.
        let finite_or_zero = |v: f64| if v.is_finite() { v } else { 0.0 };
        let motion = Motion {
            u,
            sigma: self.sigma_u,
            half_r_dt: finite_or_zero(0.5 * self.robot.wheel_radius * self.dt),
            rot_dt: finite_or_zero(
                self.robot.wheel_radius / (2.0 * self.robot.half_axle) * self.dt,
            ),
        };
        // Reference for the moments: the last estimate moved by Eq. 1.
        let reference = self.robot.propagate(self.estimate, u, self.dt);
        let reference =
            if reference.x.is_finite() && reference.y.is_finite() && reference.theta.is_finite() {
                reference
            } else {
                self.estimate
            };
        let (r_meas, lik) = match (z, zpose) {
            (Some(o), Some(zp)) => {
                let r = self.measurement_cov(o);
                let q = linalg::inverse_spd(&r)
                    .unwrap_or_else(|| linalg::diag_sq(self.camera_sigma.map(|s| 1.0 / s)));
                (
                    Some(r),
                    Some(Likelihood {
                        z: zp,
                        q: [q[0][0], q[0][1], q[0][2], q[1][1], q[1][2], q[2][2]],
                    }),
                )
            }
            _ => (None, None),
        };

        // Propagate + weight every block (parallel, fixed streams).
        let base = self.base;
        let log_norm = self.log_norm;
        let lik_ref = lik.as_ref();
        let work = |(ci, ch): (usize, &mut Chunk)| {
            let mut rng = sub_stream(base, step, ci as u64, TAG_PROPAGATE);
            ch.step(&mut rng, &motion, lik_ref, reference, log_norm)
        };
        if self.front.len() > 1 {
            self.front
                .par_iter_mut()
                .enumerate()
                .map(work)
                .collect_into_vec(&mut self.outs);
        } else {
            self.outs.clear();
            self.outs
                .extend(self.front.iter_mut().enumerate().map(work));
        }

        // Prediction (before the update), merged in block order.
        let mut prior = Moments::default();
        for o in &self.outs {
            prior.merge_scaled(&o.prior, 1.0);
        }
        let (predicted, predicted_cov) = prior.finish(reference).unwrap_or((reference, self.cov));

        let mut fs = FilterStep {
            step,
            estimate: predicted,
            cov: predicted_cov,
            n_eff: self.n_eff,
            resampled: false,
            recovered: false,
            relocked: false,
            predicted,
            predicted_cov,
            innovation: None,
            innovation_cov: None,
            nis: None,
            log_likelihood: None,
            u,
            wheel_innovation: None,
            lateral_innovation: None,
        };
        let (Some(zp), Some(r_meas)) = (zpose, r_meas) else {
            // Predict only: weights unchanged.
            self.estimate = predicted;
            self.cov = predicted_cov;
            return fs;
        };

        // Innovation, S = P⁻ + R, NIS.
        let nu = [
            zp.x - predicted.x,
            zp.y - predicted.y,
            wrap_small(zp.theta - predicted.theta),
        ];
        let s_cov = linalg::symmetrize(&linalg::add(&predicted_cov, &r_meas));
        let nis = linalg::inverse_spd(&s_cov)
            .or_else(|| linalg::inverse_spd(&r_meas))
            .map(|si| linalg::quad(&si, &nu))
            .filter(|v| v.is_finite());
        let (sp, cp) = libm::sincos(predicted.theta);
        let along = cp * nu[0] + sp * nu[1];
        let lateral = -sp * nu[0] + cp * nu[1];
        let half_axle = self.robot.half_axle;
        fs.innovation = Some(nu);
        fs.innovation_cov = Some(s_cov);
        fs.nis = nis;
        fs.wheel_innovation = Some([along - half_axle * nu[2], along + half_axle * nu[2]]);
        fs.lateral_innovation = Some(lateral);
        let log_const = -0.5 * (3.0 * std::f64::consts::TAU.ln() + linalg::det(&r_meas).ln());

        // Log-sum-exp over blocks.
        let max_a = self
            .outs
            .iter()
            .map(|o| o.max_a)
            .fold(f64::NEG_INFINITY, f64::max);
        let min_d2 = self
            .outs
            .iter()
            .map(|o| o.min_d2)
            .fold(f64::INFINITY, f64::min);
        let mut total = 0.0;
        let mut total2 = 0.0;
        let mut post = Moments::default();
        if max_a.is_finite() {
            for o in &self.outs {
                let f = if o.max_a == f64::NEG_INFINITY {
                    0.0
                } else {
                    (o.max_a - max_a).exp()
                };
                total += f * o.sum_e;
                total2 += f * f * o.sum_e2;
                post.merge_scaled(&o.post, f);
            }
        }
        let gate = self.recovery_distance * self.recovery_distance;
        let healthy = max_a.is_finite() && total > 0.0 && total.is_finite() && min_d2 <= gate;
        let lost = !healthy;
        let log_lik = max_a + total.ln() + log_const;
        fs.log_likelihood = log_lik.is_finite().then_some(log_lik);

        if lost {
            self.recover(zp);
            self.relock.reset();
            fs.recovered = true;
            fs.estimate = self.estimate;
            fs.cov = self.cov;
            fs.n_eff = self.n_eff;
            return fs;
        }
        let how = self.relock.observe(nu, s_cov, nis);
        if how != Reseed::No {
            self.relock_at(zp, &r_meas);
            self.relock.reseeded(how);
            fs.relocked = true;
            fs.estimate = self.estimate;
            fs.cov = self.cov;
            fs.n_eff = self.n_eff;
            return fs;
        }

        // Normalise: wᵢ = eᵢ · k_c with k_c = exp(max_c − max) / total.
        for (ch, o) in self.front.iter_mut().zip(&self.outs) {
            let f = if o.max_a == f64::NEG_INFINITY {
                0.0
            } else {
                (o.max_a - max_a).exp()
            };
            ch.k = f / total;
        }
        self.log_norm = max_a + total.ln();
        self.n_eff = (total * total / total2).clamp(1.0, self.n as f64);
        if let Some((m, c)) = post.finish(reference) {
            self.estimate = m;
            self.cov = c;
        }
        fs.estimate = self.estimate;
        fs.cov = self.cov;
        fs.n_eff = self.n_eff;

        // Resample when N̂_eff < N_T.
        if self.n_eff < self.n_threshold {
            self.prefix.clear();
            let mut acc = 0.0;
            for (ch, o) in self.front.iter().zip(&self.outs) {
                self.prefix.push(acc);
                acc += ch.k * o.sum_e;
            }
            let u0: f64 = sub_stream(self.base, step, 0, TAG_RESAMPLE).random();
            resample::systematic(&self.front, &mut self.back, &self.prefix, u0, self.n);
            std::mem::swap(&mut self.front, &mut self.back);
            self.log_norm = (self.n as f64).ln();
            // The weights are now uniform; `fs.n_eff` keeps the value that triggered it.
            self.n_eff = self.n as f64;
            self.resamples += 1;
            fs.resampled = true;
        }
        fs
    }

    /// R = diag(camera_sigma²) + the observation's own covariance when it is
    /// usable (finite, symmetric-ised, and R stays positive definite).
    fn measurement_cov(&self, o: &Observation) -> Mat3 {
        if let Some(c) = o.cov
            && c.iter().flatten().all(|v| v.is_finite())
            && (0..3).all(|i| c[i][i] >= 0.0)
        {
            let r = linalg::symmetrize(&linalg::add(&self.r_cam, &c));
            if linalg::inverse_spd(&r).is_some() {
                return r;
            }
        }
        self.r_cam
    }

    /// Re-initialise around the measured pose with σ = camera_sigma.
    fn recover(&mut self, z: Pose) {
        let (base, step, n, sigma) = (self.base, self.step, self.n, self.camera_sigma);
        for_each_chunk(&mut self.front, |ci, ch| {
            let mut rng = sub_stream(base, step, ci as u64, TAG_RECOVER);
            ch.sample_gaussian(&mut rng, z, sigma, n);
        });
        self.log_norm = (n as f64).ln();
        self.n_eff = n as f64;
        self.recoveries += 1;
        let (m, c) = self
            .cloud_moments(z)
            .finish(z)
            .unwrap_or((z, linalg::diag_sq(sigma)));
        self.estimate = m;
        self.cov = c;
    }

    /// Sensor resetting: re-seed the whole cloud from N(z, R).
    fn relock_at(&mut self, z: Pose, r: &Mat3) {
        let cs = self.camera_sigma;
        let l = linalg::cholesky(r).unwrap_or([
            [cs[0], 0.0, 0.0],
            [0.0, cs[1], 0.0],
            [0.0, 0.0, cs[2]],
        ]);
        let (base, step, n) = (self.base, self.step, self.n);
        for_each_chunk(&mut self.front, |ci, ch| {
            let mut rng = sub_stream(base, step, ci as u64, TAG_RELOCK);
            ch.sample_correlated(&mut rng, z, &l, n);
        });
        self.log_norm = (n as f64).ln();
        self.n_eff = n as f64;
        let (m, c) = self.cloud_moments(z).finish(z).unwrap_or((z, *r));
        self.estimate = m;
        self.cov = c;
    }

    fn cloud_moments(&self, r: Pose) -> Moments {
        let mut m = Moments::default();
        for ch in &self.front {
            m.merge_scaled(&ch.moments(r), 1.0);
        }
        m
    }

    /// Current particle poses (allocates; meant for view frames).
    pub fn particles(&self) -> Vec<Pose> {
        let mut v = Vec::with_capacity(self.n);
        for ch in &self.front {
            v.extend((0..ch.len()).map(|i| Pose::new(ch.x[i], ch.y[i], ch.th[i])));
        }
        v
    }

    /// Current normalised weights, in the order of [`Self::particles`].
    pub fn weights(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(self.n);
        for ch in &self.front {
            v.extend(ch.e.iter().map(|e| e * ch.k));
        }
        v
    }

    /// How many times the cloud was lost and re-initialised.
    pub fn recoveries(&self) -> usize {
        self.recoveries
    }

    /// How many times the cloud was re-seeded around the camera (sensor
    /// resetting): after a steady disagreement, or while tracking the camera
    /// after a declared fault.
    pub fn relocks(&self) -> usize {
        self.relock.count
    }

    /// Turn re-locking on (the default) or off.
    pub fn set_relock(&mut self, on: bool) {
        self.relock.enabled = on;
    }

    /// Tell the filter its detector has declared a fault (or that it is over, `false`):
    /// from then on it tracks the camera through a persisting disagreement (see
    /// [`crate::filter`], re-lock). Off for a new filter.
    pub fn set_fault_declared(&mut self, on: bool) {
        self.relock.fault_declared = on;
    }

    /// Whether the filter tracks the camera after a declared fault.
    pub fn fault_declared(&self) -> bool {
        self.relock.fault_declared
    }

    /// How many steps resampled.
    pub fn resamples(&self) -> usize {
        self.resamples
    }

    /// Number of particles N.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false (N ≥ 1); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The latest estimate (the prior mean before the first step).
    pub fn estimate(&self) -> Pose {
        self.estimate
    }

    /// The latest estimate's covariance.
    pub fn covariance(&self) -> Mat3 {
        self.cov
    }

    /// Distance (m) from the measured position beyond which, if no particle is
    /// closer, the cloud counts as lost and is re-initialised.
    pub fn recovery_distance(&self) -> f64 {
        self.recovery_distance
    }

    /// Set [`Self::recovery_distance`]; `f64::INFINITY` disables the distance
    /// gate (recovery then happens only when no weight is finite).
    pub fn set_recovery_distance(&mut self, metres: f64) {
        if !metres.is_nan() {
            self.recovery_distance = metres.abs();
        }
    }
}

/// Run `f` on every block, in parallel when there is more than one.
fn for_each_chunk(chunks: &mut [Chunk], f: impl Fn(usize, &mut Chunk) + Sync + Send) {
    if chunks.len() > 1 {
        chunks.par_iter_mut().enumerate().for_each(|(i, c)| f(i, c));
    } else {
        chunks.iter_mut().enumerate().for_each(|(i, c)| f(i, c));
    }
}

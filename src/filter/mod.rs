//! The particle filter — the paper's Algorithm 1 ("Modified Particle Filter").
//!
//! State xₜ = (x, y, θ) of the axle centre. The filter knows only the analytic
//! kinematic model (Eq. 1), the wheel-speed input uₜ (encoder readings, or the
//! commanded speeds — `filter.input`) and the camera's pose measurements zₜ.
//!
//! Per step (Eq. 9 approximated by Eq. 10):
//! 1. **Propagate** every particle with Eq. 1 over `dt`, driven by
//!    uₜ + N(0, σ_u²) per wheel per particle (`filter.wheel_speed_noise`). The
//!    importance distribution q is this transition, so by Eq. 11 the weight
//!    update is the likelihood alone (the classical particle filter).
//! 2. Record the **prediction** before the update: mean/covariance of the
//!    propagated particles under w_{t−1} (the predicted measurement, as the
//!    camera measures the pose directly), the innovation νₜ = zₜ − ẑₜ (θ
//!    wrapped), S = P⁻ + R, NIS = νᵀS⁻¹ν, and the log predictive likelihood
//!    log p̂(zₜ | z_{1:t−1}) = log Σᵢ w_{t−1}ⁱ p(zₜ | xₜⁱ).
//! 3. **Weight** by the camera likelihood p(z | x) = N(z; x, R),
//!    R = diag(`filter.camera_sigma`²) (+ the perception's own covariance when it
//!    gives one), θ residual wrapped; in log space, normalised by log-sum-exp.
//! 4. **N̂_eff** = 1 / Σ wᵢ² (Eq. 13); if N̂_eff < N_T = `resample_threshold`·N,
//!    **resample** systematically (Arulampalam et al. 2002, Algorithm 2).
//!
//! The prior p(x₀) is N(start, diag(`filter.prior_sigma`²)). With no
//! measurement the step only predicts (weights unchanged).
//!
//! **Recovery.** In the paper's linear-space arithmetic all weights underflow
//! to zero once the measurement is ≳ 38 σ from every particle and Algorithm 1
//! breaks (0/0). Here the weights live in log space and never underflow, so the
//! filter keeps the best particles instead; it gives the cloud up only when it
//! is plainly lost — no finite weight (non-finite particles), or the nearest
//! particle more than [`ParticleFilter::recovery_distance`] (default
//! [`DEFAULT_RECOVERY_DISTANCE`] = 5 m) from the measured position. It then
//! re-initialises around the measurement with σ = `camera_sigma`, and counts
//! it ([`ParticleFilter::recoveries`]). The distance gate is deliberately
//! larger than the paper's 2 m error threshold, so that detector still sees
//! the error grow during a slip.
//!
//! **Re-lock** (sensor-resetting localisation, Lenser & Veloso 2000; `relock.rs`).
//! Inside the recovery gate the cloud can still lose the robot: a slip moves the body
//! away from where the encoders say (and turns it), the best particles lag behind, and
//! with a sub-millimetre camera the cloud never catches up (NIS 10⁵ every step). So the
//! filter re-seeds the whole cloud from N(zₜ, R) after [`RELOCK_STEPS`] consecutive
//! measured steps with NIS > [`RELOCK_NIS`] (the χ²₃ quantile at 10⁻⁹), when either
//! - *the disagreement is steady*: the change of the innovation is within noise both from
//!   the previous step, (νₜ − νₜ₋₁)ᵀ(Sₜ + Sₜ₋₁)⁻¹(νₜ − νₜ₋₁) < [`STEADY_INCREMENT`], and
//!   over the last [`STEADY_STEPS`] measured steps, (νₜ − νₜ₋ₖ)ᵀ(Sₜ + Sₜ₋ₖ)⁻¹(νₜ − νₜ₋ₖ) <
//!   [`STEADY_WINDOW`]. While a fault lasts the increments are large and the filter does
//!   not re-lock — so the error keeps growing and an error-threshold detector (the
//!   paper's) still sees it; a cloud off only in position re-locks a few steps after the
//!   fault. A cloud off in *heading* drifts further every step and never passes this
//!   test (the paper's detector fires on that drift); or
//! - *a fault has been declared* ([`ParticleFilter::set_fault_declared`], set by the step
//!   loop on its detector's alarm): then the filter leans on the camera and re-seeds on
//!   every measured step while the disagreement persists — a wheel blocked by a wall or
//!   still sliding, or a heading offset, makes the encoder-driven prediction wrong for as
//!   long as it lasts.
//!
//! ν, S, NIS and the likelihood reported for a re-seed step are those before the re-seed
//! ([`FilterStep::relocked`] marks it; [`ParticleFilter::relocks`] counts them), so the
//! detector always sees the disagreement first.
//!
//! **Parallelism and determinism.** Particles live in fixed blocks of
//! [`BLOCK`] in structure-of-arrays layout; each block draws from its own
//! RNG stream derived from (seed, step, block) and partial sums are merged in
//! block order, so outputs are bit-identical for any rayon thread count.
//! Blocks run on the current rayon pool (`ThreadPool::install` to choose one).
//! The block kernel is one pass over groups of 8 particles (propagate, prediction
//! moments and log weights) plus one for the weights and posterior moments, in
//! three versions chosen at run time: the portable loops compiled for AVX-512 and
//! for baseline x86-64, and AVX2 intrinsics (`avx2`); every version does the same
//! IEEE operations in the same order (no FMA contraction, a fixed lane count), so
//! outputs do not depend on the CPU either (tested).
//!
//! **Numerics.** Eq. 1 is integrated exactly (the arc of
//! [`crate::model::DiffDrive::propagate`]) with sin θ/cos θ carried per
//! particle and a Taylor series for the turn, so a step costs no
//! transcendental calls per particle apart from one `exp` for the weight,
//! which is the filter's own (`normal::exp_nonpos`, plain IEEE arithmetic, so
//! the per-particle values do not depend on the platform's `exp`; a few
//! per-step scalars still use std's `ln`/`exp`). Outputs are bit-identical for
//! a seed and any thread count. The wheel noise comes from a ziggurat that draws two normals per
//! 64-bit random number. Non-finite inputs never reach the particles: a non-finite wheel speed is
//! taken as 0 rad/s and a non-finite measurement as no measurement.

#[cfg(target_arch = "x86_64")]
mod avx2;
mod chunk;
mod linalg;
mod moments;
mod normal;
mod pf;
mod relock;
mod resample;

pub use linalg::Mat3;
pub use pf::{DEFAULT_RECOVERY_DISTANCE, ParticleFilter};
pub use relock::{RELOCK_NIS, RELOCK_STEPS, STEADY_INCREMENT, STEADY_STEPS, STEADY_WINDOW};

use crate::model::Pose;

/// Particles per block (fixed: it defines the RNG streams).
pub const BLOCK: usize = chunk::CHUNK;

/// A camera pose measurement, as the filter consumes it.
#[derive(Clone, Copy, Debug)]
pub struct Observation {
    /// Measured pose of the axle centre (θ in radians, any range).
    pub pose: Pose,
    /// The perception's own covariance of `pose`, if it has one. When present,
    /// finite and positive semi-definite it is *added* to
    /// diag(`camera_sigma`²) to form R; otherwise it is ignored.
    pub cov: Option<[[f64; 3]; 3]>,
}

impl Observation {
    /// A measurement without its own covariance.
    pub fn new(pose: Pose) -> Self {
        Self { pose, cov: None }
    }
}

/// Everything one filter step exposes.
#[derive(Clone, Debug)]
pub struct FilterStep {
    /// 1-based index of this step.
    pub step: u64,
    /// Posterior mean (circular mean for θ), before any resampling.
    pub estimate: Pose,
    /// Posterior covariance (x, y, θ).
    pub cov: Mat3,
    /// N̂_eff (Eq. 13) after the weight update, before resampling; in [1, N].
    pub n_eff: f64,
    /// Whether the particles were resampled this step.
    pub resampled: bool,
    /// Whether the cloud was lost and re-initialised around the measurement.
    pub recovered: bool,
    /// Whether the cloud was re-seeded around the measurement after a steady
    /// disagreement (sensor resetting). ν, S, NIS and the likelihood of this
    /// step are those of the cloud *before* the re-seed.
    pub relocked: bool,
    /// Predicted measurement: mean of the propagated particles under w_{t−1}.
    pub predicted: Pose,
    /// Covariance P⁻ of the propagated particles (without camera noise).
    pub predicted_cov: Mat3,
    /// ν = z − predicted (θ wrapped); `None` without a measurement.
    pub innovation: Option<[f64; 3]>,
    /// S = P⁻ + R, the innovation covariance.
    pub innovation_cov: Option<Mat3>,
    /// NIS = νᵀ S⁻¹ ν.
    pub nis: Option<f64>,
    /// log p̂(z_t | z_{1:t−1}) = log Σᵢ w_{t−1}ⁱ N(z_t; x_tⁱ, R).
    pub log_likelihood: Option<f64>,
    /// The wheel speeds [left, right] that drove Eq. 1 this step (after sanitising).
    pub u: [f64; 2],
    /// ν expressed per wheel: ground distance each wheel [left, right] really
    /// travelled minus what the prediction assumed, m — ν along the predicted
    /// heading ∓ L·ν_θ. Negative along the wheel's spin = the wheel moved the
    /// body less than its encoder says.
    pub wheel_innovation: Option<[f64; 2]>,
    /// ν across the predicted heading (left positive), m: a violation of the
    /// no-lateral-slip constraint (Eq. 2).
    pub lateral_innovation: Option<f64>,
}

impl FilterStep {
    /// The record of a filter that has not stepped yet (at `estimate`, `cov`, `n`
    /// particles): what the robot knows while its stages wait out the camera's lag.
    pub fn before_first(estimate: Pose, cov: Mat3, n: usize) -> FilterStep {
        FilterStep {
            step: 0,
            estimate,
            cov,
            n_eff: n as f64,
            resampled: false,
            recovered: false,
            relocked: false,
            predicted: estimate,
            predicted_cov: cov,
            innovation: None,
            innovation_cov: None,
            nis: None,
            log_likelihood: None,
            u: [0.0; 2],
            wheel_innovation: None,
            lateral_innovation: None,
        }
    }
}

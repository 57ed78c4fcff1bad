//! Densities the hypotheses score their residuals with (`libm` log/exp, so a diagnosis is
//! the same on every machine).
//!
//! A *tight* channel is what a hypothesis predicts: Gaussian with the channel's calibrated σ,
//! mixed with a 1 % outlier component 20σ wide (a single bad camera frame must not decide a
//! diagnosis). A *diffuse* channel is one the hypothesis does not constrain (the body under a
//! wheel on ice; the torque of a wheel whose load is unknown): a zero-mean Gaussian as wide
//! as the signal's physical range. Comparing the two is Occam's razor in Bayesian form: a
//! hypothesis that leaves a channel free pays log(σ_diffuse/σ) on every step that the channel
//! behaves nominally, and wins once the channel's residual is many σ from every tight
//! prediction.

use std::f64::consts::PI;

/// Outlier fraction and width (in σ) of the tight density.
const OUTLIER: f64 = 0.01;
const OUTLIER_WIDTH: f64 = 20.0;
/// Diffuse widths as fractions of the robot's range: kinematic channels (of max wheel speed,
/// [`Physics::diffuse_kin`](super::signals::Physics::diffuse_kin); 6 rad/s at the default
/// 12) and torque (of max torque). A fixed width in rad/s would not be "the physical range"
/// on a faster robot: at 24 rad/s a free wheel's residual of 18 rad/s sat 3 widths out, and
/// the diffuse density lost to the tight one's outlier component, so nominal kept winning.
pub const DIFFUSE_KIN: f64 = 0.5;
pub const DIFFUSE_TORQUE: f64 = 0.4;

fn ln_gauss(x: f64, s: f64) -> f64 {
    -0.5 * (x / s) * (x / s) - libm::log(s) - 0.5 * libm::log(2.0 * PI)
}

/// log density of residual `x` under a tight prediction of σ `s`.
pub fn tight(x: f64, s: f64) -> f64 {
    if !x.is_finite() {
        return ln_gauss(0.0, s * OUTLIER_WIDTH) + libm::log(OUTLIER) - 50.0;
    }
    let a = libm::log(1.0 - OUTLIER) + ln_gauss(x, s);
    let b = libm::log(OUTLIER) + ln_gauss(x, s * OUTLIER_WIDTH);
    let m = a.max(b);
    m + libm::log(libm::exp(a - m) + libm::exp(b - m))
}

/// log density of residual `x` under a diffuse channel of width `s`.
pub fn diffuse(x: f64, s: f64) -> f64 {
    if x.is_finite() {
        ln_gauss(x, s)
    } else {
        ln_gauss(0.0, s) - 50.0
    }
}

/// log Σ exp(v) − log n (a uniform mixture over a parameter grid).
pub fn log_mean_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + libm::log(v.iter().map(|x| libm::exp(x - m)).sum::<f64>() / v.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tight_beats_diffuse_near_zero_and_loses_far_out() {
        assert!(tight(0.1, 0.1) > diffuse(0.1, 6.0));
        assert!(tight(3.0, 0.1) < diffuse(3.0, 6.0));
        // The outlier component bounds the penalty of one wild value.
        assert!(tight(100.0, 0.1) > ln_gauss(100.0, 0.1));
        assert!((log_mean_exp(&[0.0, 0.0]) - 0.0).abs() < 1e-12);
    }
}

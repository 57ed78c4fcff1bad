//! Hypothesis *actuator* on one wheel (or both, at one gain): a weak motor delivers `g·τ` of the commanded torque τ
//! (g unknown: a uniform grid [`GRID`], marginalised). The wheels still grip and the encoders
//! read true, so the body moves exactly as the encoders say (kinematic channel as nominal);
//! the loop's torque command is 1/g times what the measured accelerations need — effort high,
//! saturating, while the wheel lags its command.

use super::nominal::grip_loop;
use super::signals::{Channels, Physics};
use super::track::TrackStep;

/// Torque gains of a weak motor considered.
pub const GRID: &[f64] = &[0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6];

/// Step log-likelihood with torque gain `g` on wheel `i` (2: both wheels at gain g); `kin`
/// is the nominal pose track's.
pub fn loglik(c: &Channels, ph: &Physics, i: usize, g: f64, kin: &TrackStep) -> f64 {
    let mut gain = [1.0; 2];
    for (k, v) in gain.iter_mut().enumerate() {
        if i == k || i == 2 {
            *v = g;
        }
    }
    kin.ll + grip_loop(c, ph, [1.0; 2], gain)
}

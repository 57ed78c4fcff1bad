//! Hypothesis *nominal*: wheels grip, motors deliver what the loop asks, encoders read true.
//!
//! Kinematic channel: the body moves as the encoder readings say, with no lateral speed
//! (Eq. 1–2): the camera poses are scored by a pose track on that model ([`super::track`]). Wheel-loop channel: each motor's torque command equals the
//! grip torque τ̂ that the encoder-measured accelerations need ([`Physics::grip_torques`]).

use super::score::tight;
use super::signals::{Channels, Physics};
use super::track::TrackStep;

/// The grip models' wheel-loop log-likelihood: both torque residuals tight (σ of a motor
/// delivering `torque_gain` of its command, [`Loop::sigma_at`]).
///
/// [`Loop::sigma_at`]: super::signals::Loop::sigma_at
pub fn grip_loop(c: &Channels, ph: &Physics, enc_gain: [f64; 2], torque_gain: [f64; 2]) -> f64 {
    match (
        grip_loop_residual(c, ph, enc_gain, torque_gain),
        c.wheel_loop,
    ) {
        (Some(r), Some(l)) => {
            tight(r[0], l.sigma_at(torque_gain[0])) + tight(r[1], l.sigma_at(torque_gain[1]))
        }
        _ => 0.0,
    }
}

/// Torque residuals `gain·τ_cmd − τ̂` of the grip model, wheel speeds scaled by `1/enc_gain`.
pub fn grip_loop_residual(
    c: &Channels,
    ph: &Physics,
    enc_gain: [f64; 2],
    torque_gain: [f64; 2],
) -> Option<[f64; 2]> {
    c.wheel_loop.map(|lp| {
        let w = [lp.w[0] / enc_gain[0], lp.w[1] / enc_gain[1]];
        let a = [lp.acc[0] / enc_gain[0], lp.acc[1] / enc_gain[1]];
        let need = ph.grip_torques(w, a);
        [0, 1].map(|i| torque_gain[i] * lp.tau[i] - need[i])
    })
}

/// Step log-likelihood of *nominal*; `kin` is its pose track's step.
pub fn loglik(c: &Channels, ph: &Physics, kin: &TrackStep) -> f64 {
    kin.ll + grip_loop(c, ph, [1.0; 2], [1.0; 2])
}

/// The nominal wheel-loop residual as a χ²(2) statistic, for the detector's loop test.
pub fn loop_nis(c: &Channels, ph: &Physics) -> Option<f64> {
    let r = grip_loop_residual(c, ph, [1.0; 2], [1.0; 2])?;
    let s = c.wheel_loop?.sigma;
    Some((r[0] / s).powi(2) + (r[1] / s).powi(2))
}

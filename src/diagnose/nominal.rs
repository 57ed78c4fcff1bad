//! Hypothesis *nominal*: wheels grip, motors deliver what the loop asks, encoders read true.
//!
//! Kinematic channel: the body's ground speed at each wheel equals the encoder reading and the
//! lateral speed is zero (Eq. 1–2). Wheel-loop channel: each motor's torque command equals the
//! grip torque τ̂ that the encoder-measured accelerations need ([`Physics::grip_torques`]).

use super::score::tight;
use super::signals::{Channels, Physics};

/// Shared by the grip hypotheses: kinematic log-likelihood when wheel speeds `truth` (rad/s)
/// move the body; `None` entries leave that wheel's channel to the caller.
pub fn grip_kin(c: &Channels, truth: [f64; 2]) -> f64 {
    c.kin.map_or(0.0, |k| {
        tight(k.body[0] - truth[0], k.sigma[0])
            + tight(k.body[1] - truth[1], k.sigma[1])
            + tight(k.lat, k.sigma_lat)
    })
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

/// Step log-likelihood of *nominal*.
pub fn loglik(c: &Channels, ph: &Physics) -> f64 {
    let kin = c.kin.map_or(0.0, |k| grip_kin(c, k.enc));
    let lp = match (grip_loop_residual(c, ph, [1.0; 2], [1.0; 2]), c.wheel_loop) {
        (Some(r), Some(l)) => tight(r[0], l.sigma) + tight(r[1], l.sigma),
        _ => 0.0,
    };
    kin + lp
}

/// The nominal wheel-loop residual as a χ²(2) statistic, for the detector's loop test.
pub fn loop_nis(c: &Channels, ph: &Physics) -> Option<f64> {
    let r = grip_loop_residual(c, ph, [1.0; 2], [1.0; 2])?;
    let s = c.wheel_loop?.sigma;
    Some((r[0] / s).powi(2) + (r[1] / s).powi(2))
}

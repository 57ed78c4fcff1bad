//! Hypothesis *slip* on the left, right or both wheels: the floor under the wheel(s) has lost
//! its grip (friction μ unknown, grid [`GRID`]). A slipping wheel spins almost freely: its
//! encoder follows the command with little effort — the loop's torque is what the wheel's own
//! inertia, rolling resistance and the remaining μN need ([`Physics::free_torque`]) — while
//! the body no longer follows it (its kinematic channel is diffuse). With one wheel slipping
//! the other still grips: the body's speed at that wheel equals its encoder and the axle's
//! lateral speed stays zero (the gripping tyre holds every point of the axle line), but its
//! load is unknown (its torque channel is diffuse). With both slipping nothing holds the body:
//! kinematic and lateral channels are diffuse, both torque channels are free wheels.

use super::score::{DIFFUSE_KIN, DIFFUSE_TORQUE, diffuse, tight};
use super::signals::{Channels, Physics};

/// Floor friction under a slipping wheel considered.
pub const GRID: &[f64] = &[0.0, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2];

/// Which wheels slip: `[left, right]`.
pub fn loglik(c: &Channels, ph: &Physics, slipping: [bool; 2], mu: f64) -> f64 {
    let both = slipping[0] && slipping[1];
    let mut ll = 0.0;
    if let Some(k) = c.kin {
        for (i, &free) in slipping.iter().enumerate() {
            let r = k.body[i] - k.enc[i];
            ll += if free {
                diffuse(r, DIFFUSE_KIN)
            } else {
                tight(r, k.sigma[i])
            };
        }
        ll += if both {
            diffuse(k.lat, DIFFUSE_KIN)
        } else {
            tight(k.lat, k.sigma_lat)
        };
    }
    if let Some(lp) = c.wheel_loop {
        for (i, &free) in slipping.iter().enumerate() {
            ll += if free {
                // The tyre slides forward when the wheel outruns the body.
                let slip = c.kin.map_or(0.0, |k| ph.r * (k.enc[i] - k.body[i]));
                let need = ph.free_torque(lp.w[i], lp.acc[i], mu, slip);
                tight(lp.tau[i] - need, lp.sigma)
            } else {
                diffuse(lp.tau[i], DIFFUSE_TORQUE * ph.max_torque)
            };
        }
    }
    ll
}

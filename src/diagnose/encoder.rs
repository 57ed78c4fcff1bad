//! Hypothesis *encoder* on one wheel: its encoder reads `g` times the true spin (g unknown,
//! grid [`GRID`] over- and under-reading). The wheel grips and its motor is sound, but the
//! loop drives the *sensed* speed to the command, so the true wheel turns at enc/g: the body
//! moves as enc/g implies (kinematic channel with the corrected speed), and the effort is the
//! normal grip torque of the true, slower motion (wheel-loop channel with speeds and
//! accelerations divided by g).

use super::nominal::{grip_kin, grip_loop_residual};
use super::score::tight;
use super::signals::{Channels, Physics};

/// Encoder gains considered (1 excluded: that is nominal).
pub const GRID: &[f64] = &[
    0.5, 0.6, 0.7, 0.8, 0.9, 1.15, 1.25, 1.3, 1.35, 1.4, 1.45, 1.5, 1.55, 1.6, 1.7, 1.8, 2.0,
];

/// Step log-likelihood with encoder gain `g` on wheel `i`.
pub fn loglik(c: &Channels, ph: &Physics, i: usize, g: f64) -> f64 {
    let mut eg = [1.0; 2];
    eg[i] = g;
    let kin = c
        .kin
        .map_or(0.0, |k| grip_kin(c, [k.enc[0] / eg[0], k.enc[1] / eg[1]]));
    let lp = match (grip_loop_residual(c, ph, eg, [1.0; 2]), c.wheel_loop) {
        (Some(r), Some(l)) => tight(r[0], l.sigma) + tight(r[1], l.sigma),
        _ => 0.0,
    };
    kin + lp
}

//! Hypothesis *encoder* on one wheel: its encoder reads `g` times the true spin (g unknown,
//! grid [`GRID`] over- and under-reading). The wheel grips and its motor is sound, but the
//! loop drives the *sensed* speed to the command, so the true wheel turns at enc/g: the body
//! moves as enc/g implies (kinematic channel with the corrected speed), and the effort is the
//! normal grip torque of the true, slower motion (wheel-loop channel with speeds and
//! accelerations divided by g).

use super::nominal::grip_loop;
use super::signals::{Channels, Physics};
use super::track::TrackStep;

/// Encoder gains considered (1 excluded: that is nominal).
pub const GRID: &[f64] = &[
    0.5, 0.6, 0.7, 0.8, 0.9, 1.15, 1.25, 1.3, 1.35, 1.4, 1.45, 1.5, 1.55, 1.6, 1.7, 1.8, 2.0,
];

/// Step log-likelihood with encoder gain `g` on wheel `i`; `kin` is the step of the pose
/// track whose wheel `i` turns at enc / g.
pub fn loglik(c: &Channels, ph: &Physics, i: usize, g: f64, kin: &TrackStep) -> f64 {
    let mut eg = [1.0; 2];
    eg[i] = g;
    kin.ll + grip_loop(c, ph, eg, [1.0; 2])
}

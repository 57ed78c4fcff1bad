//! Hypothesis *external*: something outside the robot moves it — a push, a collision, being
//! blocked — so neither the wheels' kinematics nor the motors' load model holds: every channel
//! is diffuse. It is the catch-all exogenous hypothesis: it wins only when the body's motion
//! and the efforts fit none of the structured hypotheses, and its prior is low. What tells a
//! push from a both-wheel slip (the other hypothesis that frees the body) is how hard the
//! body accelerates: on a slippery floor only friction moves it (`slip::accel_bound`), a push
//! is not so limited. Exercised by `[[fault]] kind = "push"`.

use super::score::{DIFFUSE_TORQUE, diffuse};
use super::signals::{Channels, Physics};
use super::track::TrackStep;

/// The acceleration a push may give the body, m/s² (the process noise of its pose track's
/// free states): 120 N on an 8 kg robot is 15 m/s².
pub const ACCEL: f64 = 20.0;

/// Step log-likelihood; `kin` is the step of the track whose wheel contacts and lateral
/// speed are all free.
pub fn loglik(c: &Channels, ph: &Physics, kin: &TrackStep) -> f64 {
    let lp = c.wheel_loop.map_or(0.0, |lp| {
        let s = DIFFUSE_TORQUE * ph.max_torque;
        diffuse(lp.tau[0], s) + diffuse(lp.tau[1], s)
    });
    kin.ll + lp
}

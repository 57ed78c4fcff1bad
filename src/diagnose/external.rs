//! Hypothesis *external*: something outside the robot moves it — a push, a collision, being
//! blocked — so neither the wheels' kinematics nor the motors' load model holds: every channel
//! is diffuse. It is the catch-all exogenous hypothesis: it wins only when the body's motion
//! and the efforts fit none of the structured hypotheses, and its prior is low. What tells a
//! push from a both-wheel slip (the other hypothesis that frees the body) is how hard the
//! body accelerates: on a slippery floor only friction moves it (`slip::accel_bound`), a push
//! is not so limited. Exercised by `[[fault]] kind = "push"`.

use super::score::{DIFFUSE_TORQUE, diffuse};
use super::signals::{Channels, Physics};

pub fn loglik(c: &Channels, ph: &Physics) -> f64 {
    let kin = c.kin.map_or(0.0, |k| {
        diffuse(k.body[0] - k.enc[0], ph.diffuse_kin)
            + diffuse(k.body[1] - k.enc[1], ph.diffuse_kin)
            + diffuse(k.lat, ph.diffuse_kin)
    });
    let lp = c.wheel_loop.map_or(0.0, |lp| {
        let s = DIFFUSE_TORQUE * ph.max_torque;
        diffuse(lp.tau[0], s) + diffuse(lp.tau[1], s)
    });
    kin + lp
}

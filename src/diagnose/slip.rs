//! Hypothesis *slip* on the left, right or both wheels: the floor under the wheel(s) has lost
//! its grip (friction μ unknown, grid [`GRID`]). A slipping wheel spins almost freely: its
//! encoder follows the command with little effort — the loop's torque is what the wheel's own
//! inertia, rolling resistance and the remaining μN need ([`Physics::free_torque`]) — while
//! the body no longer follows it (its kinematic channel is diffuse). With one wheel slipping
//! the other still grips: the body's speed at that wheel equals its encoder and the axle's
//! lateral speed stays zero (the gripping tyre holds every point of the axle line), but its
//! load is unknown (its torque channel is diffuse). With both slipping nothing holds the body:
//! kinematic and lateral channels are diffuse, both torque channels are free wheels, and
//! the body's acceleration is bounded by what friction μ can give it ([`accel_bound`]).

use super::score::{DIFFUSE_TORQUE, diffuse, tight};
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
                diffuse(r, ph.diffuse_kin)
            } else {
                tight(r, k.sigma[i])
            };
        }
        ll += if both {
            diffuse(k.lat, ph.diffuse_kin)
        } else {
            tight(k.lat, k.sigma_lat)
        };
        if both {
            ll += accel_bound(k.accel, ph.max_sliding_accel(mu));
        }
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

/// With both wheels sliding, only friction moves the body: its acceleration cannot exceed
/// [`Physics::max_sliding_accel`]. The factor is 1 inside that bound and falls off with the
/// excess as a tight residual of the camera's acceleration σ beyond it — what tells a slide
/// on a slippery floor from a push (or a collision), which accelerates the body harder than
/// any such floor could. Relative to the *external* hypothesis, which has no bound, this
/// gives up the bonus slip would earn inside the bound (a conservative choice).
fn accel_bound(accel: Option<([f64; 2], f64)>, a_max: f64) -> f64 {
    accel.map_or(0.0, |(a, s)| {
        let excess = (libm::hypot(a[0], a[1]) - a_max).max(0.0);
        tight(excess, s) - tight(0.0, s)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::nominal;
    use crate::diagnose::signals::Kin;
    use crate::scenario::LoadedScenario;

    /// Log Bayes factor slip_left : nominal of one kinematic step on a robot whose speeds
    /// (range, readings, σ) are all `scale` times the default's.
    fn free_wheel_evidence(scale: f64) -> f64 {
        let mut s = LoadedScenario::embedded_default().scenario;
        s.robot.max_wheel_speed *= scale;
        let ph = Physics::new(&s);
        let c = Channels {
            kin: Some(Kin {
                enc: [9.0 * scale; 2],
                body: [0.0, 9.0 * scale],
                sigma: [0.4 * scale; 2],
                lat: 0.0,
                sigma_lat: 0.3 * scale,
                accel: None,
            }),
            wheel_loop: None,
        };
        loglik(&c, &ph, [true, false], 0.0) - nominal::loglik(&c, &ph)
    }

    #[test]
    fn free_wheel_evidence_does_not_depend_on_the_speed_range() {
        // The diffuse width follows max wheel speed, so a twice-as-fast robot's slide is the
        // same evidence (a fixed 6 rad/s width made it 2.7 nats weaker per step at 24 rad/s).
        let (slow, fast) = (free_wheel_evidence(1.0), free_wheel_evidence(2.0));
        assert!(slow > 3.0, "{slow}");
        assert!((slow - fast).abs() < 1e-9, "{slow} {fast}");
    }

    #[test]
    fn acceleration_bound_is_free_inside_and_penalises_beyond() {
        assert_eq!(accel_bound(None, 0.3), 0.0);
        assert_eq!(accel_bound(Some(([0.2, 0.1], 0.1)), 0.3), 0.0);
        let near = accel_bound(Some(([0.5, 0.0], 0.1)), 0.3);
        let far = accel_bound(Some(([3.0, 0.0], 0.1)), 0.3);
        assert!(near < 0.0 && far < near, "{near} {far}");
    }
}

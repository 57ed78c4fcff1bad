//! Hypothesis *slip* on the left, right or both wheels: the floor under the wheel(s) has lost
//! its grip (friction μ unknown, grid [`GRID`]). A slipping wheel spins almost freely: its
//! encoder follows the command with little effort — the loop's torque is what the wheel's own
//! inertia, rolling resistance and the remaining μN need ([`Physics::free_torque`]) — while
//! the body no longer follows it: the pose track ([`super::track`]) has the sliding contact's
//! ground speed as a free state, which only friction and the other wheel move. With one wheel
//! slipping the other still grips: the body's speed at that wheel equals its encoder, the
//! axle's lateral speed stays zero (the gripping tyre holds every point of the axle line), and
//! that wheel's torque is what driving the body alone needs
//! ([`Physics::grip_torque_beside_free`]). With both slipping nothing holds the body: the
//! contacts and the lateral speed are free, both torque channels are free wheels, and the
//! body's acceleration is bounded by what friction μ can give it (`accel_bound`).

use super::score::tight;
use super::signals::{Channels, Physics};
use super::track::TrackStep;

/// Floor friction under a slipping wheel considered.
pub const GRID: &[f64] = &[0.0, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2];

/// Which wheels slip: `[left, right]`; `kin` is the step of the pose track whose slipping
/// wheels' contacts are free (and the axle's lateral speed, for both).
pub fn loglik(c: &Channels, ph: &Physics, slipping: [bool; 2], mu: f64, kin: &TrackStep) -> f64 {
    let both = slipping[0] && slipping[1];
    let mut ll = kin.ll;
    if both && let Some(k) = c.kin {
        ll += accel_bound(k.accel, ph.max_sliding_accel(mu));
    }
    if let Some(lp) = c.wheel_loop {
        for (i, &free) in slipping.iter().enumerate() {
            ll += if free {
                // The slip speed R (encoder − ground) from the track's contact offset δ.
                let (d, sd) = kin.delta[i];
                let slip = if sd > 0.0 {
                    (-ph.r * d, ph.r * sd)
                } else {
                    (0.0, ph.r * ph.diffuse_kin)
                };
                free_wheel_torque(c, ph, i, mu, slip)
            } else {
                let (need, sd) = ph.grip_torque_beside_free(lp.w[i], lp.acc[i], mu);
                tight(lp.tau[i] - need, lp.sigma.hypot(sd))
            };
        }
    }
    ll
}

/// Gauss–Hermite rule (9 points, probabilists' weight, normalised; the non-negative half) for
/// the unknown slip speed of a free wheel.
const GH_X: [f64; 5] = [
    0.0,
    1.023255663789133,
    2.07684797867783,
    3.20542900285647,
    4.512745863399783,
];
const GH_W: [f64; 5] = [
    4.063492063492063e-1,
    2.440975028949395e-1,
    4.991640676521782e-2,
    2.789141321231769e-3,
    2.234584400774661e-5,
];

/// Torque channel of a free wheel `i`. The tyre's force μN·tanh(s/s₀) pulls against the slip
/// speed s = R (encoder − body) — the wheel outrunning the body or lagging it. The camera
/// knows s only to R·σ of the kinematic channel, which on a coarse camera (a few cm/s) is far
/// wider than s₀ = 5 cm/s: the force's *sign* is then unknown, and taking it from the noisy
/// mean (as a point estimate would) scores a braking wheel on a low-μ floor against a force
/// of the wrong sign half the time. So the likelihood is marginalised over s ~ N(ŝ, σ_s²)
/// by Gauss–Hermite quadrature; `slip` = (ŝ, σ_s), m/s, from the pose track's posterior
/// (before its first pose, the diffuse kinematic width).
fn free_wheel_torque(c: &Channels, ph: &Physics, i: usize, mu: f64, slip: (f64, f64)) -> f64 {
    let Some(lp) = c.wheel_loop else {
        return 0.0;
    };
    let (mean, sd) = slip;
    let term = |x: f64, w: f64| {
        let need = ph.free_torque(lp.w[i], lp.acc[i], mu, mean + sd * x);
        libm::log(w) + tight(lp.tau[i] - need, lp.sigma)
    };
    let mut terms = [0.0; 9];
    terms[0] = term(0.0, GH_W[0]);
    for k in 1..5 {
        terms[2 * k - 1] = term(GH_X[k], GH_W[k]);
        terms[2 * k] = term(-GH_X[k], GH_W[k]);
    }
    let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    m + libm::log(terms.iter().map(|t| libm::exp(t - m)).sum::<f64>())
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
    use crate::scenario::LoadedScenario;

    #[test]
    fn a_coarse_camera_leaves_the_tyre_force_sign_open() {
        // A wheel braking on μ = 0.05 needs its torque to pull against a negative slip; the
        // camera's noisy mean says the slip is slightly positive.
        let s = LoadedScenario::embedded_default().scenario;
        let ph = Physics::new(&s);
        let mu = 0.05;
        let tau = ph.free_torque(2.0, -20.0, mu, -0.2);
        let c = Channels {
            kin: None,
            wheel_loop: Some(crate::diagnose::signals::Loop {
                w: [2.0; 2],
                acc: [-20.0; 2],
                tau: [tau; 2],
                sigma: 0.015,
                floor: 0.015,
                transient: 0.0,
            }),
        };
        // The track's slip speed: encoder 2 rad/s over a body at rest, +10 cm/s, σ in rad/s.
        let ll = |sigma: f64| free_wheel_torque(&c, &ph, 0, mu, (0.1, ph.r * sigma));
        // Mean slip +10 cm/s. At σ = 0.3 rad/s (1.5 cm/s) its sign is sure, and wrong: the
        // force misfits by 12 σ (down to the outlier floor). At σ = 3 rad/s (15 cm/s) a
        // quarter of its mass is on the right side.
        let best = tight(0.0, 0.015);
        assert!(ll(0.3) < best - 7.0, "{}", ll(0.3));
        assert!(ll(3.0) > best - 2.5, "{}", ll(3.0));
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

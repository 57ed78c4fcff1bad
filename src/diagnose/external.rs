//! Hypothesis *external*: something outside the robot moves it — a push, a collision, being
//! blocked — so neither the wheels' kinematics nor the motors' load model holds: every channel
//! is diffuse. It is the catch-all exogenous hypothesis: it wins only when the body's motion
//! and the efforts fit none of the structured hypotheses, and its prior is low. What tells a
//! push from a both-wheel slip (the other hypothesis that frees the body) is how hard the
//! body accelerates: on a slippery floor only friction moves it (`slip::accel_bound`), a push
//! is not so limited. Exercised by `[[fault]] kind = "push"`.

use super::nominal::grip_loop_residual;
use super::score::{DIFFUSE_TORQUE, diffuse, tight};
use super::signals::{Channels, Physics};
use super::track::TrackStep;

/// Probability per step after the alarm that the push is over: 0.3, a mean of 0.3 s (a push
/// lasts a fraction of a second; a weak motor or a bad encoder persists, [`FAULT_END`]).
///
/// [`FAULT_END`]: super::FAULT_END
pub const END: f64 = 0.3;
/// Skid of the tyres holding a push, m/s per step at full effort ([`Model::skid`]): the
/// wheels hold a push along them by their motors working at full torque, which loads the
/// tyres to near their grip, where a tyre's slip speed grows steeply (a few cm/s at
/// the robot's tyre scale of 5 cm/s, as [`Physics::free_torque`] has it). Without it the few
/// mm the body skids under a shove stayed in the grip tracks' pose, and after the push the
/// hypotheses that can bend the body's path (an encoder gain, a free contact) took them.
///
/// [`Model::skid`]: super::track::Model::skid
/// [`Physics::free_torque`]: super::signals::Physics::free_torque
pub const SKID_SPEED: f64 = 0.05;
/// How much a push's load may change per step, as a fraction of its prior width (the force
/// is steady over a shove; the contact point and the heading move a little).
const LOAD_DRIFT: f64 = 0.05;

/// Prior σ of a push's load per wheel, N m: the most a gripping tyre passes on (R·N at
/// μ = 1; a harder push slides the robot, and the camera sees it). Not the motor's range: a
/// push the loop fights at full torque and loses loads the wheel beyond it.
fn load_width(ph: &Physics) -> f64 {
    ph.r * ph.normal
}

/// Step log-likelihood of a push that moved the body; `kin` is the step of its pose track,
/// whose wheel contacts and lateral speed are all free.
pub fn loglik(c: &Channels, ph: &Physics, kin: &TrackStep) -> f64 {
    let width = DIFFUSE_TORQUE * ph.max_torque;
    kin.ll
        + c.wheel_loop.map_or(0.0, |lp| {
            diffuse(lp.tau[0], width) + diffuse(lp.tau[1], width)
        })
}

/// A push along the wheels, held by them: the body moves as the encoders say, but for the
/// skid of tyres loaded to their grip (its pose track, `kin`, [`SKID_SPEED`]), and only the
/// motors feel it. A force F on the centre of mass loads both
/// motors as its geometry says (Eq. 5–8 in wheel coordinates): the longitudinal part
/// −F_x R/2 on each wheel alike, and with the centre of mass `com_offset` d ahead of the
/// axle the lateral part turns the body, R d F_y / (2L) more on one wheel than the other (F_y
/// up to the tyres' lateral grip, taken as the diffuse width). So the torque residuals'
/// difference is tight, and their mean is the push's load: one unknown, steady over the
/// push, tracked by [`Load`] (its predictive density `load`). A weak pair of motors is the
/// other one-parameter explanation of an equal load on both wheels (a gain, not an offset);
/// how long it lasts ([`END`]) and how it scales with the command tell them apart.
pub fn loglik_along_the_wheels(c: &Channels, ph: &Physics, kin: &TrackStep, load: f64) -> f64 {
    let width = DIFFUSE_TORQUE * ph.max_torque;
    let lp = match (grip_loop_residual(c, ph, [1.0; 2], [1.0; 2]), c.wheel_loop) {
        (Some(r), Some(lp)) => {
            let turn = ph.com_offset.abs() / ph.l * width;
            // (r_l, r_r) → (mean, difference) has unit Jacobian.
            load + tight(r[1] - r[0], (2.0 * lp.sigma * lp.sigma).sqrt().hypot(turn))
        }
        _ => 0.0,
    };
    kin.ll + lp
}

/// The load of a push along the wheels (torque per wheel, N m): a scalar Kalman filter on
/// the mean of the two wheels' torque residuals, from N(0, width²) at the push's onset
/// (mixed in as the pose tracks are, [`super::track`]).
#[derive(Debug, Clone, Copy)]
pub struct Load {
    mean: f64,
    var: f64,
}

impl Load {
    pub fn new(ph: &Physics) -> Self {
        let w = load_width(ph);
        Self {
            mean: 0.0,
            var: w * w,
        }
    }

    /// Mix in a push starting now with weight `w_new`.
    pub fn mix(&mut self, ph: &Physics, w_new: f64) {
        let fresh = Self::new(ph);
        let w = 1.0 - w_new;
        let mean = w * self.mean;
        self.var = w * (self.var + (self.mean - mean).powi(2)) + w_new * (fresh.var + mean * mean);
        self.mean = mean;
    }

    /// The predictive log density of this step's mean torque residual, then the update.
    pub fn step(&mut self, c: &Channels, ph: &Physics) -> f64 {
        let (Some(r), Some(lp)) = (grip_loop_residual(c, ph, [1.0; 2], [1.0; 2]), c.wheel_loop)
        else {
            return 0.0;
        };
        let m = 0.5 * (r[0] + r[1]);
        let q = LOAD_DRIFT * load_width(ph);
        self.var += q * q;
        let noise = 0.5 * lp.sigma * lp.sigma;
        let ll = tight(m - self.mean, (self.var + noise).sqrt());
        let k = self.var / (self.var + noise);
        self.mean += k * (m - self.mean);
        self.var *= 1.0 - k;
        ll
    }
}

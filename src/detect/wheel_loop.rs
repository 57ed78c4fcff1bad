//! The wheel-loop residual test: Page's CUSUM on the nominal wheel-loop statistic of the
//! diagnosis bank (`diagnose::nominal::loop_nis`: the motors' torque commands against the
//! torque the encoder-measured motion needs, χ²(2) under no fault), run beside the camera
//! NIS/CUSUM. It is what detects a weak motor under an encoder-driven filter: the body then
//! moves exactly as the encoders say, so the camera test cannot see it, but the loop asks for
//! far more torque than the motion needs.
//!
//! g_t = max(0, g_{t−1} + s_t − [`DRIFT`]); alarm when g_t > [`H`]. The statistic is scaled
//! by a conservative σ (1 % of max torque, against a measured nominal RMS well below it), so
//! its nominal mean is under 1; the drift and bound were chosen on fault-free runs of the
//! default scenario (no crossing in 1000 runs; the highest nominal g is reported by the sweep
//! as part of `max_score_nominal` only for the camera test) and leave a weak motor at 30 %
//! torque in steady cruise (s ≈ 40 per step) detected within one or two steps.

/// Drift k of the loop CUSUM.
pub const DRIFT: f64 = 6.0;
/// Alarm level h.
pub const H: f64 = 60.0;

/// The loop CUSUM state.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoopCusum {
    pub g: f64,
}

impl LoopCusum {
    /// Add one statistic; returns g.
    pub fn push(&mut self, s: f64) -> f64 {
        if s.is_finite() {
            self.g = (self.g + s - DRIFT).max(0.0);
        }
        self.g
    }
}

//! The wheel-loop residual test: Page's CUSUM on the nominal wheel-loop statistic of the
//! diagnosis bank (`diagnose::nominal::loop_nis`: the motors' torque commands against the
//! torque the encoder-measured motion needs, χ²(2) under no fault), run beside the camera
//! NIS/CUSUM. It is what detects a weak motor under an encoder-driven filter: the body then
//! moves exactly as the encoders say, so the camera test cannot see it, but the loop asks for
//! far more torque than the motion needs.
//!
//! g_t = max(0, g_{t−1} + s_t − [`DRIFT`]); alarm when g_t > [`H`]. The statistic is scaled
//! by a conservative σ (1 % of max torque, plus the transient term of
//! `diagnose::signals::LOOP_TRANSIENT`), so its nominal values after the warm-up stay below
//! ~0.5 on the default scenario (measured, seed 42); drift 6 and h = 60 are far above that.
//! Measured (docs/results/diagnose.md, 1000-run sweep of maps/diagnose.toml): weak motors at 0–30 % torque
//! detected in 100 % of runs, median 5 steps from onset; no false alarm there or in the
//! fault-free runs.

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

//! Page's CUSUM on the NIS excess: gₜ = max(0, gₜ₋₁ + NISₜ − drift), alarm
//! when gₜ > h.
//!
//! Under no fault NIS ~ χ²(3) with mean 3; with drift k above that mean the
//! increments are negative on average and g stays near 0, while a fault that
//! raises the NIS mean above k makes g grow linearly until it crosses h.
//! CUSUM is the sequential test that (for a known shift) minimises detection
//! delay for a given false-alarm rate; here it accumulates evidence from
//! innovations that each would be too small for the NIS test.
//!
//! Defaults: drift k = 6 (2× the nominal mean; k = 3 exactly would make g a
//! zero-mean reflected random walk that crosses any h eventually — ~97 % of
//! 600-step χ²(3) runs cross h = 30), h = 30 (the `threshold` key). By Monte
//! Carlo on χ²(3) NIS, (k, h) = (6, 30) raises a false alarm in ~5·10⁻⁴ of
//! 600-step runs, about the same as the NIS test at 10⁻⁶ per step; a
//! persistent mean NIS of m > k is flagged after ≈ h / (m − k) steps.
//! Calibration: run fault-free scenarios, pick k a little above the nominal
//! NIS mean (robust against a mis-specified camera σ), then h for the
//! wanted run-length to false alarm; smaller h = faster, more false alarms.

/// Default drift k.
pub const DEFAULT_DRIFT: f64 = 6.0;
/// Default alarm level h.
pub const DEFAULT_H: f64 = 30.0;

/// The CUSUM state.
#[derive(Clone, Copy, Debug)]
pub struct Cusum {
    pub g: f64,
    pub drift: f64,
}

impl Cusum {
    pub fn new(drift: f64) -> Self {
        Self { g: 0.0, drift }
    }

    /// gₜ = max(0, gₜ₋₁ + NISₜ − drift).
    pub fn push(&mut self, nis: f64) -> f64 {
        self.g = (self.g + nis - self.drift).max(0.0);
        self.g
    }
}

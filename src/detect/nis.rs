//! Normalised innovation squared (NIS) test, optionally summed over a window.
//!
//! For a consistent filter the innovation νₜ = zₜ − ẑₜ is zero-mean with
//! covariance Sₜ = P⁻ₜ + R, so NISₜ = νₜᵀ Sₜ⁻¹ νₜ ~ χ²(3) (3 = dimension of the
//! pose measurement), and the sum over `window` measurements ~ χ²(3·window)
//! (innovations of an optimal filter are white). A fault that makes the body
//! move differently from Eq. 1 shows up as an innovation larger than S allows.
//!
//! Default bound: the χ²(3·window) quantile with upper-tail probability
//! `false_alarm` (default 1e-6 per step, i.e. ≈ 30.66 for window 1): a
//! consistent filter raises a false alarm on ~1 step in 10⁶.
//! Calibration: if the real camera noise is smaller than `filter.camera_sigma`
//! (the filter is conservative) the NIS runs below χ²(3) and the bound is
//! safe; if it is larger, or perception has outliers, measure the nominal NIS
//! distribution on fault-free runs and set `threshold` above its tail (or
//! raise `filter.camera_sigma`). With `filter.input = "commands"` the wheels
//! lag their commands (controller and motor dynamics), which the filter sees
//! as process noise: raise `filter.wheel_speed_noise` until the nominal NIS
//! is back near χ²(3). A longer window detects small persistent
//! discrepancies sooner in probability but responds to a sudden one a few
//! steps later.

use super::chi2;

/// Default window (steps summed).
pub const DEFAULT_WINDOW: usize = 1;
/// Default per-step false-alarm probability.
pub const DEFAULT_FALSE_ALARM: f64 = 1e-6;
/// Degrees of freedom of one pose measurement (x, y, θ).
pub const DOF: usize = 3;

/// The χ² bound for a window and false-alarm probability.
pub fn bound(window: usize, false_alarm: f64) -> f64 {
    chi2::chi2_upper_quantile((DOF * window) as f64, false_alarm)
}

/// Sum of the last `window` NIS values (a ring buffer, allocated once).
#[derive(Clone, Debug)]
pub struct NisWindow {
    buf: Vec<f64>,
    next: usize,
    filled: usize,
}

impl NisWindow {
    pub fn new(window: usize) -> Self {
        Self {
            buf: vec![0.0; window.max(1)],
            next: 0,
            filled: 0,
        }
    }

    /// Add one NIS value and return the windowed sum (summed afresh, in a
    /// fixed order, so no rounding drift builds up).
    pub fn push(&mut self, nis: f64) -> f64 {
        self.buf[self.next] = nis;
        self.next = (self.next + 1) % self.buf.len();
        self.filled = (self.filled + 1).min(self.buf.len());
        self.buf[..self.filled].iter().sum()
    }
}

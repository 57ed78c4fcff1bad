//! The paper's detector: the absolute error between the filter's estimate and
//! the camera's pose, |x̂ₜ − zₜ| (position, m), against a fixed threshold
//! (paper §IV-B: Err_Thresh = 2 m, "around 10 times the mean values under
//! normal operation").
//!
//! Calibrate it on nominal runs: take the largest nominal score and add a
//! margin (the paper uses ~10× the mean). It only fires once the estimate has
//! drifted that far from the measurements, so it is slow by design: the filter
//! follows the camera, and the error grows only as fast as the filter lags.

use crate::filter::{FilterStep, Observation};

/// Default threshold, m (the paper).
pub const DEFAULT_THRESHOLD: f64 = 2.0;

/// The statistic: distance from the estimate to the measured position. On a
/// step where the filter gave its cloud up or re-seeded it on the
/// measurement, the estimate it held *before* the update (the prediction) is
/// used, so a recovery or re-lock cannot hide the error.
pub fn score(fs: &FilterStep, z: &Observation) -> f64 {
    let est = if fs.recovered || fs.relocked {
        fs.predicted
    } else {
        fs.estimate
    };
    est.distance(&z.pose)
}

//! Wheel encoders: what the robot's proprioception reports (the filter's u_t).
//!
//! An encoder counts ticks of the *wheel* angle — it reports what the wheel does,
//! including spinning on ice, never the body motion. The reading for a control step is the
//! average speed over the step as the tick count sees it,
//! `(count(φ₁) − count(φ₀)) / dt · 2π / ticks` (ideal `(φ₁ − φ₀)/dt` when ticks = 0),
//! plus Gaussian measurement noise σ = `robot.encoder_noise` drawn from
//! `stream(seed, "encoders")` (two draws per step, always, so the stream never shifts),
//! then the encoder-fault transform ([`super::faults::sense`]).

use super::faults::{ResolvedFault, sense};
use crate::rng::Stream;
use crate::scenario::FaultKind;
use rand::RngExt;
use rand_distr::StandardNormal;
use std::f64::consts::TAU;

/// Two encoders, `[left, right]`.
#[derive(Debug, Clone)]
pub struct Encoders {
    ticks: u32,
    noise: f64,
    rng: Stream,
    /// Wheel angles at the start of the current control step.
    start_angle: [f64; 2],
    /// Last reported readings (what a stuck encoder freezes at).
    last: [f64; 2],
    hold: [Option<f64>; 2],
}

impl Encoders {
    pub fn new(ticks: u32, noise: f64, rng: Stream) -> Self {
        Self {
            ticks,
            noise: if noise.is_finite() {
                noise.max(0.0)
            } else {
                0.0
            },
            rng,
            start_angle: [0.0; 2],
            last: [0.0; 2],
            hold: [None; 2],
        }
    }

    /// Tick count of a wheel angle.
    fn count(&self, angle: f64) -> f64 {
        (angle * self.ticks as f64 / TAU).floor()
    }

    /// Quantised average speed of a wheel that turned from `a0` to `a1` in `dt`.
    pub fn quantised_speed(&self, a0: f64, a1: f64, dt: f64) -> f64 {
        if self.ticks == 0 {
            (a1 - a0) / dt
        } else {
            (self.count(a1) - self.count(a0)) / dt * TAU / self.ticks as f64
        }
    }

    /// The readings for the control step `[t0, t1)` that ends with wheel angles `angles`.
    /// An encoder fault active at any instant of the step affects its reading.
    pub fn read(
        &mut self,
        angles: [f64; 2],
        t0: f64,
        t1: f64,
        faults: &[ResolvedFault],
    ) -> [f64; 2] {
        let dt = t1 - t0;
        let mut out = [0.0; 2];
        for i in 0..2 {
            let z: f64 = self.rng.sample(StandardNormal);
            let x = self.quantised_speed(self.start_angle[i], angles[i], dt) + self.noise * z;
            let t = faults
                .iter()
                .filter(|f| f.kind == FaultKind::Encoder && f.wheel.has(i) && f.overlaps(t0, t1))
                .map(|f| f.start.max(t0))
                .next()
                .unwrap_or(t0);
            out[i] = sense(faults, i, t, x, self.last[i], &mut self.hold[i]);
            self.last[i] = out[i];
            self.start_angle[i] = angles[i];
        }
        out
    }
}

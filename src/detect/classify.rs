//! A guess at *what kind* of fault an alarm is, from the innovation pattern
//! at the alarm step (goes past the paper, which only flags a fault).
//!
//! The filter expresses the innovation ν in the robot frame of the predicted
//! pose and per wheel ([`FilterStep::wheel_innovation`]): how much further each
//! wheel's contact point really travelled than the encoders (through Eq. 1)
//! said, plus the lateral component ([`FilterStep::lateral_innovation`]).
//! A wheel's *deficit* is that difference against its direction of spin:
//! positive = the wheel moved the body less than it turned.
//!
//! - both deficits positive and comparable (the smaller ≥ half the larger) →
//!   [`FaultClass::TractionLoss`] `Both` — the body moves less than the
//!   encoders say along its heading (slip on a low-friction floor, or wheels
//!   spinning without grip);
//! - one deficit dominant → `TractionLoss` `Left`/`Right` — a one-sided slip,
//!   seen mainly as a heading innovation (the body turns towards the gripping
//!   side);
//! - lateral component more than twice the wheel components →
//!   [`FaultClass::LateralSlide`] — motion across the heading, which Eq. 2
//!   forbids (sliding down a slope, a side impact);
//! - the body moved *more* than the wheels say (or moved while they stood
//!   still) → [`FaultClass::ExcessMotion`] — pushed, sliding downhill, or an
//!   encoder under-reading;
//! - otherwise [`FaultClass::Unknown`].
//!
//! Limits (honest): it is one snapshot of an innovation that mixes the whole
//! fault history with measurement noise; an actuator fault is invisible when
//! the filter is driven by encoders (the body moves as the encoders say — it
//! appears only with `filter.input = "commands"`, then as a traction loss); a
//! wheel slip while turning can leak into the other wheel's component; and a
//! heading-only camera error would be read as a one-sided slip. It has been
//! checked only on synthetic kinematic slips (see tests/detect.rs).

use crate::filter::FilterStep;

/// Which wheel(s).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wheel {
    Left,
    Right,
    Both,
}

/// The guessed kind of fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultClass {
    /// The wheel(s) moved the body less than the encoders say (slip).
    TractionLoss { wheel: Wheel },
    /// The body moved more than, or without, the wheels.
    ExcessMotion,
    /// The body moved sideways (violating Eq. 2).
    LateralSlide,
    /// No clear pattern.
    Unknown,
}

impl FaultClass {
    /// Short human-readable label.
    pub fn label(&self) -> &'static str {
        match self {
            FaultClass::TractionLoss { wheel: Wheel::Both } => "slip/traction loss (both wheels)",
            FaultClass::TractionLoss { wheel: Wheel::Left } => "one-sided slip (left wheel)",
            FaultClass::TractionLoss {
                wheel: Wheel::Right,
            } => "one-sided slip (right wheel)",
            FaultClass::ExcessMotion => "body moved more than the wheels (pushed/downhill/encoder)",
            FaultClass::LateralSlide => "lateral slide",
            FaultClass::Unknown => "unknown",
        }
    }
}

impl std::fmt::Display for FaultClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// Wheel speeds below this (rad/s) count as "not spinning".
const STILL: f64 = 0.05;

/// Classify from one filter step; `None` when the step has no innovation.
pub fn classify(fs: &FilterStep) -> Option<FaultClass> {
    let [dl, dr] = fs.wheel_innovation?;
    let lat = fs.lateral_innovation?;
    let spin = |w: f64| if w.abs() < STILL { 0.0 } else { w.signum() };
    let def_l = -dl * spin(fs.u[0]);
    let def_r = -dr * spin(fs.u[1]);
    let mag = dl.abs().max(dr.abs());
    if !(mag.is_finite() && lat.is_finite()) {
        return Some(FaultClass::Unknown);
    }
    if lat.abs() > 2.0 * mag {
        return Some(FaultClass::LateralSlide);
    }
    let dom = def_l.max(def_r);
    if dom > 0.0 {
        let other = def_l.min(def_r);
        let wheel = if other >= 0.5 * dom {
            Wheel::Both
        } else if def_l > def_r {
            Wheel::Left
        } else {
            Wheel::Right
        };
        return Some(FaultClass::TractionLoss { wheel });
    }
    if mag > 0.0 {
        return Some(FaultClass::ExcessMotion);
    }
    Some(FaultClass::Unknown)
}

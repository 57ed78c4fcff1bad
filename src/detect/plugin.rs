//! The detector plug-in interface: what any fault detector — built in, a user's Rust type,
//! or a program in another language ([`super::external`]) — sees at each control step and
//! what it answers.
//!
//! A detector gets only what a real robot has ([`StepInput`]: its encoders, its own
//! commands and motor effort, the pose perception read from the camera frame with its
//! covariance, the particle filter's output, the wheel-loop residual of the diagnosis bank,
//! and the frame itself when it asks for it) and answers a score, an alarm and optionally
//! its own diagnosis ([`Output`]). The step loop latches the alarm: the first step a
//! detector answers `alarm = true` is the detection; after a replan the loop re-arms the
//! detector ([`FaultDetector::rearm`]) for the next fault.
//!
//! A reply's diagnosis is what the supervisor acts on (`on_fault = "replan"` replans around
//! an exogenous one and stops for an endogenous one); without one the built-in bank
//! diagnoses.
//!
//! A complete user detector, run on the embedded default scenario (an oil spill and a
//! slip fault) and scored like the built-ins ([`crate::run::run_with`]; the lower-level
//! [`crate::run::simulate_with`] takes a validated scenario and its world):
//!
//! ```
//! use slipwatch::detect::{FaultDetector, Output, StepInput};
//! use slipwatch::scenario::LoadedScenario;
//!
//! /// Alarm when the camera pose and the filter's prediction disagree by more than 5 cm
//! /// for `need` steps running, after a warm-up.
//! struct Disagreement { need: usize, run: usize, steps: usize, warmup: usize }
//!
//! impl FaultDetector for Disagreement {
//!     fn describe(&self) -> String {
//!         format!("camera vs prediction > 5 cm for {} steps", self.need)
//!     }
//!     fn step(&mut self, x: &StepInput) -> Result<Output, String> {
//!         self.steps += 1;
//!         let gap = x.measurement.map(|z| z.pose.distance(&x.filter.predicted));
//!         match gap {
//!             Some(g) if g > 0.05 => self.run += 1,
//!             Some(_) => self.run = 0,
//!             None => {} // a dropped frame holds the count
//!         }
//!         let alarm = self.steps > self.warmup && self.run >= self.need;
//!         Ok(Output { score: gap.unwrap_or(0.0), alarm, diagnosis: None })
//!     }
//!     fn rearm(&mut self, warmup: usize) -> Result<(), String> {
//!         (self.run, self.steps, self.warmup) = (0, 0, warmup);
//!         Ok(())
//!     }
//! }
//!
//! let ls = LoadedScenario::embedded_default();
//! let detector = Disagreement { need: 5, run: 0, steps: 0, warmup: 20 };
//! let data = slipwatch::run::run_with(&ls, Box::new(detector))?;
//! let s = &data.summary;
//! assert!(s.detection.is_some() && !s.false_alarm && !s.missed, "{}", s.text());
//! # Ok::<(), String>(())
//! ```
//!
//! What a detector gets is [`StepInput`] and nothing else: the simulator's ground truth
//! (true pose, velocity, delivered torque, whether a fault is active) is not in it, so a
//! detector cannot read it:
//!
//! ```compile_fail
//! use slipwatch::detect::StepInput;
//! fn cheat(x: &StepInput) -> f64 {
//!     x.true_pose.x // no such field: the true pose goes to the recorder only
//! }
//! ```

use crate::diagnose::{DiagKind, Diagnosis, WheelSide};
use crate::filter::{FilterStep, Observation};
use crate::sim::Sensed;
use serde::{Deserialize, Serialize};

/// What a detector sees at one control step.
#[derive(Debug, Clone, Copy)]
pub struct StepInput<'a> {
    /// Control step, 1-based.
    pub step: usize,
    /// The robot's own readings: time at the end of the step (s), encoders [left, right]
    /// (rad/s) and motor effort [left, right] (torque command / max torque).
    pub sensed: Sensed,
    /// The wheel speeds the robot commanded this step [left, right], rad/s.
    pub commands: [f64; 2],
    /// The pose perception read from this step's frame, with its covariance; `None` when
    /// the frame was dropped or the robot not found.
    pub measurement: Option<&'a Observation>,
    /// The particle filter's step (estimate, NIS, N_eff, innovation, …).
    pub filter: &'a FilterStep,
    /// The diagnosis bank's nominal wheel-loop residual (χ²(2) under no fault), if any.
    pub loop_nis: Option<f64>,
    /// The camera frame, when the detector asked for frames ([`FaultDetector::wants_frames`]).
    pub frame: Option<&'a image::RgbImage>,
}

impl StepInput<'_> {
    /// The measurement the filter used this step (it drops non-finite ones), with its NIS.
    pub fn used_measurement(&self) -> Option<(&Observation, f64)> {
        let z = self.measurement?;
        self.filter.innovation?;
        Some((z, self.filter.nis?))
    }
}

/// A detector's own diagnosis of the fault it flags.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UserDiagnosis {
    pub kind: DiagKind,
    #[serde(default)]
    pub wheel: Option<WheelSide>,
    /// In [0, 1].
    pub confidence: f64,
}

impl UserDiagnosis {
    /// As the summary records a diagnosis (no posterior: the detector gave none).
    pub fn to_diagnosis(self) -> Diagnosis {
        Diagnosis {
            kind: self.kind,
            wheel: self.wheel,
            exogenous: self.kind.exogenous_or_unknown(),
            confidence: self.confidence,
            posterior: Default::default(),
        }
    }
}

/// A detector's answer for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// The detector's statistic (recorded in the trace and plots).
    pub score: f64,
    /// A fault is declared. The loop latches it: only the first `true` counts.
    pub alarm: bool,
    /// What failed, according to the detector; `None` leaves it to the built-in bank.
    pub diagnosis: Option<UserDiagnosis>,
}

/// A fault detector in the step loop.
pub trait FaultDetector {
    /// One line naming the detector and its parameters (printed by `run`, drawn on plots).
    fn describe(&self) -> String;
    /// The bound the score is compared against, for plots (NaN: none).
    fn threshold(&self) -> f64 {
        f64::NAN
    }
    /// Whether [`StepInput::frame`] should carry the camera frame.
    fn wants_frames(&self) -> bool {
        false
    }
    /// One control step. An error ends the run (it names the step).
    fn step(&mut self, x: &StepInput) -> Result<Output, String>;
    /// Start afresh for the next fault after a replan, with `warmup_steps` steps of warm-up
    /// (the filter was re-seeded on the camera pose).
    fn rearm(&mut self, warmup_steps: usize) -> Result<(), String>;
    /// The run is over (`steps` control steps); release what the detector holds.
    fn finish(&mut self, steps: usize) -> Result<(), String> {
        let _ = steps;
        Ok(())
    }
}

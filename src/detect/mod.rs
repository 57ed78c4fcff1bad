//! Fault detectors: turn each [`FilterStep`] into a score and a latched alarm.
//!
//! Chosen by `detector.kind`:
//!
//! | kind | score | default bound | module |
//! |---|---|---|---|
//! | `threshold` | \|estimate − camera pose\| (m), the paper §IV-B | 2.0 m | [`threshold`] |
//! | `nis` | Σ NIS over `window` steps (default 1) | χ²(3·window) upper quantile at `false_alarm` (default 1e-6) ≈ 30.66 | [`nis`] |
//! | `cusum` | Page's CUSUM g of NIS − `drift` (default 6) | h = 30 | [`cusum`] |
//! | `external` | whatever the user's program answers | its own | [`external`] |
//!
//! `threshold` (when given) overrides the default bound of every kind. Each
//! module documents how to calibrate its parameters. Every detector, built in or a user's,
//! implements [`plugin::FaultDetector`].
//!
//! Beside the camera statistic runs the [`wheel_loop`] test (a CUSUM on the diagnosis bank's
//! nominal wheel-loop residual, fed through [`Detector::update_with_loop`]); either raises the
//! alarm. It sees what the camera cannot: a weak motor under an encoder-driven filter. It is
//! part of the built-in detectors only: an external detector is the whole detector, and
//! gets the residual in its step request to run such a test itself.
//!
//! Common rules:
//! - **Warm-up**: no alarm during the first `warmup_steps` (default 20: the filter
//!   converges from its prior and the robot starts moving in the first two seconds) calls
//!   to [`Detector::update`] (the filter is still converging from its prior);
//!   the NIS window and the CUSUM do not accumulate during warm-up.
//! - **Missing data**: a step without a measurement (or without an NIS) holds
//!   the detector's state and score — missing data never raises an alarm.
//! - **Latching**: once raised, the alarm stays raised; `first_alarm` marks the
//!   step it was raised.
//! - Out-of-range parameters (non-finite or ≤ 0 threshold, window 0,
//!   `false_alarm` outside (0, 1), negative drift) are refused by scenario validation,
//!   naming the key, before a detector is built; a key left out gets its default.

pub mod chi2;
pub mod cusum;
pub mod external;
pub mod nis;
pub mod plugin;
pub mod threshold;
pub mod wheel_loop;

pub use crate::scenario::DetectorKind;
pub use plugin::{FaultDetector, Output, StepInput, UserDiagnosis};

use crate::filter::{FilterStep, Observation};
use crate::scenario::DetectorParams;

/// Default `warmup_steps`.
pub const DEFAULT_WARMUP_STEPS: usize = 20;

/// One detector step.
#[derive(Clone, Debug)]
pub struct DetectorStep {
    /// The statistic compared against [`Detector::threshold`].
    pub score: f64,
    /// True from the first alarm on (latched).
    pub alarm: bool,
    /// True only on the step the alarm was first raised.
    pub first_alarm: bool,
    /// No measurement this step: the state and score were held.
    pub held: bool,
    /// Still inside the warm-up (alarms suppressed).
    pub warmup: bool,
    /// The wheel-loop CUSUM g ([`wheel_loop`]), 0 when not fed.
    pub loop_score: f64,
    /// The alarm was raised by the wheel-loop test (not the camera statistic).
    pub by_loop: bool,
}

#[derive(Clone, Debug)]
enum Stat {
    Threshold,
    Nis(nis::NisWindow),
    Cusum(cusum::Cusum),
}

/// A fault detector (see the module docs).
#[derive(Clone, Debug)]
pub struct Detector {
    kind: DetectorKind,
    params: DetectorParams,
    threshold: f64,
    /// `threshold` came from the parameters rather than a default.
    threshold_given: bool,
    policy: crate::scenario::OnFault,
    warmup: usize,
    window: usize,
    false_alarm: f64,
    drift: f64,
    stat: Stat,
    steps: usize,
    alarm: bool,
    score: f64,
    wheel_loop: wheel_loop::LoopCusum,
}

impl Detector {
    /// Build the detector `p.kind` with defaults filled in (see the module docs). The
    /// parameters' rules live in one place, `scenario::validate`, which every run path
    /// goes through first; here a key left out only gets its default.
    pub fn new(p: &DetectorParams) -> Self {
        let window = p.window.unwrap_or(nis::DEFAULT_WINDOW);
        let false_alarm = p.false_alarm.unwrap_or(nis::DEFAULT_FALSE_ALARM);
        let drift = p.drift.unwrap_or(cusum::DEFAULT_DRIFT);
        let (threshold, stat) = match p.kind {
            DetectorKind::Threshold => (
                p.threshold.unwrap_or(threshold::DEFAULT_THRESHOLD),
                Stat::Threshold,
            ),
            DetectorKind::Nis => (
                p.threshold.unwrap_or(f64::NAN),
                Stat::Nis(nis::NisWindow::new(window)),
            ),
            // An external detector is its own process (`external::External`); built as
            // a CUSUM here only so every kind has a statistic.
            DetectorKind::Cusum | DetectorKind::External => (
                p.threshold.unwrap_or(cusum::DEFAULT_H),
                Stat::Cusum(cusum::Cusum::new(drift)),
            ),
        };
        let threshold_given = p.threshold.is_some();
        // Only the NIS default needs computing (NaN above).
        let threshold = if threshold.is_nan() {
            nis::bound(window, false_alarm)
        } else {
            threshold
        };
        Self {
            kind: p.kind,
            params: p.clone(),
            threshold,
            threshold_given,
            policy: p.policy(),
            warmup: p.warmup_steps.unwrap_or(DEFAULT_WARMUP_STEPS),
            window,
            false_alarm,
            drift,
            stat,
            steps: 0,
            alarm: false,
            score: 0.0,
            wheel_loop: wheel_loop::LoopCusum::default(),
        }
    }

    /// Feed one filter step (and the measurement it used, if any).
    pub fn update(&mut self, fs: &FilterStep, z: Option<&Observation>) -> DetectorStep {
        self.update_with_loop(fs, z, None)
    }

    /// As [`Detector::update`], also feeding the wheel-loop statistic of this step
    /// (`diagnose::DiagStep::loop_nis`) to the [`wheel_loop`] test; either test raises the alarm.
    pub fn update_with_loop(
        &mut self,
        fs: &FilterStep,
        z: Option<&Observation>,
        loop_nis: Option<f64>,
    ) -> DetectorStep {
        self.steps += 1;
        let warmup = self.steps <= self.warmup;
        // A measurement counts only if the filter used it (it drops non-finite ones).
        let z = z.filter(|_| fs.innovation.is_some());
        let fresh = match (&mut self.stat, z, fs.nis) {
            (Stat::Threshold, Some(z), _) => Some(threshold::score(fs, z)),
            (Stat::Nis(w), Some(_), Some(nis)) => Some(if warmup { nis } else { w.push(nis) }),
            (Stat::Cusum(c), Some(_), Some(nis)) => Some(if warmup { 0.0 } else { c.push(nis) }),
            _ => None,
        };
        let held = fresh.is_none();
        if let Some(s) = fresh.filter(|s| !s.is_nan()) {
            self.score = s;
        }
        let loop_score = match loop_nis {
            Some(x) if !warmup => self.wheel_loop.push(x),
            _ => self.wheel_loop.g,
        };
        let mut first_alarm = false;
        let camera = !held && self.score > self.threshold;
        let by_loop = !camera && loop_score > wheel_loop::H;
        if !warmup && !self.alarm && (camera || by_loop) {
            self.alarm = true;
            first_alarm = true;
        }
        DetectorStep {
            score: self.score,
            alarm: self.alarm,
            first_alarm,
            held,
            warmup,
            loop_score,
            by_loop: first_alarm && by_loop,
        }
    }

    /// The bound the score is compared against.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    pub fn kind(&self) -> DetectorKind {
        self.kind
    }

    /// What the robot does once a fault is declared (`detector.on_fault`, or what `halt` means).
    pub fn policy(&self) -> crate::scenario::OnFault {
        self.policy
    }

    /// One line naming the detector and its parameters.
    pub fn describe(&self) -> String {
        let tail = format!(
            "warmup {} steps, on_fault {}; wheel-loop CUSUM (drift {}, h {}) beside it",
            self.warmup,
            self.policy.as_str(),
            wheel_loop::DRIFT,
            wheel_loop::H
        );
        match self.kind {
            DetectorKind::Threshold => format!(
                "threshold: |estimate - camera pose| > {} m; {tail}",
                self.threshold
            ),
            DetectorKind::Nis if self.threshold_given => format!(
                "nis: sum of NIS over {} step(s) > {} (given); {tail}",
                self.window, self.threshold
            ),
            DetectorKind::Nis => format!(
                "nis: sum of NIS over {} step(s) > {:.3} (chi2({}) upper quantile at false_alarm {:e}); {tail}",
                self.window,
                self.threshold,
                nis::DOF * self.window,
                self.false_alarm
            ),
            DetectorKind::Cusum | DetectorKind::External => format!(
                "cusum: g = max(0, g + NIS - {}) > h = {}; {tail}",
                self.drift, self.threshold
            ),
        }
    }
}

impl FaultDetector for Detector {
    fn describe(&self) -> String {
        Detector::describe(self)
    }

    fn threshold(&self) -> f64 {
        self.threshold
    }

    fn step(&mut self, x: &StepInput) -> Result<Output, String> {
        let ds = self.update_with_loop(x.filter, x.measurement, x.loop_nis);
        Ok(Output {
            score: ds.score,
            alarm: ds.alarm,
            diagnosis: None,
        })
    }

    fn rearm(&mut self, warmup_steps: usize) -> Result<(), String> {
        let mut p = self.params.clone();
        p.warmup_steps = Some(warmup_steps);
        *self = Detector::new(&p);
        Ok(())
    }
}

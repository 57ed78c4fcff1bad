//! `[expect]` checks: compare a run's summary with what the scenario promises.

use crate::run::Summary;
use crate::scenario::Expect;

/// One expectation that did not hold.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    pub key: &'static str,
    pub expected: String,
    pub actual: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "expect.{}: expected {}, got {}",
            self.key, self.expected, self.actual
        )
    }
}

/// Whether the run detected its fault: a detection after onset and in time (not a
/// false alarm, not later than the fault window plus 2 s).
pub fn detected(s: &Summary) -> bool {
    s.detection.is_some() && s.fault_onset_step.is_some() && !s.false_alarm && !s.missed
}

/// Every expectation of `e` that `s` breaks.
pub fn check(e: &Expect, s: &Summary) -> Vec<Failure> {
    let mut out = Vec::new();
    let mut eq = |key, want: Option<bool>, got: bool| {
        if let Some(w) = want
            && w != got
        {
            out.push(Failure {
                key,
                expected: w.to_string(),
                actual: got.to_string(),
            });
        }
    };
    eq("detected", e.detected, detected(s));
    eq("false_alarm", e.false_alarm, s.false_alarm);
    eq("goal_reached", e.goal_reached, s.goal_reached);
    eq("halted", e.halted, s.halted);
    let latency = s.detection.as_ref().and_then(|d| d.latency_steps);
    let latency_obs = s
        .detection
        .as_ref()
        .and_then(|d| d.latency_observable_steps);
    for (key, max, got) in [
        ("max_latency_steps", e.max_latency_steps, latency),
        (
            "max_latency_observable_steps",
            e.max_latency_observable_steps,
            latency_obs,
        ),
    ] {
        if let Some(m) = max {
            match got {
                Some(l) if l <= m => {}
                Some(l) => out.push(Failure {
                    key,
                    expected: format!("≤ {m} steps"),
                    actual: format!("{l} steps"),
                }),
                None => out.push(Failure {
                    key,
                    expected: format!("≤ {m} steps"),
                    actual: "no detection after onset".into(),
                }),
            }
        }
    }
    if let Some(m) = e.max_nominal_error
        && s.error.mean_nominal_m > m
    {
        out.push(Failure {
            key: "max_nominal_error",
            expected: format!("mean nominal error ≤ {m} m"),
            actual: format!("{:.4} m", s.error.mean_nominal_m),
        });
    }
    if let Some(m) = e.max_collisions
        && s.collisions > m
    {
        out.push(Failure {
            key: "max_collisions",
            expected: format!("≤ {m}"),
            actual: s.collisions.to_string(),
        });
    }
    out
}

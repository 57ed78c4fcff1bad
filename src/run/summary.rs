//! `summary.json`: the result of one run (fields listed in docs/FORMATS.md).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FaultRecord {
    pub kind: String,
    pub wheel: String,
    pub start_s: f64,
    pub end_s: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Detection {
    pub detector: String,
    pub step: usize,
    pub time_s: f64,
    /// `step − fault_onset_step`; null for a false alarm without onset.
    pub latency_steps: Option<i64>,
    pub latency_s: Option<f64>,
    /// `step − observable_step`.
    pub latency_observable_steps: Option<i64>,
    /// `latency_observable_steps · dt`, s.
    #[serde(default)]
    pub latency_observable_s: Option<f64>,
    /// The hypothesis bank's diagnosis (`crate::diagnose`), settled after the alarm.
    #[serde(default)]
    pub diagnosis: Option<crate::diagnose::Diagnosis>,
}

/// What kind of thing happened (`events` in `summary.json`).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    Detected,
    Diagnosed,
    Halted,
    Relocked,
    Replanned,
    Resumed,
    GaveUp,
    GoalReached,
}

impl EventKind {
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Detected => "detected",
            EventKind::Diagnosed => "diagnosed",
            EventKind::Halted => "halted",
            EventKind::Relocked => "relocked",
            EventKind::Replanned => "replanned",
            EventKind::Resumed => "resumed",
            EventKind::GaveUp => "gave_up",
            EventKind::GoalReached => "goal_reached",
        }
    }
}

/// One thing that happened during a run, at the end of step `step` (time `t`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Event {
    pub step: usize,
    pub t: f64,
    pub kind: EventKind,
    pub detail: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ErrorStats {
    /// Mean absolute position error of the estimate before onset, m.
    pub mean_nominal_m: f64,
    pub max_nominal_m: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    pub scenario: String,
    /// The slipwatch version that wrote it.
    #[serde(default)]
    pub version: String,
    pub seed: u64,
    pub dt: f64,
    pub steps: usize,
    pub faults: Vec<FaultRecord>,
    pub fault_onset_step: Option<usize>,
    pub observable_step: Option<usize>,
    pub detection: Option<Detection>,
    pub false_alarm: bool,
    pub missed: bool,
    pub goal_reached: bool,
    pub halted: bool,
    pub collisions: u64,
    pub error: ErrorStats,
    /// Extras.
    pub fault_end_step: Option<usize>,
    pub time_s: f64,
    pub path_length_m: f64,
    pub filter_recoveries: usize,
    pub dropped_frames: usize,
    pub frames_written: usize,
    /// The fault policy: halt | replan | continue.
    pub on_fault: String,
    /// Routes replanned around learned slip zones.
    pub replans: usize,
    pub events: Vec<Event>,
    /// A replay's fault labels and how its detection scores against them; absent from a
    /// run's summary (a run knows its faults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub labels: Option<LabelScore>,
}

/// How a replayed log's detection scores against its fault labels (`labels` in
/// `summary.json`); every verdict is null when the log has no labels.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LabelScore {
    /// Where the labels came from: `file` (`--labels`), `column` (the log's `fault`
    /// column) or `none`.
    pub source: String,
    /// Whether detection was scored (the log has labels).
    pub scored: bool,
    /// A labelled fault started and the alarm came after it, before it was missed.
    pub detected: Option<bool>,
    pub false_alarm: Option<bool>,
    pub missed: Option<bool>,
    /// The diagnosis names the labelled kind (and wheel, where the label has one); null
    /// when undetected or the labels name no kind (a `fault` column).
    pub diagnosis_right: Option<bool>,
}

impl Summary {
    /// A short human-readable result.
    pub fn text(&self) -> String {
        let mut s = format!(
            "{}: seed {}, {} steps ({:.1} s simulated)\n",
            self.scenario, self.seed, self.steps, self.time_s
        );
        for f in &self.faults {
            let on = if f.kind == "push" {
                "the body".to_string()
            } else {
                format!("{} wheel(s)", f.wheel)
            };
            s += &format!(
                "  fault    {} on {on}, {:.2}–{:.2} s\n",
                f.kind, f.start_s, f.end_s
            );
        }
        let opt = |v: Option<usize>| {
            v.map_or("none".to_string(), |k| {
                format!("step {k} ({:.1} s)", k as f64 * self.dt)
            })
        };
        s += &format!("  onset    {}\n", opt(self.fault_onset_step));
        s += &format!("  visible  {}\n", opt(self.observable_step));
        match &self.detection {
            Some(d) => {
                s += &format!(
                    "  detected step {} ({:.1} s) by {}",
                    d.step, d.time_s, d.detector
                );
                if let Some(l) = d.latency_steps {
                    s += &format!(", latency {l} steps");
                }
                if let Some(l) = d.latency_observable_steps {
                    s += &format!(" ({l} after observable)");
                }
                s += "\n";
                if let Some(g) = &d.diagnosis {
                    s += &format!("  {}\n", g.caption());
                }
            }
            None => s += "  detected no\n",
        }
        s += &format!(
            "  false alarm {}, missed {}, goal reached {}, halted {}, collisions {}\n",
            self.false_alarm, self.missed, self.goal_reached, self.halted, self.collisions
        );
        for e in &self.events {
            s += &format!(
                "  event    {:.1} s {}: {}\n",
                e.t,
                e.kind.as_str(),
                e.detail
            );
        }
        s += &format!(
            "  nominal error mean {:.4} m, max {:.4} m\n",
            self.error.mean_nominal_m, self.error.max_nominal_m
        );
        s
    }
}

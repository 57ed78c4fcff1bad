//! Fault timing from ground truth: onset, observability, detection, misses.
//!
//! docs/FORMATS.md defines these; the harness computes them from the true state
//! after the run, never from what the detector saw. Step `k` (from 1) spans
//! simulated time `[(k−1)·dt, k·dt)`; its frame is taken and its decision
//! made at `k·dt`.
//!
//! **Observable.** A fault becomes observable at the first step, from onset to the end of
//! its window plus the grace period, at which the robot's own account of its motion is
//! contradicted by more than a sensor can resolve — judged from ground truth:
//! - *the body departs from the wheels* (slip, encoder faults, pushes): dead reckoning with
//!   Eq. 1 from the encoder readings, started at the true pose at onset, departs from the true
//!   pose by one camera pixel. An over-reading encoder shows this way at once: the
//!   loop turns the wheel at reading/g, and the body follows the true wheel, not the reading.
//! - *the motor departs from its command* (actuator faults): a weak motor leaves the body
//!   moving exactly as the encoders say, so the first rule never fires; it becomes observable
//!   at the first step whose delivered motor torque, averaged over the step, falls short of
//!   the torque the wheel loop commanded by more than [`EFFORT_RESOLUTION`] of max torque on
//!   either wheel — the resolution of a motor-current reading, as a pixel is the camera's.
//!   While the loop asks for little torque (steady cruise on a strong enough weak motor)
//!   the fault is, rightly, not observable.
//!
//! **Re-locking** ([`recovery`]). A *fault window* is a maximal stretch of steps with a
//! `[[fault]]` active or a wheel on a slippery zone (`fault_active` in the trace). After
//! each window ends — or, for a window still on when the robot stopped for good, after
//! the stop — the clock runs until the estimate is within [`RECOVERED_M`] of the truth
//! *and stays there* until the next window (or the end of the run): an estimate that
//! re-locks and drifts off again has not recovered.
//!
//! **Wall contacts** ([`contacts`]), counted at the step a contact starts: a *slide*
//! starts inside a fault window (the floor carried the robot); a *stale-estimate*
//! contact starts outside every window while the estimate is more than [`STALE_M`] off
//! the truth (the controller steered by a wrong estimate); any other starts with the
//! estimate right, outside a window.

use super::trace::TraceRow;
use crate::model::{DiffDrive, Pose};

/// A detection up to this long after the fault window still counts (later, the fault is
/// missed). The run's summary and the sweep's records both judge by it.
pub const GRACE_S: f64 = 2.0;

/// What the harness records of each step for timing (ground truth and encoders).
#[derive(Debug, Clone, Copy)]
pub struct TruthStep {
    /// True pose at the end of the step.
    pub pose: Pose,
    pub encoders: [f64; 2],
    /// A `[[fault]]` was active, or a wheel stood on an active zone below nominal μ.
    pub faulty: bool,
    pub alarm: bool,
    /// Ground truth: max over the wheels of |commanded − delivered| motor torque over the
    /// step, / max torque (`SimStep::effort` − `SimStep::effort_delivered`).
    pub effort_deficit: f64,
}

/// Torque shortfall (fraction of max torque, per step) at which an actuator fault counts as
/// observable: 5 %, a motor-current reading's resolution.
pub const EFFORT_RESOLUTION: f64 = 0.05;

/// Timing of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    pub onset_step: Option<usize>,
    /// Last step of the first faulty stretch.
    pub fault_end_step: Option<usize>,
    pub observable_step: Option<usize>,
    pub detection_step: Option<usize>,
    pub false_alarm: bool,
    pub missed: bool,
}

/// Compute the timing of a run. `steps[k − 1]` is step `k`; `start` is the
/// pose before step 1; `pixel` is one camera pixel in metres; `grace` the
/// steps after the fault window within which a detection still counts (2 s).
pub fn compute(
    steps: &[TruthStep],
    start: Pose,
    model: DiffDrive,
    dt: f64,
    pixel: f64,
    grace: usize,
) -> Timing {
    let onset = steps.iter().position(|s| s.faulty).map(|i| i + 1);
    let detection = steps.iter().position(|s| s.alarm).map(|i| i + 1);
    let fault_end = onset.map(|k| {
        let run = steps[k - 1..].iter().take_while(|s| s.faulty).count();
        k + run - 1
    });
    let observable = onset.and_then(|k| {
        let last = fault_end.unwrap_or(k).saturating_add(grace);
        observable_step(steps, start, model, dt, pixel, k).filter(|&o| o <= last)
    });
    let false_alarm = match (detection, onset) {
        (Some(d), Some(o)) => d < o,
        (Some(_), None) => true,
        _ => false,
    };
    let missed = match (onset, detection) {
        (Some(_), Some(d)) if false_alarm => {
            // Alarm came early; the fault itself went undetected only if no later alarm
            // could be raised (the detector latches), so count it as not missed but false.
            let _ = d;
            false
        }
        (Some(_), Some(d)) => d > fault_end.unwrap_or(usize::MAX).saturating_add(grace),
        (Some(_), None) => true,
        (None, _) => false,
    };
    Timing {
        onset_step: onset,
        fault_end_step: fault_end,
        observable_step: observable,
        detection_step: detection,
        false_alarm,
        missed,
    }
}

/// From onset on, dead-reckon with Eq. 1 from the encoder readings,
/// starting at the true pose at onset; the first step whose true pose departs
/// from it by more than one camera pixel. The caller only counts departures up to
/// the end of the fault window plus the grace period: later, dead reckoning has
/// drifted by itself, and the fault is over.
fn observable_step(
    steps: &[TruthStep],
    start: Pose,
    model: DiffDrive,
    dt: f64,
    pixel: f64,
    onset: usize,
) -> Option<usize> {
    let mut dr = if onset >= 2 {
        steps[onset - 2].pose
    } else {
        start
    };
    for (i, s) in steps.iter().enumerate().skip(onset - 1) {
        dr = model.propagate(dr, s.encoders, dt);
        if dr.distance(&s.pose) > pixel || s.effort_deficit > EFFORT_RESOLUTION {
            return Some(i + 1);
        }
    }
    None
}

/// The estimate counts as back on the robot within this distance of the truth, m.
pub const RECOVERED_M: f64 = 0.01;
/// The target of issue 14: back within this many steps after a window.
pub const RECOVERY_TARGET_STEPS: usize = 5;
/// A contact outside a fault window with the estimate off by more than this is a
/// stale-estimate contact, m (the re-lock tolerance).
pub const STALE_M: f64 = RECOVERED_M;

/// How the estimate came back after the fault windows of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Recovery {
    /// Windows that ended (or were cut by a stop) before the run did.
    pub windows: usize,
    /// The most steps any of them took to come back (`None`: none came back).
    pub worst_steps: Option<usize>,
    /// Windows not back within [`RECOVERY_TARGET_STEPS`] (never back included).
    pub late: usize,
}

/// Re-locking after each fault window of `rows` (see the module docs); `stop` is the
/// step the robot stopped for good, if it did.
pub fn recovery(rows: &[TraceRow], stop: Option<usize>) -> Recovery {
    let windows = windows(rows);
    let mut out = Recovery::default();
    for (i, &(a, b)) in windows.iter().enumerate() {
        // Steps are 1-based: rows[k - 1] is step k.
        let from = if b < rows.len() {
            b
        } else {
            match stop.filter(|&s| s >= a && s < rows.len()) {
                Some(s) => s,
                None => continue,
            }
        };
        let until = windows.get(i + 1).map_or(rows.len(), |&(next, _)| next - 1);
        out.windows += 1;
        // The first step after `from` from which the error stays within tolerance.
        let back = (from + 1..=until)
            .rev()
            .take_while(|&k| rows[k - 1].error < RECOVERED_M)
            .last()
            .map(|k| k - from);
        match back {
            Some(n) => out.worst_steps = Some(out.worst_steps.map_or(n, |w: usize| w.max(n))),
            None => out.late += 1,
        }
        if back.is_some_and(|n| n > RECOVERY_TARGET_STEPS) {
            out.late += 1;
        }
    }
    out
}

/// Maximal stretches `(first, last)` of faulty steps (1-based).
fn windows(rows: &[TraceRow]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if !r.fault_active {
            continue;
        }
        match out.last_mut() {
            Some(w) if w.1 == i => w.1 = i + 1,
            _ => out.push((i + 1, i + 1)),
        }
    }
    out
}

/// Wall contacts of a run by cause (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Contacts {
    pub slide: usize,
    pub stale: usize,
    pub other: usize,
}

/// Classify every contact start in `rows`.
pub fn contacts(rows: &[TraceRow]) -> Contacts {
    let mut c = Contacts::default();
    let mut before = false;
    for r in rows {
        if r.in_contact && !before {
            if r.fault_active {
                c.slide += 1;
            } else if r.error > STALE_M {
                c.stale += 1;
            } else {
                c.other += 1;
            }
        }
        before = r.in_contact;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    const DD: DiffDrive = DiffDrive {
        wheel_radius: 0.05,
        half_axle: 0.15,
    };

    /// A robot driving straight at 0.5 m/s whose body stops at `stop` while encoders keep going.
    fn straight(
        n: usize,
        fault: Option<(usize, usize)>,
        alarm_at: Option<usize>,
    ) -> Vec<TruthStep> {
        let mut pose = Pose::default();
        (1..=n)
            .map(|k| {
                let faulty = fault.is_some_and(|(a, b)| k >= a && k <= b);
                // The body stops moving once the fault is on.
                if !faulty {
                    pose.x += 0.05;
                }
                TruthStep {
                    pose,
                    encoders: [10.0, 10.0],
                    faulty,
                    alarm: alarm_at.is_some_and(|a| k >= a),
                    effort_deficit: 0.0,
                }
            })
            .collect()
    }

    #[test]
    fn latency_observable_and_miss_rules() {
        let t = compute(
            &straight(100, Some((40, 60)), Some(42)),
            Pose::default(),
            DD,
            0.1,
            0.025,
            20,
        );
        assert_eq!(t.onset_step, Some(40));
        assert_eq!(t.fault_end_step, Some(60));
        // The body stops at step 40: it departs from dead reckoning by 5 cm at once.
        assert_eq!(t.observable_step, Some(40));
        assert_eq!(t.detection_step, Some(42));
        assert!(!t.false_alarm && !t.missed);

        let t = compute(
            &straight(100, Some((40, 60)), None),
            Pose::default(),
            DD,
            0.1,
            0.025,
            20,
        );
        assert!(t.missed);
        let t = compute(
            &straight(100, Some((40, 60)), Some(90)),
            Pose::default(),
            DD,
            0.1,
            0.025,
            20,
        );
        assert!(t.missed, "detected after the window plus grace");
        let t = compute(
            &straight(100, Some((40, 60)), Some(10)),
            Pose::default(),
            DD,
            0.1,
            0.025,
            20,
        );
        assert!(t.false_alarm && !t.missed);
        let t = compute(
            &straight(100, None, Some(10)),
            Pose::default(),
            DD,
            0.1,
            0.025,
            20,
        );
        assert!(t.false_alarm);
        assert_eq!(t.onset_step, None);
        assert_eq!(t.observable_step, None);
    }

    #[test]
    fn fault_that_matches_the_encoders_is_never_observable() {
        // Faulty flag on but the body moves exactly as the encoders say.
        let mut steps = straight(50, None, None);
        for s in &mut steps[20..30] {
            s.faulty = true;
        }
        let t = compute(&steps, Pose::default(), DD, 0.1, 0.025, 20);
        assert_eq!(t.onset_step, Some(21));
        assert_eq!(t.observable_step, None);
        // A weak motor falling short of its command by more than the current resolution.
        steps[24].effort_deficit = 2.0 * EFFORT_RESOLUTION;
        let t = compute(&steps, Pose::default(), DD, 0.1, 0.025, 20);
        assert_eq!(t.observable_step, Some(25));
    }

    /// Rows with a fault window over `fault`, error `err(k)` and contact `contact(k)`.
    fn rows(
        n: usize,
        fault: &[(usize, usize)],
        err: impl Fn(usize) -> f64,
        contact: impl Fn(usize) -> bool,
    ) -> Vec<TraceRow> {
        (1..=n)
            .map(|k| TraceRow {
                step: k,
                fault_active: fault.iter().any(|&(a, b)| k >= a && k <= b),
                error: err(k),
                in_contact: contact(k),
                ..TraceRow::default()
            })
            .collect()
    }

    #[test]
    fn recovery_is_counted_after_every_window_and_must_last() {
        // Back 3 steps after the first window, 7 after the second.
        let r = rows(
            100,
            &[(10, 20), (50, 60)],
            |k| {
                if (10..=22).contains(&k) || (50..=66).contains(&k) {
                    0.5
                } else {
                    0.0
                }
            },
            |_| false,
        );
        let rec = recovery(&r, None);
        assert_eq!(rec.windows, 2);
        assert_eq!(rec.worst_steps, Some(7));
        assert_eq!(rec.late, 1);
        // Back at once, but off again later (re-locked and drifted off): back only for good.
        let r = rows(
            100,
            &[(10, 20)],
            |k| if (30..=40).contains(&k) { 0.5 } else { 0.0 },
            |_| false,
        );
        assert_eq!(recovery(&r, None).worst_steps, Some(21));
        // Never back.
        let r = rows(
            100,
            &[(10, 20)],
            |k| if k >= 10 { 0.5 } else { 0.0 },
            |_| false,
        );
        let rec = recovery(&r, None);
        assert_eq!((rec.windows, rec.worst_steps, rec.late), (1, None, 1));
        // A window still on at the end: counted from the stop, if there was one.
        let r = rows(
            100,
            &[(80, 100)],
            |k| if k < 92 { 0.0 } else { 0.5 },
            |_| false,
        );
        assert_eq!(recovery(&r, None).windows, 0);
        let rec = recovery(&r, Some(85));
        assert_eq!((rec.windows, rec.late), (1, 1));
    }

    #[test]
    fn contacts_by_cause() {
        let r = rows(
            100,
            &[(10, 20)],
            |k| if (40..=45).contains(&k) { 0.3 } else { 0.0 },
            |k| (15..=30).contains(&k) || (42..=44).contains(&k) || (70..=71).contains(&k),
        );
        assert_eq!(
            contacts(&r),
            Contacts {
                slide: 1,
                stale: 1,
                other: 1
            }
        );
    }
}

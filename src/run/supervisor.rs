//! The supervisor: what the robot does about a declared fault.
//!
//! DESIGN.md's `[detector] on_fault` as a small state machine. Each control step
//! the loop asks [`Supervisor::command`] for wheel speeds, then reports what the
//! robot sensed and concluded ([`StepReport`]: the detector's alarm, the camera
//! pose, the diagnosis) to [`Supervisor::update`], which moves between modes and
//! returns a [`Directive`] for the estimator stages and the events to record.
//!
//! ```text
//! halt:      Driving ─detected─► Halted
//! continue:  Driving ─detected─► Driving                         (recorded only)
//! replan:    Driving ─detected─► Braking ─still─► Diagnosing ─exogenous─► Replanning ─► Driving
//!                                                     └─endogenous─► Stopped
//!            Replanning ─no route, or more than MAX_REPLANS zones─► GaveUp
//! ```
//!
//! Everything here is what the robot itself knows: its estimate, its camera's
//! poses, the detector's score and the diagnosis. The slip region it plans
//! around is where its own measurements put it while the detector's evidence
//! built up and while it slid to a stop.

use super::summary::{Event, EventKind};
use crate::control::Controller;
use crate::model::Pose;
use crate::plan::Trajectory;
use crate::scenario::{OnFault, Scenario};

/// Zones learned in one run before the robot gives up.
pub const MAX_REPLANS: usize = 5;
/// The robot counts as still when the camera sees it move less than this per step, m.
const STILL_M: f64 = 0.002;
/// Consecutive still steps before diagnosing.
const STILL_STEPS: usize = 3;
/// Braking gives up waiting for stillness after this long, s.
const BRAKE_TIMEOUT_S: f64 = 4.0;
/// Steps of evidence looked back at before a detection, at most.
const LOOKBACK: usize = 20;
/// Margin around the evidence stretch, besides the robot's radius, m.
const MARGIN: f64 = 0.25;

/// A circular keep-out zone for the planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub center: [f64; 2],
    pub radius: f64,
}

/// What the diagnosis says about the fault, as far as the supervisor cares.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Caused by the environment (planning around a place helps).
    pub exogenous: bool,
    /// Human-readable, e.g. "slip (both wheels)".
    pub what: String,
}

/// Plans a new route to the goal from where the robot stands, around keep-out zones.
pub trait RoutePlanner {
    /// Path from `from` to the goal (a polyline, `from` first) avoiding `avoid`.
    fn replan(&mut self, from: Pose, avoid: &[Circle]) -> Result<Vec<[f64; 2]>, String>;
}

/// What the robot is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Driving,
    /// Wheels commanded to zero, waiting for the body to come to rest.
    Braking { since: usize, still: usize },
    /// At rest: the diagnosis is read.
    Diagnosing,
    /// Stopped for good by the paper's policy.
    Halted,
    /// Stopped for good: an endogenous fault, which planning cannot help.
    Stopped,
    /// Stopped for good: no route around what was learned.
    GaveUp,
}

impl Mode {
    /// The label shown on view frames.
    pub fn label(&self) -> &'static str {
        match self {
            Mode::Driving => "driving",
            Mode::Braking { .. } => "braking",
            Mode::Diagnosing => "diagnosing",
            Mode::Halted => "halted",
            Mode::Stopped => "stopped (endogenous fault)",
            Mode::GaveUp => "gave up",
        }
    }

    /// Whether the robot has stopped for good.
    pub fn is_final(&self) -> bool {
        matches!(self, Mode::Halted | Mode::Stopped | Mode::GaveUp)
    }
}

/// One step as the supervisor sees it.
#[derive(Debug, Clone)]
pub struct StepReport<'a> {
    pub step: usize,
    pub t: f64,
    /// The detector raised its alarm this step.
    pub first_alarm: bool,
    /// The detector's statistic (its evidence; 0 = none).
    pub score: f64,
    pub estimate: Pose,
    /// The camera's pose this step, if perception found the robot.
    pub measured: Option<Pose>,
    /// The current diagnosis, when one is available.
    pub verdict: Option<&'a Verdict>,
}

/// What the loop must do to the other stages after a step.
#[derive(Debug, Default)]
pub struct Directive {
    /// Re-seed the particle filter around this (camera) pose.
    pub reseed_filter: Option<Pose>,
    /// Start a fresh detector (a new zone may follow).
    pub rearm_detector: bool,
    /// A new route was planned (for the record: `trajectory.png` draws them all).
    pub new_path: Option<Vec<[f64; 2]>>,
    pub events: Vec<Event>,
}

/// The supervisor (see the module docs).
pub struct Supervisor<P: RoutePlanner> {
    policy: OnFault,
    mode: Mode,
    scenario: Scenario,
    controller: Controller,
    planner: P,
    dt: f64,
    robot_radius: f64,
    /// Positions (camera pose where there is one, else the estimate) and detector
    /// scores of recent steps, newest last: the evidence a zone is learned from.
    history: Vec<([f64; 2], f64)>,
    /// Where the current evidence stretch starts in `history`.
    evidence_from: Option<usize>,
    last_measured: Option<Pose>,
    zones: Vec<Circle>,
    replans: usize,
}

impl<P: RoutePlanner> Supervisor<P> {
    /// Drive `path` (the first plan) under scenario `s`'s fault policy.
    pub fn new(s: &Scenario, path: &[[f64; 2]], planner: P) -> Self {
        Supervisor {
            policy: s.detector.policy(),
            mode: Mode::Driving,
            scenario: s.clone(),
            controller: Controller::new(s, Trajectory::new(path, s)),
            planner,
            dt: s.dt,
            robot_radius: s.robot.radius,
            history: Vec::new(),
            evidence_from: None,
            last_measured: None,
            zones: Vec::new(),
            replans: 0,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn goal_reached(&self) -> bool {
        self.controller.goal_reached()
    }

    /// Zones learned and planned around so far.
    pub fn zones(&self) -> &[Circle] {
        &self.zones
    }

    pub fn replans(&self) -> usize {
        self.replans
    }

    /// Wheel-speed commands for the step starting at `t`.
    pub fn command(&mut self, t: f64, estimate: Pose) -> [f64; 2] {
        match self.mode {
            Mode::Driving => self.controller.update(t, estimate),
            _ => [0.0, 0.0],
        }
    }

    /// Take in a finished step; move between modes.
    pub fn update(&mut self, r: &StepReport) -> Directive {
        let pos = r.measured.unwrap_or(r.estimate);
        self.history.push(([pos.x, pos.y], r.score));
        let mut d = Directive::default();
        let event = |kind, detail: String| Event {
            step: r.step,
            t: r.t,
            kind,
            detail,
        };
        match self.mode {
            Mode::Driving if r.first_alarm => {
                let what = r.verdict.map_or("fault".to_string(), |v| v.what.clone());
                d.events.push(event(EventKind::Detected, what));
                match self.policy {
                    OnFault::Continue => {}
                    OnFault::Halt => {
                        self.mode = Mode::Halted;
                        d.events.push(event(EventKind::Halted, "on_fault = halt".into()));
                    }
                    OnFault::Replan => {
                        self.evidence_from = Some(self.evidence_start());
                        self.mode = Mode::Braking {
                            since: r.step,
                            still: 0,
                        };
                    }
                }
            }
            Mode::Braking { since, still } => {
                let moved = match (r.measured, self.last_measured) {
                    (Some(a), Some(b)) => Some(a.distance(&b)),
                    _ => None,
                };
                let still = if moved.is_some_and(|m| m < STILL_M) {
                    still + 1
                } else {
                    0
                };
                let waited = (r.step - since) as f64 * self.dt;
                self.mode = if still >= STILL_STEPS || waited >= BRAKE_TIMEOUT_S {
                    Mode::Diagnosing
                } else {
                    Mode::Braking { since, still }
                };
            }
            Mode::Diagnosing => self.diagnose(r, &mut d),
            _ => {}
        }
        if r.measured.is_some() {
            self.last_measured = r.measured;
        }
        d
    }

    /// At rest after a detection: stop for good, or plan around the place.
    fn diagnose(&mut self, r: &StepReport, d: &mut Directive) {
        let event = |kind, detail: String| Event {
            step: r.step,
            t: r.t,
            kind,
            detail,
        };
        let Some(v) = r.verdict.filter(|v| v.exogenous) else {
            let why = r.verdict.map_or(
                "no diagnosis: stopping to be safe".to_string(),
                |v| format!("{} is endogenous: planning around a place cannot help", v.what),
            );
            d.events.push(event(EventKind::Halted, why));
            self.mode = Mode::Stopped;
            return;
        };
        let zone = self.learned_zone();
        if self.replans >= MAX_REPLANS {
            d.events.push(event(
                EventKind::GaveUp,
                format!("{} slip zones learned already (limit {MAX_REPLANS})", self.replans),
            ));
            self.mode = Mode::GaveUp;
            return;
        }
        self.zones.push(zone);
        let from = r.measured.unwrap_or(r.estimate);
        match self.planner.replan(from, &self.zones) {
            Ok(path) => {
                self.replans += 1;
                d.events.push(event(
                    EventKind::Replanned,
                    format!(
                        "{}: around a zone at ({:.2}, {:.2}) m, radius {:.2} m; new route {:.1} m",
                        v.what,
                        zone.center[0],
                        zone.center[1],
                        zone.radius,
                        crate::plan::path_length(&path)
                    ),
                ));
                let mut s = self.scenario.clone();
                s.task.start = [from.x, from.y, from.theta];
                self.controller = Controller::new(&s, Trajectory::new(&path, &s));
                d.reseed_filter = Some(from);
                d.rearm_detector = true;
                d.new_path = Some(path);
                d.events.push(event(EventKind::Resumed, "driving the new route".into()));
                self.mode = Mode::Driving;
                self.evidence_from = None;
            }
            Err(why) => {
                d.events.push(event(EventKind::GaveUp, format!("no route around the learned zones: {why}")));
                self.mode = Mode::GaveUp;
            }
        }
    }

    /// Index in `history` where the evidence for the alarm of the newest step began:
    /// the step after the detector's score last stood at zero (at most LOOKBACK back).
    fn evidence_start(&self) -> usize {
        let end = self.history.len();
        let mut start = end.saturating_sub(1);
        while start > 0 && end - start < LOOKBACK && self.history[start - 1].1 > 0.0 {
            start -= 1;
        }
        start
    }

    /// A circle over every position from the start of the evidence to now (the slide
    /// included), widened by the footprint and a margin.
    fn learned_zone(&self) -> Circle {
        let from = self.evidence_from.unwrap_or(0).min(self.history.len());
        let pts: Vec<[f64; 2]> = self.history[from..].iter().map(|h| h.0).collect();
        let (lo, hi) = pts.iter().fold(
            ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        );
        let center = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let spread = pts
            .iter()
            .map(|p| (p[0] - center[0]).hypot(p[1] - center[1]))
            .fold(0.0, f64::max);
        Circle {
            center,
            radius: spread + self.robot_radius + MARGIN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A planner that records its calls and returns a straight line to (9, 0).
    struct Straight(Vec<Vec<Circle>>);
    impl RoutePlanner for Straight {
        fn replan(&mut self, from: Pose, avoid: &[Circle]) -> Result<Vec<[f64; 2]>, String> {
            self.0.push(avoid.to_vec());
            Ok(vec![[from.x, from.y], [9.0, 0.0]])
        }
    }

    fn scenario(policy: OnFault) -> Scenario {
        let mut s: Scenario = toml::from_str(
            "name = \"t\"\n[map]\nimage = \"x.png\"\nresolution = 0.05\n[task]\nstart = [0.0, 0.0, 0.0]\ngoal = [9.0, 0.0]\n",
        )
        .unwrap();
        s.detector.on_fault = Some(policy);
        s
    }

    fn report<'a>(step: usize, alarm: bool, x: f64, v: Option<&'a Verdict>) -> StepReport<'a> {
        let p = Pose::new(x, 0.0, 0.0);
        StepReport {
            step,
            t: step as f64 * 0.1,
            first_alarm: alarm,
            score: if alarm { 40.0 } else { 0.0 },
            estimate: p,
            measured: Some(p),
            verdict: v,
        }
    }

    #[test]
    fn replan_brakes_diagnoses_and_drives_on_around_the_slide() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let slip = Verdict {
            exogenous: true,
            what: "slip (both wheels)".into(),
        };
        let mut k = 0;
        for _ in 0..10 {
            k += 1;
            sup.update(&report(k, false, k as f64 * 0.05, None));
        }
        k += 1;
        let d = sup.update(&report(k, true, 0.55, Some(&slip)));
        assert_eq!(d.events[0].kind, EventKind::Detected);
        assert!(matches!(sup.mode(), Mode::Braking { .. }));
        assert_eq!(sup.command(1.0, Pose::new(0.6, 0.0, 0.0)), [0.0, 0.0]);
        // It slides 0.3 m, then stands still.
        for x in [0.7, 0.8, 0.85, 0.85, 0.85, 0.85] {
            k += 1;
            sup.update(&report(k, false, x, Some(&slip)));
        }
        assert_eq!(sup.mode(), Mode::Diagnosing);
        k += 1;
        let d = sup.update(&report(k, false, 0.85, Some(&slip)));
        assert_eq!(sup.mode(), Mode::Driving);
        assert_eq!(sup.replans(), 1);
        let kinds: Vec<_> = d.events.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [EventKind::Replanned, EventKind::Resumed]);
        assert!(d.rearm_detector && d.reseed_filter.is_some() && d.new_path.is_some());
        // The zone covers the alarm step and the whole slide.
        let z = sup.zones()[0];
        for x in [0.55, 0.85] {
            assert!((x - z.center[0]).abs() + s.robot.radius <= z.radius + 1e-9);
        }
    }

    #[test]
    fn endogenous_faults_stop_the_robot_and_halt_policy_halts() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let motor = Verdict {
            exogenous: false,
            what: "actuator (left wheel)".into(),
        };
        let mut events = sup.update(&report(1, true, 0.0, Some(&motor))).events;
        for k in 2..10 {
            events.extend(sup.update(&report(k, false, 0.0, Some(&motor))).events);
        }
        assert_eq!(sup.mode(), Mode::Stopped);
        let kinds: Vec<_> = events.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [EventKind::Detected, EventKind::Halted]);
        assert!(events[1].detail.contains("endogenous"), "{events:?}");
        assert_eq!(sup.command(1.0, Pose::new(0.0, 0.0, 0.0)), [0.0, 0.0]);

        let mut halt = Supervisor::new(
            &scenario(OnFault::Halt),
            &[[0.0, 0.0], [9.0, 0.0]],
            Straight(Vec::new()),
        );
        let d = halt.update(&report(1, true, 0.0, None));
        assert_eq!(halt.mode(), Mode::Halted);
        assert_eq!(d.events.len(), 2);
    }

    #[test]
    fn gives_up_after_the_replan_limit() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let slip = Verdict {
            exogenous: true,
            what: "slip".into(),
        };
        let mut k = 0;
        for _ in 0..=MAX_REPLANS {
            k += 1;
            sup.update(&report(k, true, 1.0, Some(&slip)));
            while sup.mode() != Mode::Driving && !sup.mode().is_final() {
                k += 1;
                sup.update(&report(k, false, 1.0, Some(&slip)));
            }
        }
        assert_eq!(sup.mode(), Mode::GaveUp);
        assert_eq!(sup.replans(), MAX_REPLANS);
    }
}

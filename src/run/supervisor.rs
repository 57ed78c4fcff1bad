//! The supervisor: what the robot does about a declared fault.
//!
//! `[detector] on_fault` as a small state machine. Each control step
//! the loop asks [`Supervisor::command`] for wheel speeds, then reports what the
//! robot sensed and concluded ([`StepReport`]: the detector's alarm, the camera
//! pose, the diagnosis) to [`Supervisor::update`], which moves between modes and
//! returns a [`Directive`] for the estimator stages and the events to record.
//!
//! ```text
//! halt:      Driving ─detected─► Halted
//! continue:  Driving ─detected─► Driving                         (recorded only)
//! replan:    Driving ─detected─► Braking ─still─► Diagnosing ─exogenous─► (replan) ─► Leaving ─► Driving
//!                                                     └─endogenous─► Stopped
//!            (replan) ─no route, or more than MAX_REPLANS zones─► GaveUp
//!            Leaving ─not out after LEAVE_TIMEOUT_S─► GaveUp
//! ```
//!
//! *Leaving* drives, slowly, the straight way out of the learned zone when the
//! robot came to rest inside it (on a slick floor gentle commands keep the wheels
//! within what the floor can take); the detector is re-armed once it is out.
//!
//! Everything here is what the robot itself knows: its estimate, its camera's
//! poses, the detector's score and the diagnosis. The slip region it plans
//! around is where its own measurements put it while the detector's evidence
//! built up and while it slid to a stop.

use super::summary::{Event, EventKind};
use crate::control::Controller;
use crate::diagnose::DiagKind;
use crate::model::Pose;
use crate::plan::Trajectory;
use crate::scenario::{OnFault, Scenario};

/// Zones learned in one run before the robot gives up.
pub const MAX_REPLANS: usize = 8;
/// The robot counts as still when the camera sees it move less than this per step, m.
const STILL_M: f64 = 0.002;
/// Consecutive still steps before diagnosing.
const STILL_STEPS: usize = 3;
/// Braking gives up waiting for stillness after this long, s.
const BRAKE_TIMEOUT_S: f64 = 4.0;
/// Diagnosing gives up waiting for a settled diagnosis after this long, s.
const DIAGNOSE_TIMEOUT_S: f64 = 3.0;
/// Steps of evidence looked back at before a detection, at most.
const LOOKBACK: usize = 20;
/// Margin around the evidence stretch, m.
const MARGIN: f64 = 0.4;
/// Speed and acceleration limits while leaving a slip zone (m/s, m/s²): gentle
/// enough for μ ≈ 0.01 (0.1 m/s²) to supply.
const LEAVE_SPEED: f64 = 0.1;
const LEAVE_ACCEL: f64 = 0.05;
/// Gap kept between the goal's footprint and a zone trimmed to spare it, m.
const GOAL_GAP: f64 = 0.02;
/// How close to the end of the way out the robot must come before the new route
/// takes over, m (the route starts there: `task.goal_tolerance` would hand over short
/// of it, still on the slick floor and behind the new route's first pivot).
const HANDOVER_TOL: f64 = 0.02;
/// Leaving a zone gives up after this long, s.
const LEAVE_TIMEOUT_S: f64 = 30.0;

/// A circular keep-out zone for the planner (the footprint may not overlap it).
pub use crate::plan::collision::Circle;

/// What the diagnosis says about the fault, as far as the supervisor cares.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// What failed, by the diagnosis (the bank's or the detector's own).
    pub kind: DiagKind,
    /// Human-readable, e.g. "slip (both wheels), exogenous (floor/environment), p = 0.97".
    pub what: String,
    /// The diagnosis has gathered all the evidence it waits for; before that it is the
    /// best guess so far.
    pub settled: bool,
}

impl Verdict {
    /// The supervisor's one rule about causes: only a settled diagnosis of a hardware
    /// fault (actuator, encoder) is endogenous. An unsettled verdict, and `unknown`, are
    /// treated as the floor: planning around the place is worth a try.
    pub fn endogenous(&self) -> bool {
        self.settled && matches!(self.kind, DiagKind::Actuator | DiagKind::Encoder)
    }
}

/// A replanned route.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The straight way out of the zone the robot stands in, if it stands in one.
    pub exit: Option<Vec<[f64; 2]>>,
    /// From the end of `exit` (or the robot) to the goal, around every zone.
    pub path: Vec<[f64; 2]>,
}

/// Plans a new route to the goal from where the robot stands, around keep-out zones.
pub trait RoutePlanner {
    /// A route from `from` to the goal avoiding `avoid`. `back` is where the robot
    /// last drove on floor that gripped: the preferred way out of a zone.
    fn replan(
        &mut self,
        from: Pose,
        avoid: &[Circle],
        back: Option<[f64; 2]>,
    ) -> Result<Route, String>;
}

/// What the robot is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Driving,
    /// Wheels commanded to zero, waiting for the body to come to rest.
    Braking {
        since: usize,
        still: usize,
    },
    /// At rest: waiting for the diagnosis to settle, then acting on it.
    Diagnosing {
        since: usize,
    },
    /// Driving slowly out of the learned zone.
    Leaving {
        since: usize,
    },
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
            Mode::Diagnosing { .. } => "diagnosing",
            Mode::Leaving { .. } => "replanned: leaving the slip zone",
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
    /// The route to drive once out of the zone, while leaving it.
    next: Option<Controller>,
    planner: P,
    dt: f64,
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
            next: None,
            planner,
            dt: s.dt,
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
        self.mode == Mode::Driving && self.controller.goal_reached()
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
            Mode::Driving | Mode::Leaving { .. } => self.controller.update(t, estimate),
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
                d.events.push(event(
                    EventKind::Detected,
                    format!("fault detected at step {}", r.step),
                ));
                match self.policy {
                    OnFault::Continue => {}
                    OnFault::Halt => {
                        self.mode = Mode::Halted;
                        d.events
                            .push(event(EventKind::Halted, "on_fault = halt".into()));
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
                    Mode::Diagnosing { since: r.step }
                } else {
                    Mode::Braking { since, still }
                };
            }
            Mode::Diagnosing { since } => {
                let waited = (r.step - since) as f64 * self.dt;
                if r.verdict.is_some_and(|v| v.settled) || waited >= DIAGNOSE_TIMEOUT_S {
                    self.diagnose(r, &mut d);
                }
            }
            Mode::Leaving { since } => {
                if self.controller.goal_reached() {
                    if let Some(next) = self.next.take() {
                        self.controller = next;
                    }
                    self.mode = Mode::Driving;
                    d.rearm_detector = true;
                    d.events.push(event(
                        EventKind::Resumed,
                        "out of the slip zone: driving the new route".into(),
                    ));
                } else if (r.step - since) as f64 * self.dt >= LEAVE_TIMEOUT_S {
                    self.mode = Mode::GaveUp;
                    d.events.push(event(
                        EventKind::GaveUp,
                        format!(
                            "stranded: still not out of the slip zone after {LEAVE_TIMEOUT_S} s"
                        ),
                    ));
                }
            }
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
        if let Some(v) = r.verdict {
            let guess = if v.settled {
                ""
            } else {
                " (unsettled: best guess)"
            };
            d.events
                .push(event(EventKind::Diagnosed, format!("{}{guess}", v.what)));
        }
        // Only a settled diagnosis of a hardware fault stops the robot: an unsettled
        // guess (the robot came to rest before the evidence was in) may well be the floor
        // it just slipped on, and planning around the place is then worth a try. So may a
        // hardware verdict whose evidence lies on or next to a patch this run already
        // found slippery: the bank scores one alarm with no memory of place, but a
        // motor or encoder that happens to fail exactly where the floor slipped before
        // is far less likely than more of the same patch (a prior by location).
        let zone = self.learned_zone();
        let at_known_slip = self.zones.iter().any(|z| adjoins(z, &zone));
        let Some(v) = r.verdict.filter(|v| !v.endogenous() || at_known_slip) else {
            let why = r
                .verdict
                .map_or("no diagnosis: stopping to be safe".to_string(), |v| {
                    format!(
                        "{} is endogenous: planning around a place cannot help",
                        v.what
                    )
                });
            d.events.push(event(EventKind::Halted, why));
            self.mode = Mode::Stopped;
            return;
        };
        if v.endogenous() {
            d.events.push(event(
                EventKind::Diagnosed,
                format!(
                    "{} taken as more of the slip zone learned here before",
                    v.what
                ),
            ));
        }
        if self.replans >= MAX_REPLANS {
            d.events.push(event(
                EventKind::GaveUp,
                format!(
                    "{} slip zones learned already (limit {MAX_REPLANS})",
                    self.replans
                ),
            ));
            self.mode = Mode::GaveUp;
            return;
        }
        let zone = self.add_zone(zone);
        self.spare_the_goal();
        let from = r.measured.unwrap_or(r.estimate);
        let back = self
            .evidence_from
            .and_then(|i| i.checked_sub(1))
            .and_then(|i| self.history.get(i))
            .map(|h| h.0);
        match self.planner.replan(from, &self.zones, back) {
            Ok(route) => {
                self.replans += 1;
                let mut detail = format!(
                    "{}: around a zone at ({:.2}, {:.2}) m, radius {:.2} m; new route {:.1} m",
                    v.what,
                    zone.center[0],
                    zone.center[1],
                    zone.radius,
                    crate::plan::path_length(&route.path)
                );
                let mut s = self.scenario.clone();
                let main_start = route.path.first().copied().unwrap_or([from.x, from.y]);
                // Out of the zone the robot faces the way it left.
                let heading = route.exit.as_ref().map_or(from.theta, |e| {
                    let (a, b) = (e[0], e[e.len() - 1]);
                    (b[1] - a[1]).atan2(b[0] - a[0])
                });
                s.task.start = [main_start[0], main_start[1], heading];
                let drive = Controller::new(&s, Trajectory::new(&route.path, &s));
                let mut whole = route.path.clone();
                match &route.exit {
                    Some(exit) => {
                        detail += &format!(
                            ", leaving the zone first ({:.2} m)",
                            crate::plan::path_length(exit)
                        );
                        let mut slow = self.scenario.clone();
                        slow.task.start = [from.x, from.y, from.theta];
                        slow.task.cruise_speed = slow.task.cruise_speed.min(LEAVE_SPEED);
                        slow.task.max_accel = slow.task.max_accel.min(LEAVE_ACCEL);
                        slow.task.goal_tolerance = slow.task.goal_tolerance.min(HANDOVER_TOL);
                        self.controller = Controller::new(&slow, Trajectory::new(exit, &slow));
                        self.next = Some(drive);
                        self.mode = Mode::Leaving { since: r.step };
                        whole.splice(0..0, exit.iter().copied());
                    }
                    None => {
                        self.controller = drive;
                        self.mode = Mode::Driving;
                        d.rearm_detector = true;
                    }
                }
                d.events.push(event(EventKind::Replanned, detail));
                if self.mode == Mode::Driving {
                    d.events
                        .push(event(EventKind::Resumed, "driving the new route".into()));
                }
                d.reseed_filter = Some(from);
                d.new_path = Some(whole);
                self.evidence_from = None;
            }
            Err(why) => {
                d.events.push(event(
                    EventKind::GaveUp,
                    format!("no route around the learned zones: {why}"),
                ));
                self.mode = Mode::GaveUp;
            }
        }
    }

    /// Learn `zone`. A slip next to (or in) a zone learned before is more of the same
    /// patch: the two merge into the circle that encloses both, so a patch larger than
    /// one slide is covered after a few.
    fn add_zone(&mut self, zone: Circle) -> Circle {
        let mut merged = zone;
        self.zones.retain(|z| {
            if !adjoins(z, &merged) {
                return true;
            }
            merged = enclosing(merged, *z);
            false
        });
        self.zones.push(merged);
        merged
    }

    /// A learned zone is the evidence widened by [`MARGIN`]. Where the widening alone
    /// puts the goal out of reach (the planner keeps the footprint out of every zone),
    /// the zone gives up as much of it as the goal needs: a slip just before the goal
    /// then does not strand a robot that has a way round it. The evidence itself is
    /// never given up.
    fn spare_the_goal(&mut self) {
        let g = self.scenario.task.goal;
        let footprint = self.scenario.robot.radius + self.scenario.planner.clearance;
        for z in &mut self.zones {
            let fit = (g[0] - z.center[0]).hypot(g[1] - z.center[1]) - footprint - GOAL_GAP;
            if fit < z.radius && fit >= z.radius - MARGIN && fit > 0.0 {
                z.radius = fit;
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
    /// included), widened by a margin. (The planner keeps its footprint out of it.)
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
            radius: spread + MARGIN,
        }
    }
}

/// The smallest circle enclosing circles `a` and `b`.
/// Two learned circles overlap or lie within [`MARGIN`] of each other: one patch.
fn adjoins(a: &Circle, b: &Circle) -> bool {
    (a.center[0] - b.center[0]).hypot(a.center[1] - b.center[1]) <= a.radius + b.radius + MARGIN
}

fn enclosing(a: Circle, b: Circle) -> Circle {
    let d = (b.center[0] - a.center[0]).hypot(b.center[1] - a.center[1]);
    if d + b.radius <= a.radius {
        return a;
    }
    if d + a.radius <= b.radius {
        return b;
    }
    let radius = (d + a.radius + b.radius) / 2.0;
    // From a's centre towards b's, to where the enclosing circle's centre lies.
    let t = (radius - a.radius) / d;
    Circle {
        center: [
            a.center[0] + (b.center[0] - a.center[0]) * t,
            a.center[1] + (b.center[1] - a.center[1]) * t,
        ],
        radius,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A planner that records its calls and returns a straight line to (9, 0).
    struct Straight(Vec<Vec<Circle>>);
    impl RoutePlanner for Straight {
        fn replan(
            &mut self,
            from: Pose,
            avoid: &[Circle],
            _back: Option<[f64; 2]>,
        ) -> Result<Route, String> {
            self.0.push(avoid.to_vec());
            Ok(Route {
                exit: None,
                path: vec![[from.x, from.y], [9.0, 0.0]],
            })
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
            kind: DiagKind::Slip,
            what: "slip (both wheels)".into(),
            settled: true,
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
        assert!(matches!(sup.mode(), Mode::Diagnosing { .. }));
        k += 1;
        let d = sup.update(&report(k, false, 0.85, Some(&slip)));
        assert_eq!(sup.mode(), Mode::Driving);
        assert_eq!(sup.replans(), 1);
        let kinds: Vec<_> = d.events.iter().map(|e| e.kind).collect();
        assert_eq!(
            kinds,
            [
                EventKind::Diagnosed,
                EventKind::Replanned,
                EventKind::Resumed
            ]
        );
        assert!(d.rearm_detector && d.reseed_filter.is_some() && d.new_path.is_some());
        // The zone covers the alarm step and the whole slide.
        let z = sup.zones()[0];
        for x in [0.55, 0.85] {
            assert!((x - z.center[0]).abs() < z.radius, "{z:?}");
        }
    }

    #[test]
    fn endogenous_faults_stop_the_robot_and_halt_policy_halts() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let motor = Verdict {
            kind: DiagKind::Actuator,
            what: "actuator (left wheel)".into(),
            settled: true,
        };
        let mut events = sup.update(&report(1, true, 0.0, Some(&motor))).events;
        for k in 2..10 {
            events.extend(sup.update(&report(k, false, 0.0, Some(&motor))).events);
        }
        assert_eq!(sup.mode(), Mode::Stopped);
        let kinds: Vec<_> = events.iter().map(|e| e.kind).collect();
        assert_eq!(
            kinds,
            [EventKind::Detected, EventKind::Diagnosed, EventKind::Halted]
        );
        assert!(events[2].detail.contains("endogenous"), "{events:?}");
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
    fn a_slip_just_before_the_goal_leaves_it_reachable() {
        let s = scenario(OnFault::Replan);
        let footprint = s.robot.radius + s.planner.clearance;
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let slip = Verdict {
            kind: DiagKind::Slip,
            what: "slip".into(),
            settled: true,
        };
        // Evidence from x = 8.35 to the end of the slide at 8.45, 0.55 m before the goal:
        // widened by the whole margin the zone would keep the footprint off the goal.
        sup.update(&report(1, false, 8.3, None));
        let mut k = 1;
        for x in [8.35, 8.4] {
            k += 1;
            let mut r = report(k, false, x, None);
            r.score = 5.0;
            sup.update(&r);
        }
        k += 1;
        sup.update(&report(k, true, 8.42, Some(&slip)));
        while sup.mode() != Mode::Driving && !sup.mode().is_final() {
            k += 1;
            sup.update(&report(k, false, 8.45, Some(&slip)));
        }
        assert_eq!(sup.mode(), Mode::Driving);
        let z = sup.zones()[0];
        let to_goal = (9.0 - z.center[0]).hypot(z.center[1]);
        assert!(z.radius + footprint < to_goal, "{z:?} covers the goal");
        // It still covers all the evidence, with some margin.
        for x in [8.35, 8.45] {
            assert!((x - z.center[0]).abs() + 0.1 < z.radius, "{z:?}");
        }
    }

    #[test]
    fn enclosing_circle_covers_both() {
        let a = Circle {
            center: [0.0, 0.0],
            radius: 1.0,
        };
        let b = Circle {
            center: [3.0, 0.0],
            radius: 0.5,
        };
        let e = enclosing(a, b);
        assert!((e.radius - 2.25).abs() < 1e-12 && (e.center[0] - 1.25).abs() < 1e-12);
        assert_eq!(enclosing(e, a), e);
    }

    #[test]
    fn gives_up_after_the_replan_limit() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let slip = Verdict {
            kind: DiagKind::Slip,
            what: "slip".into(),
            settled: true,
        };
        let mut k = 0;
        for _ in 0..=MAX_REPLANS {
            alarm_at(&mut sup, &mut k, 1.0, &slip);
        }
        assert_eq!(sup.mode(), Mode::GaveUp);
        assert_eq!(sup.replans(), MAX_REPLANS);
    }

    /// Drive to `x`, raise one alarm there and stand until the supervisor decides.
    fn alarm_at(sup: &mut Supervisor<Straight>, k: &mut usize, x: f64, v: &Verdict) {
        *k += 1;
        sup.update(&report(*k, true, x, Some(v)));
        while sup.mode() != Mode::Driving && !sup.mode().is_final() {
            *k += 1;
            sup.update(&report(*k, false, x, Some(v)));
        }
    }

    #[test]
    fn a_hardware_verdict_where_the_floor_slipped_before_is_taken_as_the_floor() {
        let s = scenario(OnFault::Replan);
        let slip = Verdict {
            kind: DiagKind::Slip,
            what: "slip (both wheels)".into(),
            settled: true,
        };
        let encoder = Verdict {
            kind: DiagKind::Actuator,
            what: "encoder (right wheel)".into(),
            settled: true,
        };
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let mut k = 0;
        alarm_at(&mut sup, &mut k, 1.0, &slip);
        assert_eq!((sup.mode(), sup.replans()), (Mode::Driving, 1));
        // At the learned patch's edge: more of the same floor, so it replans again.
        let edge = 1.0 + sup.zones()[0].radius + 0.1;
        alarm_at(&mut sup, &mut k, edge, &encoder);
        assert_eq!((sup.mode(), sup.replans()), (Mode::Driving, 2));
        assert_eq!(sup.zones().len(), 1, "one patch, grown: {:?}", sup.zones());
        // Far from anything slippery the same verdict stops the robot.
        alarm_at(&mut sup, &mut k, 6.0, &encoder);
        assert_eq!(sup.mode(), Mode::Stopped);
    }
}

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
//!            Leaving ─no headway for LEAVE_TIMEOUT_S─► GaveUp
//! ```
//!
//! *Leaving* drives, slowly, the straight way out of the learned zone when the
//! robot came to rest inside it (on a slick floor gentle commands keep the wheels
//! within what the floor can take); the detector is re-armed once it is out.
//!
//! Everything here is what the robot itself knows: its estimate, its camera's
//! poses, its own commands, the detector's score and the diagnosis. What it plans
//! around is its [`SlipMap`]: every step driven normally adds grip evidence under
//! the wheels; a fault diagnosed as the floor adds slip evidence where the
//! detector's evidence built up and where the robot slid to a stop. The replan
//! keeps the footprint out of the cells the map finds risky ([`HARD_RISK`]), and
//! out of those near them too ([`super::slipmap::SOFT_RISK`]) when a route exists that
//! way; where neither leaves a route, out of ever narrower rings
//! ([`SlipMap::tiers`]) before the slippery cells alone.

use super::slipmap::{HARD_RISK, SlipMap};
use super::summary::{Event, EventKind};
use crate::control::{Controller, Monitor};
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
/// A hardware verdict whose evidence lies this close to a slippery cell is taken as
/// more of the same floor, m.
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
/// Leaving a zone gives up after this long without [`HEADWAY_M`] of headway, s. On
/// ice the robot creeps (μ ≈ 0.01 gives hardly more than the caster's drag), so it is
/// progress, not the time taken, that tells a slow way out from a stranded robot.
const LEAVE_TIMEOUT_S: f64 = 30.0;
const HEADWAY_M: f64 = 0.05;

/// The confidence a hardware verdict needs to stop the robot: the diagnosis is calibrated
/// so that verdicts at p ≥ 0.9 are right at least 90 % of the time (the sweeps'
/// `calibration.png`); below it a motor or encoder call is as likely the floor.
pub const STOP_CONFIDENCE: f64 = 0.9;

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
    /// The diagnosis' probability of its kind (a plug-in detector states its own).
    pub confidence: f64,
}

impl Verdict {
    /// The supervisor's one rule about causes: only a settled, confident diagnosis of a
    /// hardware fault (actuator, encoder) is endogenous. An unsettled verdict, a hardware
    /// guess below [`STOP_CONFIDENCE`], and `unknown` are treated as the floor: planning
    /// around the place is worth a try, where stopping for a motor fault the robot may
    /// not have is not.
    pub fn endogenous(&self) -> bool {
        self.settled && self.names_hardware() && self.confidence >= STOP_CONFIDENCE
    }

    /// The verdict names a hardware fault (settled or not): the floor map learns nothing
    /// from it away from known slip.
    pub fn names_hardware(&self) -> bool {
        matches!(self.kind, DiagKind::Actuator | DiagKind::Encoder)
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
    /// A route from `from` to the goal around the first of `tiers` (nested keep-out
    /// sets, strictest first) that leaves a way; it always avoids the last (the robot
    /// first leaves it if it stands in it). `back` is where the robot last drove on
    /// floor that gripped: the preferred way out of a zone.
    fn replan(
        &mut self,
        from: Pose,
        tiers: &[Vec<Circle>],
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
    /// Driving slowly out of the learned zone; `since` is the step it last made headway.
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
    /// Recent steps, newest last: the evidence slip is learned from.
    history: Vec<Seen>,
    /// Where the current evidence stretch starts in `history`.
    evidence_from: Option<usize>,
    last_measured: Option<Pose>,
    /// The keep-out view of the map the last replan planned around.
    zones: Vec<Circle>,
    replans: usize,
    map: SlipMap,
    /// Grip evidence not yet added to the map (wheel contact points, demand), oldest
    /// first: it waits [`LOOKBACK`] steps, and an alarm drops it (those steps may be
    /// the start of the evidence, the floor already failing while the statistic rose
    /// and fell).
    pending_grip: std::collections::VecDeque<([[f64; 2]; 2], f64)>,
    /// Wheel-speed commands of the last two steps, newest last.
    cmds: [[f64; 2]; 2],
    half_axle: f64,
    wheel_radius: f64,
    /// Where the robot last made headway while leaving.
    headway: [f64; 2],
    /// The safety check of every command against the map ([`Monitor`]).
    monitor: Option<Monitor>,
}

/// One step as the map learns from it.
#[derive(Debug, Clone, Copy)]
struct Seen {
    /// The estimated position (the camera's where it found the robot).
    at: [f64; 2],
    /// The wheels' contact points, from the same pose.
    wheels: [[f64; 2]; 2],
    score: f64,
    /// The detector's statistic rose this step.
    rose: bool,
    /// Braking and still moving: sliding.
    sliding: bool,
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
            map: SlipMap::new([0.0, 0.0], super::slipmap::RESOLUTION, s.task.max_accel),
            pending_grip: std::collections::VecDeque::new(),
            cmds: [[0.0; 2]; 2],
            half_axle: s.robot.half_axle,
            wheel_radius: s.robot.wheel_radius,
            headway: [0.0; 2],
            monitor: None,
        }
    }

    /// Check every command with `monitor` before it is sent (see [`Monitor`]).
    pub fn with_monitor(mut self, monitor: Monitor) -> Self {
        self.monitor = Some(monitor);
        self
    }

    /// Start from `map` (a saved one, or an empty one over the world).
    pub fn with_slip_map(mut self, map: SlipMap) -> Self {
        self.map = map;
        self
    }

    /// What the robot has learned about the floor so far.
    pub fn slip_map(&self) -> &SlipMap {
        &self.map
    }

    /// The map, to change from outside (see [`crate::run::Session::slip_map_mut`]).
    pub fn slip_map_mut(&mut self) -> &mut SlipMap {
        &mut self.map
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
        let u = match self.mode {
            Mode::Driving | Mode::Leaving { .. } => self.controller.update(t, estimate),
            _ => [0.0, 0.0],
        };
        let u = self.monitor.as_ref().map_or(u, |m| m.check(estimate, u));
        self.cmds = [self.cmds[1], u];
        u
    }

    /// The body acceleration the last command asked of the floor, m/s²: the change of
    /// forward speed and the centripetal part of turning.
    fn demand(&self) -> f64 {
        let (r, b) = (self.wheel_radius, self.half_axle);
        let v = |u: [f64; 2]| r * (u[0] + u[1]) / 2.0;
        let [a, u] = self.cmds;
        let w = r * (u[1] - u[0]) / (2.0 * b);
        ((v(u) - v(a)) / self.dt).hypot(v(u) * w)
    }

    /// Record step `r` for the map; a step driven normally is grip evidence at once.
    fn observe(&mut self, r: &StepReport) {
        // The wheels where the camera put the robot: the estimate is what a slide
        // corrupts (it follows the spinning wheels until the filter re-locks), so slip
        // learned from it lands where the encoders said the robot went.
        let e = r.measured.unwrap_or(r.estimate);
        let side = [
            -e.theta.sin() * self.half_axle,
            e.theta.cos() * self.half_axle,
        ];
        let wheels = [
            [e.x + side[0], e.y + side[1]],
            [e.x - side[0], e.y - side[1]],
        ];
        let prev = self.history.last().map_or(0.0, |h| h.score);
        let rose = r.score > prev;
        let moved = match (r.measured, self.last_measured) {
            (Some(a), Some(b)) => a.distance(&b) >= STILL_M,
            _ => true,
        };
        self.history.push(Seen {
            at: [e.x, e.y],
            wheels,
            score: r.score,
            rose,
            sliding: matches!(self.mode, Mode::Braking { .. }) && moved,
        });
        if r.first_alarm {
            self.pending_grip.clear();
        } else if self.mode == Mode::Driving && r.score <= 0.0 {
            self.pending_grip.push_back((wheels, self.demand()));
        }
        while self.pending_grip.len() > LOOKBACK {
            if let Some((wheels, demand)) = self.pending_grip.pop_front() {
                for w in wheels {
                    self.map.grip(w, demand);
                }
            }
        }
    }

    /// Take in a finished step; move between modes.
    pub fn update(&mut self, r: &StepReport) -> Directive {
        self.observe(r);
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
                // Halt and continue learn what this alarm says about the floor at once
                // (replan learns once the diagnosis is in): the slip map is the one
                // learner `learned_zones.toml` is a view of.
                if self.policy != OnFault::Replan && !r.verdict.is_some_and(|v| v.names_hardware())
                {
                    self.evidence_from = Some(self.evidence_start());
                    self.learn_slip();
                    self.evidence_from = None;
                }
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
                } else if self.history.last().is_some_and(|h| {
                    (h.at[0] - self.headway[0]).hypot(h.at[1] - self.headway[1]) >= HEADWAY_M
                }) {
                    self.headway = self.history.last().map_or(self.headway, |h| h.at);
                    self.mode = Mode::Leaving { since: r.step };
                } else if (r.step - since) as f64 * self.dt >= LEAVE_TIMEOUT_S {
                    self.mode = Mode::GaveUp;
                    d.events.push(event(
                        EventKind::GaveUp,
                        format!(
                            "stranded: no headway out of the slip zone for {LEAVE_TIMEOUT_S} s"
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
        let from_step = self.evidence_from.unwrap_or(0).min(self.history.len());
        let at_known_slip = self.history[from_step..]
            .iter()
            .any(|h| self.map.near_slip(h.at, MARGIN));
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
        // Only a floor verdict (or more of a patch found before) is evidence about the
        // floor: an unsettled hardware guess still replans, but the map learns nothing.
        let (cells, mu) = if !v.names_hardware() || at_known_slip {
            self.learn_slip()
        } else {
            (self.map.slippery_cells().len(), self.map.min_mu_bound())
        };
        let hard = self.spare_the_goal(self.map.keep_out(HARD_RISK));
        let tiers: Vec<Vec<Circle>> = self
            .map
            .tiers()
            .into_iter()
            .map(|t| self.spare_the_goal(t))
            .collect();
        self.zones = hard.clone();
        let from = r.measured.unwrap_or(r.estimate);
        let back = self
            .evidence_from
            .and_then(|i| i.checked_sub(1))
            .and_then(|i| self.history.get(i))
            .map(|h| h.at);
        match self.planner.replan(from, &tiers, back) {
            Ok(route) => {
                self.replans += 1;
                let learned = if cells == 0 {
                    "nothing learned slippery".to_string()
                } else {
                    format!("{cells} cells learned slippery (μ ≤ {mu:.3})")
                };
                let mut detail = format!(
                    "{}: {learned}, {} kept out; new route {:.1} m",
                    v.what,
                    hard.len(),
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
                        self.headway = [from.x, from.y];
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

    /// Commit the slip evidence of the fault just diagnosed as the floor: the steps
    /// whose statistic rose from the start of the evidence on, and the slide. The μ bound
    /// is the largest acceleration of the estimate over the stretch, over g. Returns the
    /// cells now slippery and the bound.
    fn learn_slip(&mut self) -> (usize, f64) {
        let from = self.evidence_from.unwrap_or(0).min(self.history.len());
        let seen = &self.history[from.saturating_sub(2)..];
        let dt2 = self.dt * self.dt;
        let accel = seen
            .windows(3)
            .map(|w| {
                let ax = (w[2].at[0] - 2.0 * w[1].at[0] + w[0].at[0]) / dt2;
                let ay = (w[2].at[1] - 2.0 * w[1].at[1] + w[0].at[1]) / dt2;
                ax.hypot(ay)
            })
            .fold(0.0, f64::max);
        let mu = (accel / crate::sim::G).max(0.005);
        let slipped: Vec<[f64; 2]> = self.history[from..]
            .iter()
            .filter(|h| h.rose || h.sliding)
            .flat_map(|h| h.wheels)
            .collect();
        for w in slipped {
            self.map.slip(w, mu);
        }
        (self.map.slippery_cells().len(), mu)
    }

    /// The keep-out cells less those the goal's footprint needs: a slip just before the
    /// goal then does not strand a robot that has a way round it (the planner refuses a
    /// goal inside a zone).
    fn spare_the_goal(&self, zones: Vec<Circle>) -> Vec<Circle> {
        let g = self.scenario.task.goal;
        let footprint = self.scenario.robot.radius + self.scenario.planner.clearance;
        zones
            .into_iter()
            .filter(|z| !z.hits_point(g, footprint + GOAL_GAP))
            .collect()
    }

    /// Index in `history` where the evidence for the alarm of the newest step began:
    /// the step after the detector's score last stood at zero (at most LOOKBACK back).
    fn evidence_start(&self) -> usize {
        let end = self.history.len();
        let mut start = end.saturating_sub(1);
        while start > 0 && end - start < LOOKBACK && self.history[start - 1].score > 0.0 {
            start -= 1;
        }
        start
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
            tiers: &[Vec<Circle>],
            _back: Option<[f64; 2]>,
        ) -> Result<Route, String> {
            self.0.push(tiers[0].clone());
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
            confidence: 1.0,
        };
        let mut k = 0;
        for _ in 0..30 {
            k += 1;
            sup.update(&report(k, false, k as f64 * 0.02, None));
        }
        k += 1;
        let d = sup.update(&report(k, true, 0.65, Some(&slip)));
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
        // The map learned the alarm step and the slide slippery, and keeps out around them.
        for x in [0.65, 0.8] {
            assert!(sup.slip_map().posterior([x, 0.15]) > 0.5, "{x}");
            assert!(sup.zones().iter().any(|z| z.hits_point([x, 0.0], 0.0)));
        }
        // Where it drove normally long enough before the evidence, it gripped.
        assert!(sup.slip_map().posterior([0.05, 0.15]) < super::super::slipmap::P0);
    }

    #[test]
    fn endogenous_faults_stop_the_robot_and_halt_policy_halts() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let motor = Verdict {
            kind: DiagKind::Actuator,
            what: "actuator (left wheel)".into(),
            settled: true,
            confidence: 1.0,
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

        // The same call at even odds does not stop the robot: it may be the floor.
        let mut unsure = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let guess = Verdict {
            confidence: 0.53,
            ..motor.clone()
        };
        for k in 1..10 {
            unsure.update(&report(k, k == 1, 0.0, Some(&guess)));
        }
        assert_ne!(unsure.mode(), Mode::Stopped);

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
            confidence: 1.0,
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
        for z in sup.zones() {
            assert!(
                !z.hits_point([9.0, 0.0], footprint),
                "{z:?} covers the goal"
            );
        }
        // The evidence itself is still kept out.
        assert!(sup.zones().iter().any(|z| z.hits_point([8.4, 0.0], 0.0)));
    }

    #[test]
    fn gives_up_after_the_replan_limit() {
        let s = scenario(OnFault::Replan);
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let slip = Verdict {
            kind: DiagKind::Slip,
            what: "slip".into(),
            settled: true,
            confidence: 1.0,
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
            confidence: 1.0,
        };
        let encoder = Verdict {
            kind: DiagKind::Actuator,
            what: "encoder (right wheel)".into(),
            settled: true,
            confidence: 1.0,
        };
        let mut sup = Supervisor::new(&s, &[[0.0, 0.0], [9.0, 0.0]], Straight(Vec::new()));
        let mut k = 0;
        alarm_at(&mut sup, &mut k, 1.0, &slip);
        assert_eq!((sup.mode(), sup.replans()), (Mode::Driving, 1));
        // Next to the learned patch: more of the same floor, so it replans again.
        alarm_at(&mut sup, &mut k, 1.3, &encoder);
        assert_eq!((sup.mode(), sup.replans()), (Mode::Driving, 2));
        // Far from anything slippery the same verdict stops the robot.
        alarm_at(&mut sup, &mut k, 6.0, &encoder);
        assert_eq!(sup.mode(), Mode::Stopped);
    }
}

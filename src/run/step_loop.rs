//! The stages of one control step (docs/ARCHITECTURE.md): control → physics → encoders →
//! camera → perception → particle filter → detector → supervisor.
//!
//! The robot's stages (perception to detector) run on each step's readings once the
//! camera's delay has passed (the fixed lag of `run/lag.rs`): with the default camera at once.
//!
//! Data flows one way: each stage gets the previous stage's outputs and
//! returns its own; `Stages::step` reads as the list of them. The world side (physics
//! and the camera's renderer, [`Plant`]) returns a [`SimStep`]: the robot's stages get
//! its [`Sensed`] half and the frame, by type; the [`Truth`] half goes to the recorder.
//! What happens after a detection (halt, continue, or brake → diagnose → replan →
//! drive on) is the [`Supervisor`]'s state machine; what it asks of the other stages
//! comes back as one [`Directive`], applied in one place.

use super::lag::{FixedLag, Pending};
use super::plant::Plant;
use super::replan::WorldPlanner;
use super::slipmap::SlipMap;
use super::summary::{Event, EventKind};
use super::supervisor::{Directive, StepReport, Supervisor, Verdict};
use crate::camera::{self, Measurement};
use crate::detect::{Detector, DetectorKind, FaultDetector, StepInput, external::External};
use crate::diagnose::{DiagInput, Diagnoser, Diagnosis};
use crate::filter::{FilterStep, Observation, ParticleFilter};
use crate::model::{DiffDrive, Pose};
use crate::plan;
use crate::rng;
use crate::scenario::{FilterInput, Scenario};
use crate::sim::{Sensed, SimStep, Truth};
use crate::world::World;

/// Warm-up of a detector re-armed after a replan, steps (the re-seeded filter
/// starts at the camera pose, so it converges at once).
const REARM_WARMUP_STEPS: usize = 5;

/// What one step's stages produced.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Control step, 1-based.
    pub step: usize,
    /// The wheel speeds commanded for the step [left, right], rad/s.
    pub command: [f64; 2],
    /// What the robot's sensors read.
    pub sensed: Sensed,
    /// What really happened (recorder and metrics only).
    pub truth: Truth,
    /// The camera frame the robot's stages used this step (taken at step `processed`);
    /// `None` when it was lost or the camera took none, and always when only perception
    /// reads frames ([`LoopOptions::keep_frames`](super::LoopOptions::keep_frames)).
    pub frame: Option<image::RgbImage>,
    /// The pose perception read from the frame, with its covariance.
    pub measurement: Option<Measurement>,
    /// The control step whose readings the robot's stages processed this step: this one
    /// with the default camera, `step − L` behind a camera lag of L steps, `None` while
    /// the first L steps wait.
    pub processed: Option<usize>,
    /// The particle filter's latest step (of step `processed`).
    pub filter: FilterStep,
    /// The robot's belief about its pose now: the filter's estimate carried through the
    /// steps still waiting on the camera (the filter's own estimate without a lag).
    pub estimate: Pose,
    /// The detector's answer, with the loop's latch.
    pub detector: DetectorStep,
}

/// The detector's answer of one step, with the loop's latch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorStep {
    pub score: f64,
    /// From the first alarm on (until a re-arm).
    pub alarm: bool,
    /// Only on the step the alarm was first raised.
    pub first_alarm: bool,
}

/// The stages of the loop and the state they carry from step to step.
pub(super) struct Stages<'a> {
    pub(super) s: &'a Scenario,
    pub(super) robot: DiffDrive,
    /// The world side: physics and the camera's renderer.
    pub(super) plant: Plant,
    pub(super) filter: ParticleFilter,
    pub(super) filters_made: u64,
    pub(super) detector: Box<dyn FaultDetector + 'a>,
    /// The detector's alarm, latched (cleared by a re-arm).
    alarmed: bool,
    /// The detector's own diagnosis, from the alarm on (its latest), when it gives one.
    user_diagnosis: Option<Diagnosis>,
    pub(super) diagnoser: Diagnoser,
    /// The diagnosis of the first detection, once settled.
    pub(super) first_diagnosis: Option<Diagnosis>,
    pub(super) supervisor: Supervisor<WorldPlanner<'a>>,
    estimate: Pose,
    /// The step of the first detection.
    pub(super) detection: Option<usize>,
    /// The step the robot stopped for good, if it did.
    pub(super) stopped_at: Option<usize>,
    pub(super) events: Vec<Event>,
    goal_logged: bool,
    pub(super) replanned: Vec<Vec<[f64; 2]>>,
    /// The last step whose filter step re-seeded the cloud.
    last_reseed: Option<usize>,
    /// A fault declared from outside the detector (see [`Stages::declare_fault`]), applied
    /// at the next step.
    declared: Option<Option<Diagnosis>>,
    /// Steps waiting out the camera's delay.
    pub(super) lag: FixedLag,
    /// The filter's latest step and the detector's latest score.
    last: (FilterStep, f64),
    /// Frames are read by perception alone (see [`Stages::render_for_perception`]).
    perception_only: bool,
}

/// What the robot's stages made of one step's readings.
struct Processed {
    step: usize,
    frame: Option<image::RgbImage>,
    measurement: Option<Measurement>,
    filter: FilterStep,
    detector: DetectorStep,
}

impl<'a> Stages<'a> {
    pub(super) fn new(
        s: &'a Scenario,
        world: &'a World,
        plant: Plant,
        planner: plan::Planner,
        detector: Option<Box<dyn FaultDetector + 'a>>,
    ) -> Result<Self, String> {
        let map = SlipMap::for_run(s, world);
        let around = WorldPlanner {
            scenario: s,
            world,
            planner,
        };
        // A saved slip map routes the run from its first step.
        let first = around.first_route(&map);
        let planner = around.planner;
        let path = first.clone().unwrap_or_else(|| planner.plan().path);
        let monitor = crate::control::Monitor::new(planner.prep().collider(), s);
        let robot = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
        let start = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
        let detector: Box<dyn FaultDetector + 'a> = match detector {
            Some(d) => d,
            None if s.detector.kind == DetectorKind::External => {
                Box::new(External::start(s, plant.camera().model())?)
            }
            None => Box::new(Detector::new(&s.detector)),
        };
        let filter =
            ParticleFilter::new(&s.filter, robot, s.dt, start, rng::derive(s.seed, "filter"));
        let last = (
            FilterStep::before_first(start, filter.covariance(), filter.len()),
            0.0,
        );
        Ok(Stages {
            s,
            robot,
            plant,
            filter,
            filters_made: 1,
            detector,
            alarmed: false,
            user_diagnosis: None,
            diagnoser: Diagnoser::new(s),
            first_diagnosis: None,
            supervisor: Supervisor::new(
                s,
                &path,
                WorldPlanner {
                    scenario: s,
                    world,
                    planner,
                },
            )
            .with_slip_map(map)
            .with_monitor(monitor),
            estimate: start,
            detection: None,
            stopped_at: None,
            events: Vec::new(),
            goal_logged: false,
            replanned: first.into_iter().collect(),
            last_reseed: None,
            declared: None,
            lag: FixedLag::new(camera::CameraClock::max_delay_steps(&s.camera, s.dt)),
            last,
            perception_only: false,
        })
    }

    /// One control step `k` (1-based), stage by stage. `command` replaces the
    /// controller's wheel speeds for the step when given (the controller still runs, so
    /// it can take over again).
    pub(super) fn step(
        &mut self,
        k: usize,
        command: Option<[f64; 2]>,
    ) -> Result<StepRecord, String> {
        let t_start = (k - 1) as f64 * self.s.dt;
        let planned = self.supervisor.command(t_start, self.estimate);
        let cmd = command.unwrap_or(planned);
        let hint = self.perception_only.then_some(self.estimate);
        let world = self.plant.step_for(cmd, hint);
        let SimStep { sensed, truth } = world.sim;
        self.lag.push(Pending {
            step: k,
            command: cmd,
            sensed,
            hint: self.estimate,
            frame: None,
            measured: None,
        });
        for f in world.frames {
            self.lag.attach(f);
        }
        for z in world.poses {
            self.lag.attach_pose(z);
        }
        let processed = match self.lag.pop_ready(k) {
            Some(p) => Some(self.robot_step(p)?),
            None => None,
        };
        let (fs, score) = &self.last;
        let ds = processed.as_ref().map_or(
            DetectorStep {
                score: *score,
                alarm: self.alarmed,
                first_alarm: false,
            },
            |p| p.detector,
        );
        let input = self.s.filter.input;
        let now = |pose| {
            self.lag
                .predict(&self.robot, pose, self.s.dt, |p| pick(input, p))
        };
        self.estimate = now(fs.estimate);
        let measured = processed
            .as_ref()
            .and_then(|p| p.measurement)
            .map(|m| now(m.pose));
        let directive = self.supervise(k, sensed.t, self.estimate, &ds, measured);
        let fresh = processed.as_ref().map(|p| &p.filter);
        self.apply(k, sensed.t, fresh, directive)?;
        let (mut frame, measurement, step) = match processed {
            Some(p) => (p.frame, p.measurement, Some(p.step)),
            None => (None, None, None),
        };
        // Only perception read it: the frame (exact only where perception looked) is not
        // handed out, its buffer takes the next window.
        if self.perception_only
            && let Some(f) = frame.take()
        {
            self.plant.recycle(f);
        }
        Ok(StepRecord {
            step: k,
            command: cmd,
            sensed,
            truth,
            frame,
            measurement,
            processed: step,
            filter: self.last.0.clone(),
            estimate: self.estimate,
            detector: ds,
        })
    }

    /// The robot's stages on one step's readings (perception → filter → diagnosis →
    /// detector), in time order behind the camera's lag.
    fn robot_step(&mut self, p: Pending) -> Result<Processed, String> {
        let Pending {
            step: k,
            command: cmd,
            sensed,
            hint,
            frame,
            measured,
        } = p;
        let measurement = measured.or_else(|| self.perceive(frame.as_ref(), hint));
        let z = measurement.map(|m| Observation {
            pose: m.pose,
            cov: Some(m.cov),
        });
        let u = pick_input(self.s.filter.input, sensed.encoders, cmd);
        let fs = self.filter.step(u, z.as_ref());
        let dg = self.diagnoser.observe(&DiagInput {
            camera: z.as_ref(),
            encoders: sensed.encoders,
            commands: cmd,
            effort: sensed.effort,
        });
        let wants_frame = self.detector.wants_frames();
        let mut answer = self.detector.step(&StepInput {
            step: k,
            sensed,
            commands: cmd,
            measurement: z.as_ref(),
            filter: &fs,
            loop_nis: dg.loop_nis,
            frame: frame.as_ref().filter(|_| wants_frame),
        })?;
        if let Some(diagnosis) = self.declared.take() {
            answer.alarm = true;
            if diagnosis.is_some() {
                self.user_diagnosis = diagnosis;
            }
        }
        let first_alarm = answer.alarm && !self.alarmed;
        self.alarmed |= answer.alarm;
        if self.alarmed
            && let Some(d) = answer.diagnosis
        {
            self.user_diagnosis = Some(d.to_diagnosis());
        }
        let ds = DetectorStep {
            score: answer.score,
            alarm: self.alarmed,
            first_alarm,
        };
        if ds.first_alarm {
            self.diagnoser.alarm();
            // The model is known to be wrong now: lean on the camera from the next step.
            self.filter.set_fault_declared(true);
        }
        self.last = (fs.clone(), ds.score);
        Ok(Processed {
            step: k,
            frame,
            measurement,
            filter: fs,
            detector: ds,
        })
    }

    /// Whether nothing but perception reads the camera frames (the caller knows its
    /// recorders; the detector says whether it takes frames): then each frame is rendered
    /// only where perception reads it, around the belief it searches from.
    pub(super) fn render_for_perception(&mut self, on: bool) {
        self.perception_only = on && !self.detector.wants_frames();
    }

    /// Declare a fault from outside the detector (e.g. a Python detector driving the
    /// step API); `diagnosis` replaces the bank's when given. Takes effect at the next step.
    pub(super) fn declare_fault(&mut self, diagnosis: Option<Diagnosis>) {
        self.declared = Some(diagnosis);
    }

    /// The diagnosis in force: the detector's own when it gave one, else the bank's.
    pub(super) fn diagnosis(&self) -> Diagnosis {
        self.user_diagnosis
            .clone()
            .unwrap_or_else(|| self.diagnoser.current())
    }

    /// Perception: the pose read from the frame's pixels (the robot knows its camera's
    /// calibration, and where it believes it is to start the search).
    fn perceive(&self, frame: Option<&image::RgbImage>, hint: Pose) -> Option<Measurement> {
        frame.and_then(|f| camera::perceive(f, self.plant.camera().model(), Some(hint)))
    }

    /// What the robot concludes about a fault, as the supervisor needs it: the
    /// diagnosis (final once settled; a detector's own diagnosis is final as given), from
    /// the first detection on.
    fn verdict(&self) -> Option<Verdict> {
        self.detection.is_some().then(|| {
            let d = self.diagnosis();
            Verdict {
                kind: d.kind,
                what: d.describe(),
                settled: self.user_diagnosis.is_some() || self.diagnoser.settled(),
                confidence: d.confidence,
            }
        })
    }

    /// The supervisor's step: what it directs the other stages to do.
    fn supervise(
        &mut self,
        k: usize,
        t: f64,
        estimate: Pose,
        ds: &DetectorStep,
        measured: Option<Pose>,
    ) -> Directive {
        if ds.first_alarm && self.detection.is_none() {
            self.detection = Some(k);
        }
        if self.detection.is_some()
            && self.first_diagnosis.is_none()
            && (self.user_diagnosis.is_some() || self.diagnoser.settled())
        {
            self.first_diagnosis = Some(self.diagnosis());
        }
        let verdict = self.verdict();
        self.supervisor.update(&StepReport {
            step: k,
            t,
            first_alarm: ds.first_alarm,
            score: ds.score,
            estimate,
            measured,
            verdict: verdict.as_ref(),
        })
    }

    /// Carry out the supervisor's directive on the filter, the detector and the record:
    /// the one place a step's cross-stage effects happen.
    fn apply(
        &mut self,
        k: usize,
        t: f64,
        fresh: Option<&FilterStep>,
        d: Directive,
    ) -> Result<(), String> {
        let reseeded = fresh.is_some_and(|fs| fs.recovered || fs.relocked);
        // One event per stretch of consecutive re-seeds (tracking re-seeds every step).
        if reseeded && self.last_reseed != Some(k - 1) {
            let detail = if self.filter.fault_declared() {
                "particle cloud re-seeded around the camera pose (tracking the camera after the declared fault)"
            } else {
                "particle cloud re-seeded around the camera pose"
            };
            self.events.push(Event {
                step: k,
                t,
                kind: EventKind::Relocked,
                detail: detail.into(),
            });
        }
        if reseeded {
            self.last_reseed = Some(k);
        }
        self.events.extend(d.events);
        if let Some(pose) = d.reseed_filter {
            self.filter = ParticleFilter::new(
                &self.s.filter,
                self.robot,
                self.s.dt,
                pose,
                rng::derive(self.s.seed, &format!("filter-{}", self.filters_made)),
            );
            self.filters_made += 1;
            self.estimate = pose;
            // Still on the slipping floor until re-armed: keep tracking the camera.
            self.filter.set_fault_declared(!d.rearm_detector);
            // The new filter starts now: readings still waiting predate it.
            self.lag.clear();
        }
        if d.rearm_detector {
            self.filter.set_fault_declared(false);
            self.detector.rearm(REARM_WARMUP_STEPS)?;
            self.alarmed = false;
            self.user_diagnosis = None;
            self.diagnoser.reset();
        }
        if let Some(path) = d.new_path {
            self.replanned.push(path);
        }
        if self.stopped_at.is_none() && self.supervisor.mode().is_final() {
            self.stopped_at = Some(k);
        }
        if self.supervisor.goal_reached() && !self.goal_logged {
            self.goal_logged = true;
            self.events.push(Event {
                step: k,
                t,
                kind: EventKind::GoalReached,
                detail: "goal reached".into(),
            });
        }
        Ok(())
    }

    /// The caption lines of a view frame.
    pub(super) fn caption(&self, out: &StepRecord) -> Vec<String> {
        let mode = self.supervisor.mode();
        let status = match self.detection {
            Some(step) => format!(
                "FAULT DECLARED at {:.1} s by {}",
                step as f64 * self.s.dt,
                self.s.detector.kind.as_str(),
            ),
            None if out.frame.is_none() => "frame dropped".into(),
            None => "nominal".into(),
        };
        let mut lines = vec![
            format!("{status}  [{}]", mode.label()),
            format!(
                "score {:.2} / {:.2}   N_eff {:.0}   replans {}",
                out.detector.score,
                self.detector.threshold(),
                out.filter.n_eff,
                self.supervisor.replans()
            ),
        ];
        if self.detection.is_some() {
            lines.push(self.diagnosis().caption());
        }
        lines
    }
}

/// What drives Eq. 1: the encoders or the commands (`filter.input`).
fn pick_input(input: FilterInput, encoders: [f64; 2], commands: [f64; 2]) -> [f64; 2] {
    match input {
        FilterInput::Encoders => encoders,
        FilterInput::Commands => commands,
    }
}

fn pick(input: FilterInput, p: &Pending) -> [f64; 2] {
    pick_input(input, p.sensed.encoders, p.command)
}

//! A run as a session: step it yourself, or let [`simulate`] run it to the end.
//!
//! [`Session::step`] advances the world and the robot's stages one control step and
//! records it (trace row, frames, Foxglove log); [`Session::finish`] scores the run
//! and returns what [`simulate`] returns. Between steps a caller may drive the wheels
//! itself (a command per step) and declare a fault from outside
//! ([`Session::declare_fault`]): the Python step API and Gymnasium environment are
//! this, and a run stepped with no commands is bit-identical to [`simulate`].
//!
//! The run ends when the robot has come to rest at the goal, or a short tail after it
//! stopped for good, or at `duration`. That end is the harness's judgment and reads
//! ground truth (the true speed), as the recorder does; no stage of the robot does.

use super::plant::{Plant, Recorded};
use super::record::{FrameInput, FrameRecorder};
use super::step_loop::{Stages, StepRecord};
use super::summary::{Detection, ErrorStats, FaultRecord, Summary};
use super::supervisor::Circle;
use super::timing::{self, TruthStep};
use super::trace::TraceRow;
use super::viewer_log::ViewerLog;
use crate::detect::FaultDetector;
use crate::diagnose::Diagnosis;
use crate::model::Pose;
use crate::plan::{self, Plan};
use crate::scenario::{FramesKind, Scenario};
use crate::sim::{self, ResolvedFault};
use crate::viewer;
use crate::world::World;

/// Steps simulated after the robot stops for good, so the stop shows in the trace.
const HALT_TAIL_S: f64 = 2.0;
/// At the goal, the run ends once the robot moves slower than this, m/s.
const AT_REST_SPEED: f64 = 0.02;

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct LoopOptions {
    /// Which frames to write, and where (`frames/` under this folder).
    pub frames: Option<(FramesKind, std::path::PathBuf)>,
    /// Show a progress bar (only when stderr is a terminal).
    pub progress: bool,
    /// Also write a Foxglove log (`run.mcap`) to this path.
    pub mcap: Option<std::path::PathBuf>,
    /// The map's planning preprocessing, when the caller shares one between runs on the
    /// same map and footprint ([`plan::prep_for`]); built afresh otherwise.
    pub prep: Option<std::sync::Arc<plan::MapPrep>>,
    /// Keep the robot's sensor streams ([`RunData::sensors`], `sensors.csv`).
    pub sensors: bool,
    /// Hand out whole camera frames in each [`StepRecord::frame`] (the step API's frames).
    /// Without it, and when nothing else of the run reads frames (no frames or log
    /// written, a detector that takes none), frames are rendered only where perception
    /// reads them: the same measurements and outputs, faster, and each record's `frame`
    /// is `None`.
    pub keep_frames: bool,
}

/// Everything a run produced.
pub struct RunData {
    pub summary: Summary,
    pub rows: Vec<TraceRow>,
    pub plan: Plan,
    /// Every route replanned during the run, in order.
    pub replanned: Vec<Vec<[f64; 2]>>,
    /// The slip zones learned and planned around (the last replan's view of the map).
    pub learned: Vec<Circle>,
    /// What the robot learned about the floor (started from `[planner] slip_map`).
    pub slip_map: super::slipmap::SlipMap,
    pub faults: Vec<ResolvedFault>,
    pub threshold: f64,
    pub detector: String,
    /// What the Foxglove log holds, when one was written.
    pub mcap: Option<viewer::LogStats>,
    /// The step the robot stopped for good (halt, endogenous fault, gave up), if it did.
    pub stopped_at: Option<usize>,
    /// The robot's sensor streams a step at a time, as a log to replay (when
    /// [`LoopOptions::sensors`] asked for them; else empty).
    pub sensors: Vec<Recorded>,
}

/// One output of a run besides the trace (frames, the Foxglove log, a progress bar):
/// fed every step, closed once at the end. A new output is a new implementation.
pub(super) trait Recorder {
    fn record(&mut self, out: &StepRecord, stages: &Stages) -> Result<(), String>;
    /// Close the output; say what it wrote in `written`.
    fn finish(self: Box<Self>, written: &mut Written) -> Result<(), String>;
}

/// What the recorders wrote, for the summary.
#[derive(Debug, Default)]
pub(super) struct Written {
    pub frames: usize,
    pub mcap: Option<viewer::LogStats>,
}

/// Camera and view frames (`frames/`).
struct Frames {
    rec: FrameRecorder,
    /// The first route, drawn until a replan replaces it.
    path: Vec<[f64; 2]>,
}

impl Recorder for Frames {
    fn record(&mut self, out: &StepRecord, stages: &Stages) -> Result<(), String> {
        let k = out.step;
        let particles = if self.rec.wants_view(k) {
            stages.filter.particles()
        } else {
            Vec::new()
        };
        let path = stages.replanned.last().unwrap_or(&self.path);
        let caption = stages.caption(out);
        self.rec.record(
            stages.plant.camera(),
            &FrameInput {
                step: k,
                t: k as f64 * stages.s.dt,
                frame: out.frame.as_ref(),
                true_pose: out.truth.pose,
                measured: out.measurement.map(|m| m.pose),
                estimate: out.estimate,
                particles: &particles,
                path,
                fault_declared: stages.detection.is_some(),
                fault_active: out.truth.faulty(),
                caption: &caption,
            },
        )
    }

    fn finish(self: Box<Self>, written: &mut Written) -> Result<(), String> {
        written.frames = self.rec.finish()?;
        Ok(())
    }
}

impl Recorder for ViewerLog<'_> {
    fn record(&mut self, out: &StepRecord, stages: &Stages) -> Result<(), String> {
        self.step(out, stages)
    }

    fn finish(self: Box<Self>, written: &mut Written) -> Result<(), String> {
        written.mcap = Some((*self).finish()?);
        Ok(())
    }
}

/// The terminal's progress bar (only when stderr is one).
struct Progress(indicatif::ProgressBar);

impl Recorder for Progress {
    fn record(&mut self, _: &StepRecord, _: &Stages) -> Result<(), String> {
        self.0.inc(1);
        Ok(())
    }

    fn finish(self: Box<Self>, _: &mut Written) -> Result<(), String> {
        self.0.finish_and_clear();
        Ok(())
    }
}

/// One run, stepped.
pub struct Session<'a> {
    s: &'a Scenario,
    stages: Stages<'a>,
    plan: Plan,
    faults: Vec<ResolvedFault>,
    recorders: Vec<Box<dyn Recorder + 'a>>,
    n_steps: usize,
    tail: usize,
    rows: Vec<TraceRow>,
    truth: Vec<TruthStep>,
    sensors: Option<Vec<Recorded>>,
    contacts: u64,
    over: bool,
}

impl<'a> Session<'a> {
    /// Start scenario `s` (already validated) on `world`, with the detector `[detector]`
    /// names, or `detector` in its place.
    pub fn new(
        s: &'a Scenario,
        world: &'a World,
        opts: &LoopOptions,
        detector: Option<Box<dyn FaultDetector + 'a>>,
    ) -> Result<Self, String> {
        let faults = sim::resolve_faults(s);
        let plant = Plant::new(s, world, &faults)?;
        Self::with_plant(s, world, opts, detector, plant, faults)
    }

    /// Start scenario `s` on a plant of the caller's (e.g. a recorded robot,
    /// [`Plant::recorded`]) whose injected faults are `faults`.
    pub fn with_plant(
        s: &'a Scenario,
        world: &'a World,
        opts: &LoopOptions,
        detector: Option<Box<dyn FaultDetector + 'a>>,
        plant: Plant,
        faults: Vec<ResolvedFault>,
    ) -> Result<Self, String> {
        let planner = match &opts.prep {
            Some(prep) => plan::Planner::with_prep(s, world, prep.clone()),
            None => plan::Planner::new(s, world),
        }
        .map_err(|e| format!("planning failed: {e}"))?;
        let plan = planner.plan();
        let mut stages = Stages::new(s, world, plant, planner, detector)?;
        let n_steps = (s.duration / s.dt).round() as usize;
        let mut recorders: Vec<Box<dyn Recorder + 'a>> = Vec::new();
        if let Some((kind, dir)) = &opts.frames
            && let Some(rec) = FrameRecorder::new(*kind, dir, s.output.every, &s.name)?
        {
            recorders.push(Box::new(Frames {
                rec,
                path: plan.path.clone(),
            }));
        }
        if let Some(path) = &opts.mcap {
            recorders.push(Box::new(ViewerLog::create(path, s, world, &plan, &stages)?));
        }
        let frames_read = opts.keep_frames || !recorders.is_empty();
        stages.render_for_perception(!frames_read);
        if let Some(bar) = super::progress_bar(opts.progress, n_steps as u64, "steps") {
            recorders.push(Box::new(Progress(bar)));
        }
        Ok(Session {
            s,
            stages,
            plan,
            faults,
            recorders,
            n_steps,
            tail: (HALT_TAIL_S / s.dt).round() as usize,
            rows: Vec::with_capacity(n_steps),
            truth: Vec::with_capacity(n_steps),
            sensors: opts.sensors.then(Vec::new),
            contacts: 0,
            over: n_steps == 0,
        })
    }

    /// The run has ended (goal reached and at rest, stopped for good, or `duration`).
    pub fn is_over(&self) -> bool {
        self.over
    }

    /// Steps taken so far.
    pub fn steps(&self) -> usize {
        self.rows.len()
    }

    /// The first plan (the route the robot set out on).
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Declare a fault from outside the detector, at the next step: as the detector's
    /// alarm (latched, recorded and acted on by `on_fault` the same way), with
    /// `diagnosis` in place of the bank's when given.
    pub fn declare_fault(&mut self, diagnosis: Option<Diagnosis>) {
        self.stages.declare_fault(diagnosis);
    }

    /// Take one control step and record it. `command` drives the wheels (rad/s) in place
    /// of the controller for this step; `None` lets the planner and controller drive.
    /// An error once the run is over.
    pub fn step(&mut self, command: Option<[f64; 2]>) -> Result<StepRecord, String> {
        if self.over {
            return Err(format!("the run is over after {} steps", self.rows.len()));
        }
        let k = self.rows.len() + 1;
        let out = self.stages.step(k, command)?;
        self.record(&out)?;
        let at_rest = self.stages.supervisor.goal_reached() && out.truth.speed() < AT_REST_SPEED;
        let tail_done = self.stages.stopped_at.is_some_and(|h| k >= h + self.tail);
        self.over = at_rest || tail_done || k >= self.n_steps;
        Ok(out)
    }

    /// The trace row and the truth the metrics need, then every other recorder.
    fn record(&mut self, out: &StepRecord) -> Result<(), String> {
        self.contacts = out.truth.contacts;
        self.rows.push(trace_row(self.s.dt, out));
        if let Some(log) = self.sensors.as_mut() {
            log.push(Recorded {
                sensed: out.sensed,
                command: out.command,
                camera: None,
                fault: out.truth.faulty(),
            });
            // The camera pose the stages used, filed with the step that took it.
            if let (Some(j), Some(m)) = (out.processed, out.measurement) {
                log[j - 1].camera = Some(m);
            }
        }
        self.truth.push(TruthStep {
            pose: out.truth.pose,
            encoders: out.sensed.encoders,
            faulty: out.truth.faulty(),
            alarm: self.stages.detection.is_some(),
            effort_deficit: (0..2)
                .map(|i| (out.sensed.effort[i] - out.truth.effort_delivered[i]).abs())
                .fold(0.0, f64::max),
        });
        for r in &mut self.recorders {
            r.record(out, &self.stages)?;
        }
        Ok(())
    }

    /// End the run (wherever it stands) and score it.
    pub fn finish(self) -> Result<RunData, String> {
        let Session {
            s,
            mut stages,
            plan,
            faults,
            recorders,
            rows,
            truth,
            sensors,
            contacts,
            ..
        } = self;
        let mut written = Written::default();
        for r in recorders {
            r.finish(&mut written)?;
        }
        stages.detector.finish(rows.len())?;
        let start = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
        let pixel = stages.plant.camera().model().meters_per_pixel();
        let grace = (timing::GRACE_S / s.dt).round() as usize;
        let timing = timing::compute(&truth, start, stages.robot, s.dt, pixel, grace);
        let summary = Summary {
            scenario: s.name.clone(),
            version: crate::VERSION.into(),
            seed: s.seed,
            dt: s.dt,
            steps: rows.len(),
            faults: faults
                .iter()
                .map(|f| FaultRecord {
                    kind: f.kind.as_str().into(),
                    wheel: f.wheel.as_str().into(),
                    start_s: f.start,
                    end_s: f.end,
                })
                .collect(),
            fault_onset_step: timing.onset_step,
            observable_step: timing.observable_step,
            detection: stages.detection.map(|step| {
                let diagnosis = stages
                    .first_diagnosis
                    .clone()
                    .unwrap_or_else(|| stages.diagnosis());
                detection_record(s, &timing, step, diagnosis)
            }),
            false_alarm: timing.false_alarm,
            missed: timing.missed,
            goal_reached: stages.supervisor.goal_reached(),
            halted: stages.stopped_at.is_some(),
            collisions: contacts,
            error: nominal_error(&rows, timing.onset_step),
            fault_end_step: timing.fault_end_step,
            time_s: rows.last().map_or(0.0, |r| r.t),
            path_length_m: plan.length,
            filter_recoveries: stages.filter.recoveries(),
            dropped_frames: stages.plant.frames_lost(),
            frames_written: written.frames,
            on_fault: s.detector.policy().as_str().into(),
            replans: stages.supervisor.replans(),
            events: stages.events.clone(),
            labels: None,
        };
        Ok(RunData {
            summary,
            rows,
            plan,
            learned: stages.supervisor.zones().to_vec(),
            slip_map: stages.supervisor.slip_map().clone(),
            replanned: stages.replanned,
            faults,
            threshold: stages.detector.threshold(),
            detector: stages.detector.describe(),
            mcap: written.mcap,
            stopped_at: stages.stopped_at,
            sensors: sensors.unwrap_or_default(),
        })
    }
}

/// Run scenario `s` (already validated) on `world` with the detector it names.
pub fn simulate(s: &Scenario, world: &World, opts: &LoopOptions) -> Result<RunData, String> {
    run_to_end(Session::new(s, world, opts, None)?)
}

/// Run scenario `s` (already validated) on `world` with a detector of the caller's
/// ([`crate::detect::FaultDetector`]) in place of the one `[detector]` names; the
/// `[detector]` table still sets `on_fault`. Scored exactly as [`simulate`] scores the
/// built-ins. [`crate::run::run_with`] loads and validates a scenario file first.
pub fn simulate_with<'a>(
    s: &'a Scenario,
    world: &'a World,
    opts: &LoopOptions,
    detector: Box<dyn FaultDetector + 'a>,
) -> Result<RunData, String> {
    run_to_end(Session::new(s, world, opts, Some(detector))?)
}

fn run_to_end(mut session: Session) -> Result<RunData, String> {
    while !session.is_over() {
        session.step(None)?;
    }
    session.finish()
}

fn trace_row(dt: f64, out: &StepRecord) -> TraceRow {
    let (k, st, fs) = (out.step, &out.truth, &out.filter);
    TraceRow {
        step: k,
        t: k as f64 * dt,
        true_pose: [st.pose.x, st.pose.y, st.pose.theta],
        meas: out.measurement.map(|m| [m.pose.x, m.pose.y, m.pose.theta]),
        est: [out.estimate.x, out.estimate.y, out.estimate.theta],
        error: out.estimate.distance(&st.pose),
        n_eff: fs.n_eff,
        score: out.detector.score,
        fault_active: st.faulty(),
        fault_detected: out.detector.alarm,
        enc: out.sensed.encoders,
        cmd: out.command,
        nis: fs.nis,
        log_likelihood: fs.log_likelihood,
        on_slippery_floor: st.on_slippery_floor,
        in_contact: st.in_contact,
        innovation: fs.innovation,
    }
}

fn detection_record(
    s: &Scenario,
    timing: &timing::Timing,
    step: usize,
    diagnosis: Diagnosis,
) -> Detection {
    let latency = timing.onset_step.map(|o| step as i64 - o as i64);
    let latency_observable = timing.observable_step.map(|o| step as i64 - o as i64);
    Detection {
        detector: s.detector.kind.as_str().to_string(),
        step,
        time_s: step as f64 * s.dt,
        latency_steps: latency,
        latency_s: latency.map(|l| l as f64 * s.dt),
        latency_observable_steps: latency_observable,
        latency_observable_s: latency_observable.map(|l| l as f64 * s.dt),
        diagnosis: Some(diagnosis),
    }
}

/// Position error of the estimate before onset (the whole run without one).
fn nominal_error(rows: &[TraceRow], onset: Option<usize>) -> ErrorStats {
    let end = onset.map_or(rows.len(), |o| o - 1).min(rows.len());
    let nominal = &rows[..end];
    ErrorStats {
        mean_nominal_m: if nominal.is_empty() {
            0.0
        } else {
            nominal.iter().map(|r| r.error).sum::<f64>() / nominal.len() as f64
        },
        max_nominal_m: nominal.iter().map(|r| r.error).fold(0.0, f64::max),
    }
}

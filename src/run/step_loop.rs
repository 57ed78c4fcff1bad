//! The step loop (docs/ARCHITECTURE.md): control → physics → encoders → camera →
//! perception → particle filter → detector → supervisor, recorded every step.
//!
//! Data flows one way: each stage gets the previous stage's outputs and
//! returns its own; `Stages::step` reads as the list of them. What happens
//! after a detection (halt, continue, or brake → diagnose → replan → drive on)
//! is the [`Supervisor`]'s state machine, not a branch here. The filter,
//! detector and supervisor see only encoder readings, commands and what
//! perception made of the pixels; ground truth goes to the recorder.

use super::record::{FrameInput, FrameRecorder};
use super::replan::WorldPlanner;
use super::slipmap::SlipMap;
use super::summary::{Detection, ErrorStats, Event, EventKind, FaultRecord, Summary};
use super::supervisor::{Circle, StepReport, Supervisor, Verdict};
use super::timing::{self, TruthStep};
use super::trace::TraceRow;
use crate::camera::{self, Camera, Measurement};
use crate::detect::{Detector, DetectorKind, FaultDetector, StepInput, external::External};
use crate::diagnose::{DiagInput, DiagKind, Diagnoser, Diagnosis};
use crate::filter::{FilterStep, Observation, ParticleFilter};
use crate::model::{DiffDrive, Pose};
use crate::plan::{self, Plan};
use crate::rng;
use crate::scenario::{FilterInput, FramesKind, Scenario};
use crate::sim::{self, ResolvedFault, Sim, SimStep};
use crate::viewer;
use crate::world::World;
use std::path::Path;

/// Steps simulated after the robot stops for good, so the stop shows in the trace.
const HALT_TAIL_S: f64 = 2.0;
/// A detection up to this long after the fault window still counts (later, the fault is missed).
const GRACE_S: f64 = 2.0;
/// Warm-up of a detector re-armed after a replan, steps (the re-seeded filter
/// starts at the camera pose, so it converges at once).
const REARM_WARMUP_STEPS: usize = 5;

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct LoopOptions {
    /// Which frames to write, and where (`frames/` under this folder).
    pub frames: Option<(FramesKind, std::path::PathBuf)>,
    /// Show a progress bar (only when stderr is a terminal).
    pub progress: bool,
    /// Also write a Foxglove log (`run.mcap`) to this path.
    pub mcap: Option<std::path::PathBuf>,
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
    pub slip_map: SlipMap,
    pub faults: Vec<ResolvedFault>,
    pub threshold: f64,
    pub detector: String,
    /// What the Foxglove log holds, when one was written.
    pub mcap: Option<viewer::LogStats>,
    /// The step the robot stopped for good (halt, endogenous fault, gave up), if it did.
    pub stopped_at: Option<usize>,
}

/// What one step's stages produced, for the record.
struct StepOutput {
    cmd: [f64; 2],
    st: SimStep,
    frame: Option<image::RgbImage>,
    measurement: Option<Measurement>,
    fs: FilterStep,
    ds: DetectorStep,
}

/// The detector's answer of one step, with the loop's latch.
#[derive(Debug, Clone, Copy)]
struct DetectorStep {
    score: f64,
    /// From the first alarm on (until a re-arm).
    alarm: bool,
    /// Only on the step the alarm was first raised.
    first_alarm: bool,
}

/// The stages of the loop and the state they carry from step to step.
struct Stages<'a> {
    s: &'a Scenario,
    robot: DiffDrive,
    physics: Sim,
    cam: Camera,
    cam_rng: rng::Stream,
    filter: ParticleFilter,
    filters_made: u64,
    detector: Box<dyn FaultDetector + 'a>,
    /// The detector's alarm, latched (cleared by a re-arm).
    alarmed: bool,
    /// The detector's own diagnosis, from the alarm on (its latest), when it gives one.
    user_diagnosis: Option<Diagnosis>,
    diagnoser: Diagnoser,
    /// The diagnosis of the first detection, once settled.
    first_diagnosis: Option<Diagnosis>,
    supervisor: Supervisor<WorldPlanner<'a>>,
    estimate: Pose,
    /// The step of the first detection.
    detection: Option<usize>,
    /// The step the robot stopped for good, if it did.
    stopped_at: Option<usize>,
    events: Vec<Event>,
    goal_logged: bool,
    replanned: Vec<Vec<[f64; 2]>>,
    /// The last step whose filter step re-seeded the cloud.
    last_reseed: Option<usize>,
}

impl<'a> Stages<'a> {
    fn new(
        s: &'a Scenario,
        world: &'a World,
        faults: &[ResolvedFault],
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
        let robot = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
        let start = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
        let cam = Camera::try_new(s, world).map_err(|e| e.to_string())?;
        let detector: Box<dyn FaultDetector + 'a> = match detector {
            Some(d) => d,
            None if s.detector.kind == DetectorKind::External => {
                Box::new(External::start(s, cam.model())?)
            }
            None => Box::new(Detector::new(&s.detector)),
        };
        Ok(Stages {
            s,
            robot,
            physics: Sim::new(s, world, faults),
            cam,
            cam_rng: rng::stream(s.seed, "camera"),
            filter: ParticleFilter::new(
                &s.filter,
                robot,
                s.dt,
                start,
                rng::derive(s.seed, "filter"),
            ),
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
            .with_slip_map(map),
            estimate: start,
            detection: None,
            stopped_at: None,
            events: Vec::new(),
            goal_logged: false,
            replanned: first.into_iter().collect(),
            last_reseed: None,
        })
    }

    /// One control step `k` (1-based), stage by stage.
    fn step(&mut self, k: usize) -> Result<StepOutput, String> {
        let t_start = (k - 1) as f64 * self.s.dt;
        let cmd = self.supervisor.command(t_start, self.estimate);
        let st = self.physics.step(cmd);
        let (frame, measurement) = self.sense(&st);
        let z = measurement.map(|m| Observation {
            pose: m.pose,
            cov: Some(m.cov),
        });
        let u = match self.s.filter.input {
            FilterInput::Encoders => st.encoders,
            FilterInput::Commands => cmd,
        };
        let fs = self.filter.step(u, z.as_ref());
        let dg = self.diagnoser.observe(&DiagInput {
            camera: z.as_ref(),
            encoders: st.encoders,
            commands: cmd,
            effort: st.effort,
        });
        let wants_frame = self.detector.wants_frames();
        let answer = self.detector.step(&StepInput {
            step: k,
            t: st.t,
            encoders: st.encoders,
            commands: cmd,
            effort: st.effort,
            measurement: z.as_ref(),
            filter: &fs,
            loop_nis: dg.loop_nis,
            frame: frame.as_ref().filter(|_| wants_frame),
        })?;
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
        self.estimate = fs.estimate;
        self.supervise(k, &st, &fs, &ds, measurement.map(|m| m.pose))?;
        Ok(StepOutput {
            cmd,
            st,
            frame,
            measurement,
            fs,
            ds,
        })
    }

    /// The diagnosis in force: the detector's own when it gave one, else the bank's.
    fn diagnosis(&self) -> Diagnosis {
        self.user_diagnosis
            .clone()
            .unwrap_or_else(|| self.diagnoser.current())
    }

    /// Camera and perception: the frame, and the pose read from its pixels.
    fn sense(&mut self, st: &SimStep) -> (Option<image::RgbImage>, Option<Measurement>) {
        let frame = self.cam.render_at(st.pose, st.t, &mut self.cam_rng);
        let m = frame
            .as_ref()
            .and_then(|f| camera::perceive(f, self.cam.model(), Some(self.estimate)));
        (frame, m)
    }

    /// What the robot concludes about a fault, as the supervisor needs it: the
    /// diagnosis (final once settled; a detector's own diagnosis is final as given), from
    /// the first detection on.
    fn verdict(&self) -> Option<Verdict> {
        self.detection.is_some().then(|| {
            let d = self.diagnosis();
            // Only a diagnosed hardware fault stops the robot: an unclear one may still be
            // the floor, and planning around the place is then worth a try.
            let endogenous = matches!(d.kind, DiagKind::Actuator | DiagKind::Encoder);
            Verdict {
                exogenous: !endogenous,
                what: d.caption().trim_start_matches("diagnosis: ").to_string(),
                settled: self.user_diagnosis.is_some() || self.diagnoser.settled(),
            }
        })
    }

    /// The supervisor's step, and what it directs the other stages to do.
    fn supervise(
        &mut self,
        k: usize,
        st: &SimStep,
        fs: &FilterStep,
        ds: &DetectorStep,
        measured: Option<Pose>,
    ) -> Result<(), String> {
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
        let d = self.supervisor.update(&StepReport {
            step: k,
            t: st.t,
            first_alarm: ds.first_alarm,
            score: ds.score,
            estimate: fs.estimate,
            measured,
            verdict: verdict.as_ref(),
        });
        // One event per stretch of consecutive re-seeds (tracking re-seeds every step).
        if (fs.recovered || fs.relocked) && self.last_reseed != Some(k - 1) {
            let detail = if self.filter.fault_declared() {
                "particle cloud re-seeded around the camera pose (tracking the camera after the declared fault)"
            } else {
                "particle cloud re-seeded around the camera pose"
            };
            self.events.push(Event {
                step: k,
                t: st.t,
                kind: EventKind::Relocked,
                detail: detail.into(),
            });
        }
        if fs.recovered || fs.relocked {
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
                t: st.t,
                kind: EventKind::GoalReached,
                detail: "goal reached".into(),
            });
        }
        Ok(())
    }

    /// The caption lines of a view frame.
    fn caption(&self, out: &StepOutput) -> Vec<String> {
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
                out.ds.score,
                self.detector.threshold(),
                out.fs.n_eff,
                self.supervisor.replans()
            ),
        ];
        if self.detection.is_some() {
            lines.push(self.diagnosis().caption());
        }
        lines
    }
}

/// Run scenario `s` (already validated) on `world` with the detector it names.
pub fn simulate(s: &Scenario, world: &World, opts: &LoopOptions) -> Result<RunData, String> {
    run_loop(s, world, opts, None)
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
    run_loop(s, world, opts, Some(detector))
}

fn run_loop<'a>(
    s: &'a Scenario,
    world: &'a World,
    opts: &LoopOptions,
    detector: Option<Box<dyn FaultDetector + 'a>>,
) -> Result<RunData, String> {
    let faults = sim::resolve_faults(s);
    let planner = plan::Planner::new(s, world).map_err(|e| format!("planning failed: {e}"))?;
    let plan = planner.plan();
    let mut stages = Stages::new(s, world, &faults, planner, detector)?;
    let mut frames = match &opts.frames {
        Some((kind, dir)) => FrameRecorder::new(*kind, dir, s.output.every, &s.name)?,
        None => None,
    };
    let mut log = match &opts.mcap {
        Some(path) => Some(ViewerLog::create(path, s, world, &plan, &stages)?),
        None => None,
    };
    let n_steps = (s.duration / s.dt).round() as usize;
    let tail = (HALT_TAIL_S / s.dt).round() as usize;
    let progress = progress_bar(opts.progress, n_steps as u64, "steps");
    let mut rows = Vec::with_capacity(n_steps);
    let mut truth = Vec::with_capacity(n_steps);
    let mut dropped = 0;
    let mut contacts = 0;
    for k in 1..=n_steps {
        let out = stages.step(k)?;
        contacts = out.st.contacts;
        dropped += usize::from(out.frame.is_none());
        if let Some(rec) = frames.as_mut() {
            let particles = if rec.wants_view(k) {
                stages.filter.particles()
            } else {
                Vec::new()
            };
            let path = stages.replanned.last().unwrap_or(&plan.path);
            let caption = stages.caption(&out);
            rec.record(
                &stages.cam,
                &FrameInput {
                    step: k,
                    t: k as f64 * s.dt,
                    frame: out.frame.as_ref(),
                    true_pose: out.st.pose,
                    measured: out.measurement.map(|m| m.pose),
                    estimate: out.fs.estimate,
                    particles: &particles,
                    path,
                    fault_declared: stages.detection.is_some(),
                    fault_active: out.st.fault_active || out.st.on_slippery_floor,
                    caption: &caption,
                },
            )?;
        }
        if let Some(log) = log.as_mut() {
            log.step(k, &out, &stages)?;
        }
        let faulty = out.st.fault_active || out.st.on_slippery_floor;
        rows.push(trace_row(k, s.dt, &out, faulty));
        truth.push(TruthStep {
            pose: out.st.pose,
            encoders: out.st.encoders,
            faulty,
            alarm: stages.detection.is_some(),
            effort_deficit: (0..2)
                .map(|i| (out.st.effort[i] - out.st.effort_delivered[i]).abs())
                .fold(0.0, f64::max),
        });
        if let Some(p) = &progress {
            p.inc(1);
        }
        let v = out.st.velocity;
        let goal_done = stages.supervisor.goal_reached() && v[0].hypot(v[1]) < 0.02;
        if goal_done || stages.stopped_at.is_some_and(|h| k >= h + tail) {
            break;
        }
    }
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    stages.detector.finish(rows.len())?;
    let frames_written = match frames {
        Some(rec) => rec.finish()?,
        None => 0,
    };
    let mcap = log.map(|l| l.finish()).transpose()?;
    let start = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
    let pixel = stages.cam.model().meters_per_pixel();
    let grace = (GRACE_S / s.dt).round() as usize;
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
        dropped_frames: dropped,
        frames_written,
        on_fault: s.detector.policy().as_str().into(),
        replans: stages.supervisor.replans(),
        events: stages.events.clone(),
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
        mcap,
        stopped_at: stages.stopped_at,
    })
}

/// The Foxglove log of a run: every step, and the events, routes and learned zones
/// as they come.
struct ViewerLog<'w> {
    log: viewer::McapLog,
    world: &'w World,
    events_logged: usize,
    paths_logged: usize,
}

impl<'w> ViewerLog<'w> {
    fn create(
        path: &Path,
        s: &Scenario,
        world: &'w World,
        plan: &Plan,
        stages: &Stages,
    ) -> Result<Self, String> {
        let scene = viewer::Scene {
            name: &s.name,
            seed: s.seed,
            world,
            path: &plan.path,
            camera: stages.cam.model(),
            every: s.output.every.max(1),
            image: match s.output.mcap_image {
                crate::scenario::McapImage::Png => viewer::FrameCodec::Png,
                crate::scenario::McapImage::Jpeg => viewer::FrameCodec::Jpeg {
                    quality: s.output.mcap_jpeg_quality,
                },
            },
        };
        Ok(ViewerLog {
            log: viewer::McapLog::create(path, &scene).map_err(|e| e.to_string())?,
            world,
            events_logged: 0,
            paths_logged: 0,
        })
    }

    fn step(&mut self, k: usize, out: &StepOutput, stages: &Stages) -> Result<(), String> {
        let err = |e: viewer::LogError| e.to_string();
        let particles = if self.log.logs_frame(k) {
            stages.filter.particles()
        } else {
            Vec::new()
        };
        let t = k as f64 * stages.s.dt;
        self.log
            .step(&viewer::StepView {
                step: k,
                t,
                true_pose: out.st.pose,
                measured: out.measurement.map(|m| m.pose),
                estimate: out.fs.estimate,
                particles: &particles,
                frame: out.frame.as_ref(),
                score: out.ds.score,
                threshold: stages.detector.threshold(),
                nis: out.fs.nis,
                n_eff: out.fs.n_eff,
                alarm: out.ds.alarm,
                fault_active: out.st.fault_active || out.st.on_slippery_floor,
            })
            .map_err(err)?;
        for e in &stages.events[self.events_logged..] {
            let level = match e.kind {
                EventKind::Detected => viewer::Level::Error,
                EventKind::Halted | EventKind::GaveUp => viewer::Level::Warning,
                _ => viewer::Level::Info,
            };
            self.log
                .event(&viewer::Event {
                    t: e.t,
                    kind: e.kind.as_str(),
                    level,
                    message: e.detail.clone(),
                })
                .map_err(err)?;
        }
        self.events_logged = stages.events.len();
        if stages.replanned.len() > self.paths_logged {
            self.paths_logged = stages.replanned.len();
            if let Some(p) = stages.replanned.last() {
                self.log.path(t, p).map_err(err)?;
            }
            let mut w = self.world.clone();
            w.avoid.extend(
                stages
                    .supervisor
                    .zones()
                    .iter()
                    .enumerate()
                    .map(|(i, c)| super::replan::keep_out(i, c)),
            );
            self.log.zones(t, &w).map_err(err)?;
        }
        Ok(())
    }

    fn finish(self) -> Result<viewer::LogStats, String> {
        self.log.finish().map_err(|e| e.to_string())
    }
}

fn trace_row(k: usize, dt: f64, out: &StepOutput, faulty: bool) -> TraceRow {
    let (st, fs) = (&out.st, &out.fs);
    TraceRow {
        step: k,
        t: k as f64 * dt,
        true_pose: [st.pose.x, st.pose.y, st.pose.theta],
        meas: out.measurement.map(|m| [m.pose.x, m.pose.y, m.pose.theta]),
        est: [fs.estimate.x, fs.estimate.y, fs.estimate.theta],
        error: fs.estimate.distance(&st.pose),
        n_eff: fs.n_eff,
        score: out.ds.score,
        fault_active: faulty,
        fault_detected: out.ds.alarm,
        enc: st.encoders,
        cmd: out.cmd,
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
    Detection {
        detector: s.detector.kind.as_str().to_string(),
        step,
        time_s: step as f64 * s.dt,
        latency_steps: latency,
        latency_s: latency.map(|l| l as f64 * s.dt),
        latency_observable_steps: timing.observable_step.map(|o| step as i64 - o as i64),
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

/// A progress bar counting `len` `unit`s, only when enabled and stderr is a terminal
/// (quiet in CI and pipes).
pub fn progress_bar(enabled: bool, len: u64, unit: &str) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let p = indicatif::ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit} {{per_sec}} ETA {{eta}}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        p.set_style(style);
    }
    Some(p)
}

/// The position of step `k` in the rows (1-based steps).
pub fn pose_at(rows: &[TraceRow], k: usize) -> Option<[f64; 2]> {
    rows.get(k.checked_sub(1)?)
        .map(|r| [r.true_pose[0], r.true_pose[1]])
}

/// Write every output of a run into `dir`.
pub fn write_outputs(
    dir: &Path,
    world: &World,
    s: &Scenario,
    data: &RunData,
) -> std::io::Result<()> {
    use super::{io, plots, trace};
    std::fs::create_dir_all(dir)?;
    let json = serde_json::to_string_pretty(&data.summary).map_err(std::io::Error::other)?;
    io::write_atomic(&dir.join("summary.json"), (json + "\n").as_bytes())?;
    io::write_atomic(&dir.join("trace.csv"), trace::to_csv(&data.rows).as_bytes())?;
    let t: Vec<f64> = data.rows.iter().map(|r| r.t).collect();
    let err: Vec<f64> = data.rows.iter().map(|r| r.error).collect();
    let gap: Vec<Option<f64>> = data
        .rows
        .iter()
        .map(|r| r.meas.map(|m| (m[0] - r.est[0]).hypot(m[1] - r.est[1])))
        .collect();
    let score: Vec<f64> = data.rows.iter().map(|r| r.score).collect();
    let sm = &data.summary;
    let fault = sm.fault_onset_step.map(|o| {
        let end = sm.fault_end_step.unwrap_or(o);
        ((o - 1) as f64 * s.dt, end as f64 * s.dt)
    });
    plots::error_plot(
        &dir.join("error.png"),
        &plots::ErrorSeries {
            t: &t,
            error: &err,
            meas_gap: &gap,
            score: &score,
            threshold: data.threshold,
            detector: &data.detector,
            fault,
            detection_t: sm.detection.as_ref().map(|d| d.time_s),
        },
    )?;
    let truth: Vec<[f64; 2]> = data
        .rows
        .iter()
        .map(|r| [r.true_pose[0], r.true_pose[1]])
        .collect();
    let est: Vec<[f64; 2]> = data.rows.iter().map(|r| [r.est[0], r.est[1]]).collect();
    plots::trajectory_plot(
        &dir.join("trajectory.png"),
        world,
        &plots::TrajectorySeries {
            path: &data.plan.path,
            truth: &truth,
            estimate: &est,
            onset: sm.fault_onset_step.and_then(|k| pose_at(&data.rows, k)),
            detection: sm
                .detection
                .as_ref()
                .and_then(|d| pose_at(&data.rows, d.step)),
            goal: s.task.goal,
            replanned: &data.replanned,
            learned: &data
                .learned
                .iter()
                .map(|c| (c.center, c.radius))
                .collect::<Vec<_>>(),
            title: format!(
                "{} (seed {}): planned path, true and estimated tracks",
                s.name, s.seed
            ),
        },
    )?;
    io::write_png(
        &dir.join("roadmap.png"),
        &plan::render_roadmap(world, &data.plan, s),
    )?;
    let learned = sm.detection.as_ref().and_then(|d| {
        let what = d
            .diagnosis
            .as_ref()
            .map(|g| g.caption().trim_start_matches("diagnosis: ").to_string());
        super::learn::learn(&data.rows, d.step, s.dt, s.robot.half_axle, what)
    });
    if let Some(z) = learned {
        let text = super::learn::zone_file(&s.name, &world.avoid, &[z]);
        io::write_atomic(&dir.join("learned_zones.toml"), text.as_bytes())?;
    }
    data.slip_map.write(dir, world.grid.bounds())
}

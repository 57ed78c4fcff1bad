//! The step loop of DESIGN.md: control → physics → encoders → camera →
//! perception → particle filter → detector → halt, recorded every step.
//!
//! Data flows one way: each stage gets the previous stage's outputs and
//! returns its own. The filter and detector see only encoder readings and
//! what perception made of the pixels; ground truth goes to the recorder.

use super::summary::{Detection, ErrorStats, FaultRecord, Summary};
use super::timing::{self, TruthStep};
use super::trace::TraceRow;
use crate::camera::{self, Camera, FrameWriter, ViewOverlay};
use crate::control::Controller;
use crate::detect::Detector;
use crate::diagnose::{DiagInput, Diagnoser};
use crate::filter::{Observation, ParticleFilter};
use crate::model::{DiffDrive, Pose};
use crate::plan::{self, Plan, Trajectory};
use crate::rng;
use crate::scenario::{FilterInput, FramesKind, Scenario};
use crate::sim::{self, ResolvedFault, Sim};
use crate::world::World;
use std::path::Path;

/// Steps simulated after a halt, so the stop shows in the trace.
const HALT_TAIL_S: f64 = 2.0;
/// A detection up to this long after the fault window still counts (DESIGN.md).
const GRACE_S: f64 = 2.0;

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct LoopOptions {
    /// Which frames to write, and where (`frames/` under this folder).
    pub frames: Option<(FramesKind, std::path::PathBuf)>,
    /// Show a progress bar (only when stderr is a terminal).
    pub progress: bool,
}

/// Everything a run produced.
pub struct RunData {
    pub summary: Summary,
    pub rows: Vec<TraceRow>,
    pub plan: Plan,
    pub faults: Vec<ResolvedFault>,
    pub threshold: f64,
    pub detector: String,
}

/// Run scenario `s` (already validated) on `world`.
pub fn simulate(s: &Scenario, world: &World, opts: &LoopOptions) -> Result<RunData, String> {
    let faults = sim::resolve_faults(s);
    let plan = plan::plan(s, world).map_err(|e| format!("planning failed: {e}"))?;
    let mut controller = Controller::new(s, Trajectory::new(&plan.path, s));
    let mut physics = Sim::new(s, world, &faults);
    let cam = Camera::try_new(s, world).map_err(|e| e.to_string())?;
    let mut cam_rng = rng::stream(s.seed, "camera");
    let robot = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
    let start = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
    let mut filter =
        ParticleFilter::new(&s.filter, robot, s.dt, start, rng::derive(s.seed, "filter"));
    let mut detector = Detector::new(&s.detector);
    let mut diagnoser = Diagnoser::new(s);
    let writer = match &opts.frames {
        Some((kind, dir)) if *kind != FramesKind::None => Some((
            *kind,
            FrameWriter::new(&dir.join("frames")).map_err(|e| format!("{}: {e}", dir.display()))?,
        )),
        _ => None,
    };
    let every = s.output.every.max(1);

    let n_steps = (s.duration / s.dt).round() as usize;
    let grace = (GRACE_S / s.dt).round() as usize;
    let progress = progress_bar(opts.progress, n_steps as u64, "steps");
    let mut rows = Vec::with_capacity(n_steps);
    let mut truth = Vec::with_capacity(n_steps);
    let mut estimate = start;
    let mut detection: Option<(usize, Option<String>)> = None;
    let mut halt_until: Option<usize> = None;
    let mut dropped = 0;
    let mut frame_index = 0usize;
    let mut frame_steps = String::from("frame,step\n");
    let mut contacts = 0;
    for k in 1..=n_steps {
        let t_start = (k - 1) as f64 * s.dt;
        let halted = halt_until.is_some();
        let cmd = if halted {
            [0.0, 0.0]
        } else {
            controller.update(t_start, estimate)
        };
        let st = physics.step(cmd);
        contacts = st.contacts;
        let frame = cam.render_at(st.pose, st.t, &mut cam_rng);
        let measurement = frame
            .as_ref()
            .and_then(|f| camera::perceive(f, cam.model(), Some(estimate)));
        if frame.is_none() {
            dropped += 1;
        }
        let z = measurement.map(|m| Observation {
            pose: m.pose,
            cov: Some(m.cov),
        });
        let u = match s.filter.input {
            FilterInput::Encoders => st.encoders,
            FilterInput::Commands => cmd,
        };
        let fs = filter.step(u, z.as_ref());
        let dg = diagnoser.observe(&DiagInput {
            camera: z.as_ref(),
            encoders: st.encoders,
            commands: cmd,
            effort: st.effort,
        });
        let ds = detector.update_with_loop(&fs, z.as_ref(), dg.loop_nis);
        if ds.first_alarm {
            diagnoser.alarm();
        }
        if ds.first_alarm && detection.is_none() {
            detection = Some((k, ds.class.map(|c| c.to_string())));
            if s.detector.halt {
                halt_until = Some(k + (HALT_TAIL_S / s.dt).round() as usize);
            }
        }
        estimate = fs.estimate;

        if let Some((kind, w)) = &writer
            && k % every == 0
        {
            let view = matches!(kind, FramesKind::View | FramesKind::Both);
            let raw = matches!(kind, FramesKind::Camera | FramesKind::Both);
            if raw && let Some(f) = &frame {
                w.submit(format!("camera_{frame_index:05}.png"), f.clone());
            }
            if view {
                let particles = filter.particles();
                let base = frame
                    .clone()
                    .unwrap_or_else(|| cam.render_clean_at(st.pose, st.t));
                let overlay = ViewOverlay {
                    true_pose: st.pose,
                    measured: measurement.map(|m| m.pose),
                    estimate: Some(fs.estimate),
                    particles: &particles,
                    path: &plan.path,
                    fault_declared: detection.is_some(),
                    fault_active: st.fault_active || st.on_slippery_floor,
                };
                let mut img = camera::annotate(&base, cam.model(), &overlay);
                let status = match &detection {
                    Some((step, class)) => format!(
                        "FAULT DECLARED at {:.1} s by {}{}",
                        *step as f64 * s.dt,
                        s.detector.kind.as_str(),
                        class.as_deref().map_or(String::new(), |c| format!(": {c}"))
                    ),
                    None if frame.is_none() => "frame dropped".into(),
                    None => "nominal".into(),
                };
                let mut lines = vec![
                    format!("{}  t = {:.1} s  step {k}", s.name, k as f64 * s.dt),
                    status,
                    format!(
                        "score {:.2} / {:.2}   N_eff {:.0}",
                        ds.score,
                        detector.threshold(),
                        fs.n_eff
                    ),
                ];
                if detection.is_some() {
                    lines.push(diagnoser.current().caption());
                }
                super::plots::caption(&mut img, &lines).map_err(|e| format!("view frame: {e}"))?;
                w.submit(format!("view_{frame_index:05}.png"), img);
            }
            if raw || view {
                frame_steps += &format!("{frame_index},{k}\n");
                frame_index += 1;
            }
        }

        let faulty = st.fault_active || st.on_slippery_floor;
        rows.push(TraceRow {
            step: k,
            t: k as f64 * s.dt,
            true_pose: [st.pose.x, st.pose.y, st.pose.theta],
            meas: measurement.map(|m| [m.pose.x, m.pose.y, m.pose.theta]),
            est: [fs.estimate.x, fs.estimate.y, fs.estimate.theta],
            error: fs.estimate.distance(&st.pose),
            n_eff: fs.n_eff,
            score: ds.score,
            fault_active: faulty,
            fault_detected: ds.alarm,
            enc: st.encoders,
            cmd,
            nis: fs.nis,
            log_likelihood: fs.log_likelihood,
            on_slippery_floor: st.on_slippery_floor,
            in_contact: st.in_contact,
            innovation: fs.innovation,
        });
        truth.push(TruthStep {
            pose: st.pose,
            encoders: st.encoders,
            faulty,
            alarm: ds.alarm,
            effort_deficit: (0..2)
                .map(|i| (st.effort[i] - st.effort_delivered[i]).abs())
                .fold(0.0, f64::max),
        });
        if let Some(p) = &progress {
            p.inc(1);
        }
        let goal_done = controller.goal_reached() && st.velocity[0].hypot(st.velocity[1]) < 0.02;
        if goal_done || halt_until.is_some_and(|h| k >= h) {
            break;
        }
    }
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    let frames_written = match writer {
        Some((_, w)) => {
            if let Some((_, dir)) = &opts.frames {
                super::io::write_atomic(&dir.join("frames/index.csv"), frame_steps.as_bytes())
                    .map_err(|e| format!("frames/index.csv: {e}"))?;
            }
            w.finish().map_err(|e| format!("writing frames: {e}"))?
        }
        None => 0,
    };

    let pixel = cam.model().meters_per_pixel();
    let timing = timing::compute(&truth, start, robot, s.dt, pixel, grace);
    let nominal_end = timing.onset_step.map_or(rows.len(), |o| o - 1);
    let nominal = &rows[..nominal_end.min(rows.len())];
    let error = ErrorStats {
        mean_nominal_m: if nominal.is_empty() {
            0.0
        } else {
            nominal.iter().map(|r| r.error).sum::<f64>() / nominal.len() as f64
        },
        max_nominal_m: nominal.iter().map(|r| r.error).fold(0.0, f64::max),
    };
    let detection = detection.map(|(step, class)| {
        let latency = timing.onset_step.map(|o| step as i64 - o as i64);
        Detection {
            detector: s.detector.kind.as_str().to_string(),
            step,
            time_s: step as f64 * s.dt,
            latency_steps: latency,
            latency_s: latency.map(|l| l as f64 * s.dt),
            latency_observable_steps: timing.observable_step.map(|o| step as i64 - o as i64),
            class,
            diagnosis: Some(diagnoser.current()),
        }
    });
    let last = rows.last();
    let summary = Summary {
        scenario: s.name.clone(),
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
        detection,
        false_alarm: timing.false_alarm,
        missed: timing.missed,
        goal_reached: controller.goal_reached(),
        halted: halt_until.is_some(),
        collisions: contacts,
        error,
        fault_end_step: timing.fault_end_step,
        time_s: last.map_or(0.0, |r| r.t),
        path_length_m: plan.length,
        filter_recoveries: filter.recoveries(),
        dropped_frames: dropped,
        frames_written,
    };
    Ok(RunData {
        summary,
        rows,
        plan,
        faults,
        threshold: detector.threshold(),
        detector: detector.describe(),
    })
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
        super::learn::learn(&data.rows, d.step, s.dt, s.robot.radius, d.class.clone())
    });
    if let Some(z) = learned {
        let text = super::learn::zone_file(&s.name, &world.avoid, &[z]);
        io::write_atomic(&dir.join("learned_zones.toml"), text.as_bytes())?;
    }
    Ok(())
}

//! `slipwatch replay`: the robot's stages on a recorded robot's log.
//!
//! A log ([`csv_log`], `sensors.csv`) holds, a control step at a time, what a real robot
//! has: encoders, its commands, motor effort, and the camera pose taken at that step (with
//! its covariance) when there is one; optionally a fault label. Replay plays it back as the
//! plant of a [`Session`] ([`Plant::recorded`]) with the log's commands in place of the
//! controller's, so the particle filter, the diagnosis bank, the detector (a built-in or
//! `kind = "external"`) and the supervisor run exactly as in `slipwatch run`, behind the
//! same camera lag (`[camera] latency`, `latency_jitter` of the scenario), and write the
//! same `summary.json`, `trace.csv`, plots and (on request) Foxglove log. The robot's
//! parameters, `dt`, the filter, the detector and the map come from a scenario file.
//!
//! A log has no ground truth: the true-pose columns of the trace are empty, the pose
//! error is not scored and no step is claimed observable. With fault labels (the log's
//! `fault` column, or a label file, [`labels`]) the first labelled step is the onset and
//! detection is scored against it as `run` scores it (latency, false alarm, missed), and
//! the diagnosis against the labelled kind and wheel as a sweep scores it; without
//! labels nothing is claimed (`labels` in `summary.json`, [`LabelScore`]).
//!
//! A folder of logs replays like a sweep ([`folder`]): one row of the sweep's `runs.csv`
//! a log, the sweep's statistics over them.

pub mod csv_log;
pub mod folder;
pub mod labels;
pub mod mcap_log;

pub use mcap_log::Topics;

use crate::run::plant::{Plant, Recorded};
use crate::run::summary::LabelScore;
use crate::run::{LoopOptions, RunData, Session};
use crate::scenario::{FramesKind, Scenario};
use crate::sim::ResolvedFault;
use crate::sweep::stats::{self, RunRecord};
use crate::world::World;
use labels::Label;
use std::path::{Path, PathBuf};

/// Run the robot's stages of scenario `s` (already validated) on `log` (its `fault`
/// flags are the labels).
pub fn replay(
    s: &Scenario,
    world: &World,
    log: Vec<Recorded>,
    opts: &LoopOptions,
) -> Result<RunData, String> {
    replay_with_faults(s, world, log, opts, Vec::new())
}

/// [`replay`], the summary listing `faults` (the labelled intervals) as a run's lists
/// the faults it injected.
fn replay_with_faults(
    s: &Scenario,
    world: &World,
    log: Vec<Recorded>,
    opts: &LoopOptions,
    faults: Vec<ResolvedFault>,
) -> Result<RunData, String> {
    let mut s = s.clone();
    // The log's faults are its labels; the scenario injects none.
    s.faults.clear();
    s.duration = log.len() as f64 * s.dt;
    let commands: Vec<[f64; 2]> = log.iter().map(|r| r.command).collect();
    let plant = Plant::recorded(&s, world, log)?;
    let mut session = Session::with_plant(&s, world, opts, None, plant, faults)?;
    for c in commands {
        if session.is_over() {
            break;
        }
        session.step(Some(c))?;
    }
    session.finish()
}

/// A log as read: its steps, and whether it carries a `fault` label column.
pub struct Log {
    pub steps: Vec<Recorded>,
    pub labelled: bool,
}

/// Read a log by its extension: `.csv` ([`csv_log`]) or `.mcap` of ROS 2 messages on
/// `topics` ([`mcap_log`]; `dt` files camera poses with wheel steps).
pub fn read_log(path: &Path, topics: &Topics, dt: f64) -> Result<Log, String> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => {
            csv_log::read_labelled(path).map(|(steps, labelled)| Log { steps, labelled })
        }
        Some("mcap") => mcap_log::read(path, topics, dt).map(|steps| Log {
            steps,
            labelled: false,
        }),
        _ => Err(format!(
            "{}: unknown log format (expected .csv or .mcap, docs/FORMATS.md)",
            path.display()
        )),
    }
}

/// One replay scored: the run's data (its summary's `labels` filled in) and its row of a
/// sweep's `runs.csv` (`index`).
pub struct Scored {
    pub data: RunData,
    pub record: RunRecord,
}

/// Replay `log` with `file_labels` (a label file's intervals, replacing the log's
/// `fault` column) and score it as `run` and `sweep` score a run.
pub fn replay_scored(
    s: &Scenario,
    world: &World,
    mut log: Log,
    file_labels: Option<&[Label]>,
    opts: &LoopOptions,
    index: u64,
) -> Result<Scored, String> {
    let mut faults = Vec::new();
    let mut first: Option<Label> = None;
    let source = match file_labels {
        Some(l) => {
            labels::apply(&mut log.steps, l, s.dt);
            faults = labels::resolved(s, l);
            first = l.first().copied();
            "file"
        }
        None if log.labelled => "column",
        None => "none",
    };
    let mut data = replay_with_faults(s, world, log.steps, opts, faults)?;
    let scored = source != "none";
    if !scored {
        // Nothing to score against: an alarm is neither right nor a false alarm.
        data.summary.false_alarm = false;
        data.summary.missed = false;
    }
    let mut record = RunRecord::new(index, s.seed, first.as_ref().map(labels::spec).as_ref());
    match source {
        "column" => record.fault = stats::UNKNOWN_FAULT.into(),
        "none" => record.fault = stats::UNLABELLED.into(),
        _ => {}
    }
    record.fill(&data, s, world);
    // Re-locking and wall distance are judged against the true pose, which a log does
    // not have.
    (
        record.recovery_steps,
        record.recovery_windows,
        record.recovery_late,
        record.min_wall_distance,
    ) = (None, 0, 0, None);
    data.summary.labels = Some(LabelScore {
        source: source.into(),
        scored,
        detected: scored.then(|| record.detected()),
        false_alarm: scored.then_some(record.false_alarm),
        missed: scored.then_some(record.missed),
        diagnosis_right: record.diagnosis_right(),
    });
    Ok(Scored { data, record })
}

/// What `slipwatch replay` was asked to do besides the log and the scenario.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Output folder (default `out/<name>-replay/`).
    pub out: Option<PathBuf>,
    pub topics: Topics,
    /// `--log mcap`: also write the Foxglove log.
    pub mcap: bool,
    /// `--labels FILE`: the fault intervals of the log (one log only).
    pub labels: Option<PathBuf>,
    /// `--frames view`: view frames (the log has no camera images to write).
    pub frames: Option<FramesKind>,
}

/// `slipwatch replay LOG|DIR --scenario FILE [-o DIR]`: the exit code.
pub fn replay_command(log: &Path, scenario: &Path, o: &ReplayOptions) -> u8 {
    use crate::run::{io, load_or_report, own_run_folder, report};
    let Some(mut ls) = load_or_report(Some(scenario)) else {
        return 1;
    };
    ls.scenario.output.mcap |= o.mcap;
    if let Some(f) = o.frames {
        ls.scenario.output.frames = f;
    }
    let Some(world) = crate::run::validate_or_report(&ls) else {
        return 1;
    };
    if log.is_dir() {
        return folder::command(log, &ls.scenario, &world, o);
    }
    let fail = |e: String| {
        eprintln!("error: {e}");
        1
    };
    let s = &ls.scenario;
    let read = read_log(log, &o.topics, s.dt).and_then(|steps| {
        let file = o.labels.as_deref().map(labels::read).transpose()?;
        Ok((steps, file))
    });
    let (steps, file) = match read {
        Ok(r) => r,
        Err(e) => return fail(e),
    };
    let dir = o
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-replay", s.name)));
    let owned = match own_run_folder(&dir) {
        Ok(l) => l,
        Err(e) => return fail(e),
    };
    io::handle_interrupts(false);
    let wall = std::time::Instant::now();
    let opts = run_options(s, &dir, true);
    match replay_scored(s, &world, steps, file.as_deref(), &opts, 0) {
        Ok(r) => report(&dir, &world, s, &r.data, owned, wall),
        Err(e) => fail(format!("{}: {e}", log.display())),
    }
}

/// The loop options of a replay writing into `dir`: the Foxglove log when the scenario
/// asks for one, view frames when `[output] frames` asks for them.
fn run_options(s: &Scenario, dir: &Path, progress: bool) -> LoopOptions {
    // A log holds no camera images: of the frames, only the views can be drawn.
    let frames = match s.output.frames {
        FramesKind::View | FramesKind::Both => Some((FramesKind::View, dir.to_path_buf())),
        FramesKind::None | FramesKind::Camera => None,
    };
    LoopOptions {
        frames,
        progress,
        mcap: s.output.mcap.then(|| dir.join(crate::viewer::FILE_NAME)),
        ..LoopOptions::default()
    }
}

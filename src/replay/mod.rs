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
//! error is not scored and no step is claimed observable. With a fault label, the first
//! labelled step is the onset and detection is scored against it as `run` scores it
//! (latency, false alarm, missed); without one, every alarm counts as a false alarm.

pub mod csv_log;
pub mod mcap_log;

pub use mcap_log::Topics;

use crate::run::plant::{Plant, Recorded};
use crate::run::{LoopOptions, RunData, Session};
use crate::scenario::Scenario;
use crate::world::World;

/// Run the robot's stages of scenario `s` (already validated) on `log`.
pub fn replay(
    s: &Scenario,
    world: &World,
    log: Vec<Recorded>,
    opts: &LoopOptions,
) -> Result<RunData, String> {
    let mut s = s.clone();
    // The log's faults are its labels; the scenario injects none.
    s.faults.clear();
    s.duration = log.len() as f64 * s.dt;
    let commands: Vec<[f64; 2]> = log.iter().map(|r| r.command).collect();
    let plant = Plant::recorded(&s, world, log)?;
    let mut session = Session::with_plant(&s, world, opts, None, plant, Vec::new())?;
    for c in commands {
        if session.is_over() {
            break;
        }
        session.step(Some(c))?;
    }
    session.finish()
}

/// Read a log by its extension: `.csv` ([`csv_log`]) or `.mcap` of ROS 2 messages on
/// `topics` ([`mcap_log`]; `dt` files camera poses with wheel steps).
pub fn read_log(path: &std::path::Path, topics: &Topics, dt: f64) -> Result<Vec<Recorded>, String> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => csv_log::read(path),
        Some("mcap") => mcap_log::read(path, topics, dt),
        _ => Err(format!(
            "{}: unknown log format (expected .csv or .mcap, docs/FORMATS.md)",
            path.display()
        )),
    }
}

/// `slipwatch replay LOG --scenario FILE [-o DIR]`: the exit code.
pub fn replay_command(
    log: &std::path::Path,
    scenario: &std::path::Path,
    out: Option<&std::path::Path>,
    topics: &Topics,
    mcap: bool,
) -> u8 {
    use crate::run::{io, load_or_report, own_run_folder, report};
    let Some(mut ls) = load_or_report(Some(scenario)) else {
        return 1;
    };
    ls.scenario.output.mcap |= mcap;
    let Some(world) = crate::run::validate_or_report(&ls) else {
        return 1;
    };
    let steps = match read_log(log, topics, ls.scenario.dt) {
        Ok(steps) => steps,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    let s = &ls.scenario;
    let dir = out.map_or_else(
        || std::path::Path::new("out").join(format!("{}-replay", s.name)),
        std::path::Path::to_path_buf,
    );
    let owned = match own_run_folder(&dir) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    io::handle_interrupts(false);
    let wall = std::time::Instant::now();
    let opts = LoopOptions {
        progress: true,
        mcap: s.output.mcap.then(|| dir.join(crate::viewer::FILE_NAME)),
        ..LoopOptions::default()
    };
    match replay(s, &world, steps, &opts) {
        Ok(data) => report(&dir, &world, s, &data, owned, wall),
        Err(e) => {
            eprintln!("error: {}: {e}", log.display());
            1
        }
    }
}

//! `slipwatch run`: the step loop, its recorder, summary and plots.
//!
//! [`session::simulate`] runs one scenario and returns the summary and the
//! per-step trace; [`run_command`] is the CLI around it (validate, simulate,
//! write `out/<name>/`, print a one-screen result). A run owns its folder while
//! it works (see [`crate::io`]): it takes the folder's lock, removes its own
//! earlier outputs ([`RUN_OUTPUTS`], the frames in `frames/`), marks the folder
//! `INCOMPLETE` and removes the marker when every output is whole.

pub use crate::io;
mod lag;
pub mod learn;
mod outputs;
pub mod plant;
pub mod plots;
pub mod record;
pub mod replan;
pub mod session;
pub mod slipmap;
pub mod step_loop;
pub mod summary;
pub mod supervisor;
pub mod timing;
pub mod trace;
mod viewer_log;

pub use outputs::{pose_at, progress_bar, write_outputs};
pub use session::{LoopOptions, RunData, Session, simulate, simulate_with};
pub use step_loop::{DetectorStep, StepRecord};
pub use summary::Summary;

use crate::scenario::{FramesKind, LoadedScenario, validate};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Every file a run writes into its folder (besides `frames/`).
pub const RUN_OUTPUTS: &[&str] = &[
    "summary.json",
    "trace.csv",
    "error.png",
    "trajectory.png",
    "roadmap.png",
    "learned_zones.toml",
    crate::world::nav2_mask::KEEPOUT_YAML,
    crate::world::nav2_mask::KEEPOUT_PGM,
    crate::world::nav2_mask::SPEED_YAML,
    crate::world::nav2_mask::SPEED_PGM,
    "slip_map.yaml",
    "slip_map.pgm",
    "run.mcap",
    "sensors.csv",
];

/// What a run claims in its folder: [`RUN_OUTPUTS`], the marker, and its frames.
fn run_claim() -> Vec<&'static str> {
    let mut v = RUN_OUTPUTS.to_vec();
    v.extend([
        io::INCOMPLETE,
        "frames/",
        "frames/camera_#.png",
        "frames/view_#.png",
        "frames/index.csv",
    ]);
    v
}

/// Take `dir` for a run (see [`io::folder`]): lock it, refuse a folder that is not a
/// run's, clear an earlier run's outputs (never the files this process read as
/// inputs), mark it incomplete.
pub fn own_run_folder(dir: &Path) -> Result<io::OutputDir, String> {
    let keep: Vec<PathBuf> = crate::scenario::inputs_read().into_keys().collect();
    let owned = io::folder::take(
        dir,
        &io::Claim {
            kind: io::Kind::Run,
            command: "run",
            outputs: &run_claim(),
            keep: &keep,
        },
    )?;
    io::mark_incomplete(dir, "run in progress or interrupted\n")
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(owned)
}

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOverrides {
    pub out: Option<PathBuf>,
    pub seed: Option<u64>,
    pub frames: Option<FramesKind>,
    /// `--log mcap`: also write `run.mcap`.
    pub mcap: bool,
    /// `--log ros2`: `run.mcap` in ROS 2's form.
    pub ros2: bool,
    /// `--log sensors`: also write `sensors.csv` (the robot's streams, to replay).
    pub sensors: bool,
}

/// Load `scenario` (or the embedded default), printing errors; `None` on failure.
pub fn load_or_report(scenario: Option<&Path>) -> Option<LoadedScenario> {
    let loaded = match scenario {
        Some(p) => validate::load(p),
        None => Ok(LoadedScenario::embedded_default()),
    };
    match loaded {
        Ok(ls) => Some(ls),
        Err(errors) => {
            for e in errors {
                eprintln!("error: {e}");
            }
            None
        }
    }
}

/// Validate `ls`, printing its warnings, or its errors; its world, `None` on failure.
pub fn validate_or_report(ls: &LoadedScenario) -> Option<crate::world::World> {
    match validate::validate(ls) {
        Ok((world, report)) => {
            validate::print_warnings(&report.warnings);
            Some(world)
        }
        Err(errors) => {
            for e in errors {
                eprintln!("error: {e}");
            }
            None
        }
    }
}

/// Validate `ls` and run it with `detector` in place of the one its `[detector]` names
/// (which still sets `on_fault`); nothing is written. The library entry point for a user's
/// detector: the summary is scored exactly as `slipwatch run` scores the built-ins (see
/// [`crate::detect::plugin`] for a complete example).
pub fn run_with(
    ls: &LoadedScenario,
    detector: Box<dyn crate::detect::FaultDetector>,
) -> Result<RunData, String> {
    let (world, _) = validate::validate(ls).map_err(|errors| {
        errors
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n")
    })?;
    simulate_with(&ls.scenario, &world, &LoopOptions::default(), detector)
}

/// `slipwatch run`: returns the process exit code.
pub fn run_command(scenario: Option<&Path>, o: &RunOverrides) -> u8 {
    let Some(mut ls) = load_or_report(scenario) else {
        return 1;
    };
    if let Some(seed) = o.seed {
        ls.scenario.seed = seed;
    }
    if let Some(f) = o.frames {
        ls.scenario.output.frames = f;
    }
    ls.scenario.output.mcap |= o.mcap;
    if o.ros2 {
        ls.scenario.output.mcap_profile = crate::scenario::McapProfile::Ros2;
    }
    let Some(world) = validate_or_report(&ls) else {
        return 1;
    };
    let s = &ls.scenario;
    let dir = o
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(&s.name));
    let owned = match own_run_folder(&dir) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    io::handle_interrupts(false);
    let wall = Instant::now();
    let opts = LoopOptions {
        frames: Some((s.output.frames, dir.clone())),
        progress: true,
        mcap: s.output.mcap.then(|| dir.join(crate::viewer::FILE_NAME)),
        prep: None,
        sensors: o.sensors,
        keep_frames: false,
    };
    let data = match simulate(s, &world, &opts) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {}: {e}", ls.file.display());
            return 1;
        }
    };
    report(&dir, &world, s, &data, owned, wall)
}

/// Write a run's (or a replay's) outputs into `dir`, release the folder and print the
/// result: the exit code.
pub fn report(
    dir: &Path,
    world: &crate::world::World,
    s: &crate::scenario::Scenario,
    data: &RunData,
    owned: io::OutputDir,
    wall: Instant,
) -> u8 {
    if let Err(e) = write_outputs(dir, world, s, data).and_then(|()| io::mark_complete(dir)) {
        eprintln!("error: writing outputs to {}: {e}", dir.display());
        return 1;
    }
    if let Err(e) = owned.settle() {
        eprintln!("error: {e}");
        return 1;
    }
    print!("{}", data.summary.text());
    println!("  detector {}", data.detector);
    if data.summary.detection.is_some() {
        println!(
            "  learned  {} (list it in [planner] avoid to plan around it)",
            dir.join("learned_zones.toml").display()
        );
    }
    if let Some(m) = &data.mcap {
        println!(
            "  mcap     {} ({} messages, {:.1} MB; {} frames encoded in {:.2} s of encoder time)",
            dir.join(crate::viewer::FILE_NAME).display(),
            m.messages,
            m.bytes as f64 / 1e6,
            m.camera_frames,
            m.png_time.as_secs_f64()
        );
    }
    println!(
        "  wall time {:.2} s; outputs in {}",
        wall.elapsed().as_secs_f64(),
        dir.display()
    );
    0
}

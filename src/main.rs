//! The `slipwatch` command line: parse, delegate to the library, print.

use clap::{Parser, Subcommand};
use slipwatch::scenario::FramesKind;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "slipwatch",
    version,
    about = "Exogenous fault detection of wheeled robots, in simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Frames {
    None,
    Camera,
    View,
    Both,
}

impl From<Frames> for FramesKind {
    fn from(f: Frames) -> Self {
        match f {
            Frames::None => FramesKind::None,
            Frames::Camera => FramesKind::Camera,
            Frames::View => FramesKind::View,
            Frames::Both => FramesKind::Both,
        }
    }
}

/// `slipwatch schema scenario|zones`.
#[derive(Clone, Copy, clap::ValueEnum)]
enum SchemaFile {
    Scenario,
    Zones,
}

/// Extra run logs.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Log {
    /// `run.mcap` for Foxglove.
    Mcap,
    /// `run.mcap` in ROS 2's form (profile `ros2`, CDR): for `ros2 bag play` and rviz2.
    Ros2,
    /// `sensors.csv`: the robot's sensor streams, a log `slipwatch replay` reads.
    Sensors,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario end to end (no SCENARIO: the embedded default).
    Run {
        scenario: Option<PathBuf>,
        /// Output folder (default out/<name>/).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Override the scenario seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Which frames to write (default: the scenario's output.frames).
        #[arg(long, value_enum)]
        frames: Option<Frames>,
        /// Also write a viewer log: `mcap` = run.mcap for Foxglove (as `[output] mcap = true`),
        /// `ros2` = run.mcap in ROS 2's form (as `mcap_profile = "ros2"` too).
        #[arg(long, value_enum)]
        log: Vec<Log>,
    },
    /// Run the filter, detector and diagnosis on a recorded robot's log (sensors.csv or a
    /// ROS 2 MCAP, docs/FORMATS.md) with the robot, filter and detector of a scenario file;
    /// a folder of logs is replayed and scored like a sweep.
    Replay {
        /// The log, or a folder of logs (each NAME.csv/NAME.mcap with an optional NAME.labels.csv).
        log: PathBuf,
        /// The scenario: robot parameters, dt, camera lag, filter, detector, map.
        #[arg(long)]
        scenario: PathBuf,
        /// Output folder (default out/<name>-replay/).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Also write a viewer log: `mcap` = run.mcap for Foxglove.
        #[arg(long = "log", value_enum)]
        logs: Vec<Log>,
        /// Fault labels of the log: a CSV of intervals `start,end,kind,wheel` (docs/FORMATS.md).
        #[arg(long)]
        labels: Option<PathBuf>,
        /// Frames: `view` draws view frames (a log has no camera images).
        #[arg(long, value_enum)]
        frames: Option<Frames>,
        /// MCAP logs: the sensor_msgs/JointState topic of the wheel encoders.
        #[arg(long, default_value = "/joint_states")]
        wheel_topic: String,
        /// MCAP logs: the sensor_msgs/JointState topic of the wheel commands.
        #[arg(long, default_value = "/wheel_commands")]
        command_topic: String,
        /// MCAP logs: the geometry_msgs/PoseWithCovarianceStamped (or PoseStamped) camera topic.
        #[arg(long, default_value = "/camera/pose")]
        camera_topic: String,
    },
    /// Validate scenario files and print a summary of each.
    Check {
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
    },
    /// Plan only: write roadmap.png and path.csv.
    Plan {
        scenario: PathBuf,
        #[arg(short, long)]
        out: Option<PathBuf>,
    },
    /// Run scenario files (or folders of them) with [expect] tables.
    Test {
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Also write a JUnit XML report.
        #[arg(long)]
        junit: Option<PathBuf>,
        /// Scenarios run at once (default: one per core; at most 4 per core, 256).
        #[arg(long, value_parser = jobs_arg)]
        jobs: Option<usize>,
    },
    /// Print the JSON Schema of scenario or slip-zone files (for editors).
    Schema {
        #[arg(value_enum)]
        file: SchemaFile,
    },
    /// Write a minimal, commented scenario folder NAME/ to start from.
    New {
        /// The folder to create (its name names the scenario).
        name: PathBuf,
        /// A map_server YAML to use (default: a generated room).
        #[arg(long)]
        map: Option<PathBuf>,
    },
    /// Monte-Carlo sweep over seeds and random faults (`sweep merge DIR…` combines shards).
    Sweep {
        /// The scenario, or `merge` followed by shard folders.
        #[arg(required = true)]
        args: Vec<PathBuf>,
        /// Runs (at every `[sweep.grid]` point; default 100; 1 to 1000000).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=MAX_RUNS))]
        runs: Option<u32>,
        /// Parallel runs (default: one per core; at most 4 per core, 256).
        #[arg(long, value_parser = jobs_arg)]
        jobs: Option<usize>,
        /// Run only shard I of N (1-based), e.g. 2/4; `auto` takes it from a Slurm job
        /// array or a Kubernetes Indexed Job.
        #[arg(long)]
        shard: Option<ShardArg>,
        /// Shards in all, for `--shard auto` under Kubernetes (its Job's completions).
        #[arg(long)]
        shards: Option<usize>,
        /// Output folder (default out/<name>-sweep/).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Continue the interrupted sweep in the output folder from its finished runs.
        #[arg(long)]
        resume: bool,
        /// Chain the runs: run k starts from the slip map of runs < k (fleet learning;
        /// one run at a time, no --shard).
        #[arg(long)]
        chain: bool,
    },
}

/// `--shard I/N` or `--shard auto`.
#[derive(Clone)]
enum ShardArg {
    Given(slipwatch::sweep::Shard),
    Auto,
}

impl std::str::FromStr for ShardArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            Ok(ShardArg::Auto)
        } else {
            s.parse().map(ShardArg::Given)
        }
    }
}

/// Most runs of one sweep.
const MAX_RUNS: i64 = 1_000_000;

/// `--jobs N`: at least 1; more than 4 per core (and 256) only adds threads that wait,
/// so it is capped, with a message.
fn jobs_arg(s: &str) -> Result<usize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number of jobs"))?;
    if n == 0 {
        return Err("must be at least 1".into());
    }
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let cap = (4 * cores).min(256);
    if n > cap {
        eprintln!("warning: --jobs {n} capped to {cap} (4 per core, at most 256)");
        return Ok(cap);
    }
    Ok(n)
}

/// Let a closed pipe end the process as it ends other command-line tools (quietly, by
/// SIGPIPE) instead of a panic on the next print: `slipwatch check … | head -1`.
fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread exists; SIG_DFL is always valid.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Run {
            scenario,
            out,
            seed,
            frames,
            log,
        } => slipwatch::run::run_command(
            scenario.as_deref(),
            &slipwatch::run::RunOverrides {
                out,
                seed,
                frames: frames.map(Into::into),
                mcap: log.contains(&Log::Mcap) || log.contains(&Log::Ros2),
                ros2: log.contains(&Log::Ros2),
                sensors: log.contains(&Log::Sensors),
            },
        ),
        Command::Replay {
            log,
            scenario,
            out,
            logs,
            labels,
            frames,
            wheel_topic,
            command_topic,
            camera_topic,
        } => slipwatch::replay::replay_command(
            &log,
            &scenario,
            &slipwatch::replay::ReplayOptions {
                out,
                topics: slipwatch::replay::Topics {
                    wheels: wheel_topic,
                    commands: command_topic,
                    camera: camera_topic,
                },
                mcap: logs.contains(&Log::Mcap),
                labels,
                frames: frames.map(Into::into),
            },
        ),
        Command::Schema { file } => {
            use slipwatch::scenario::schema::{SchemaFor, json_schema};
            let which = match file {
                SchemaFile::Scenario => SchemaFor::Scenario,
                SchemaFile::Zones => SchemaFor::Zones,
            };
            use std::io::Write;
            // A closed pipe (`| head`) ends quietly.
            let _ = std::io::stdout().write_all(json_schema(which).as_bytes());
            0
        }
        Command::New { name, map } => new_scenario(&name, map.as_deref()),
        Command::Check { scenarios } => slipwatch::scenario::validate::check_command(&scenarios),
        Command::Plan { scenario, out } => slipwatch::plan::plan_command(&scenario, out.as_deref()),
        Command::Test { paths, junit, jobs } => {
            slipwatch::sweep::test_command(&paths, junit.as_deref(), jobs)
        }
        Command::Sweep {
            args,
            runs,
            jobs,
            shard,
            shards,
            out,
            resume,
            chain,
        } => sweep(SweepArgs {
            args,
            runs,
            jobs,
            shard,
            shards,
            out,
            resume,
            chain,
        }),
    };
    ExitCode::from(code)
}

fn new_scenario(dir: &std::path::Path, map: Option<&std::path::Path>) -> u8 {
    match slipwatch::scenario::starter::create(dir, map) {
        Ok(c) => {
            for f in &c.files {
                println!("wrote {}", c.dir.join(f).display());
            }
            let file = c.dir.join("scenario.toml");
            println!(
                "route {:.1} m from ({}, {}) to ({}, {}), ice across it; next:\n  \
                 slipwatch check {f}\n  slipwatch run {f}\n  slipwatch test {}",
                c.route_m,
                c.start[0],
                c.start[1],
                c.goal[0],
                c.goal[1],
                c.dir.display(),
                f = file.display()
            );
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

struct SweepArgs {
    args: Vec<PathBuf>,
    runs: Option<u32>,
    jobs: Option<usize>,
    shard: Option<ShardArg>,
    shards: Option<usize>,
    out: Option<PathBuf>,
    resume: bool,
    chain: bool,
}

fn sweep(a: SweepArgs) -> u8 {
    if a.args[0].as_os_str() == "merge" {
        let Some(out) = a.out else {
            eprintln!("error: sweep merge needs -o DIR for the merged result");
            return 2;
        };
        if a.args.len() < 2 {
            eprintln!("error: sweep merge needs the shard folders");
            return 2;
        }
        let given: Vec<&str> = [
            ("--runs", a.runs.is_some()),
            ("--jobs", a.jobs.is_some()),
            ("--shard", a.shard.is_some()),
            ("--shards", a.shards.is_some()),
            ("--resume", a.resume),
            ("--chain", a.chain),
        ]
        .into_iter()
        .filter_map(|(n, g)| g.then_some(n))
        .collect();
        if !given.is_empty() {
            eprintln!(
                "error: sweep merge takes only shard folders and -o; {} would be ignored",
                given.join(", ")
            );
            return 2;
        }
        return slipwatch::sweep::merge_command(&a.args[1..], &out);
    }
    if a.args.len() != 1 {
        eprintln!("error: sweep takes one scenario (or `merge DIR…`)");
        return 2;
    }
    // clap has checked --runs (1 to MAX_RUNS) and --jobs (at least 1, capped).
    let runs = a.runs.unwrap_or(100) as usize;
    let shard = match a.shard {
        None if a.shards.is_some() => {
            eprintln!("error: --shards N goes with --shard auto");
            return 2;
        }
        None => None,
        Some(ShardArg::Given(s)) if a.shards.is_none() => Some(s),
        Some(ShardArg::Given(_)) => {
            eprintln!("error: --shards N goes with --shard auto, not with --shard I/N");
            return 2;
        }
        Some(ShardArg::Auto) => match slipwatch::sweep::shard_env::from_env(a.shards) {
            Ok(auto) => {
                eprintln!(
                    "shard {}/{} from {}",
                    auto.shard.index, auto.shard.count, auto.source
                );
                Some(auto.shard)
            }
            Err(e) => {
                eprintln!("error: {e}");
                return 2;
            }
        },
    };
    slipwatch::sweep::sweep_command(
        &a.args[0],
        slipwatch::sweep::SweepOptions {
            runs,
            jobs: a.jobs,
            shard,
            out: a.out,
            progress: true,
            resume: a.resume,
            chain: a.chain,
        },
    )
}

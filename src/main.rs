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

/// Extra run logs.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Log {
    /// `run.mcap` for Foxglove.
    Mcap,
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
        /// Also write a viewer log: `mcap` = run.mcap for Foxglove (as `[output] mcap = true`).
        #[arg(long, value_enum)]
        log: Vec<Log>,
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
        /// Run only shard I of N (1-based), e.g. 2/4.
        #[arg(long)]
        shard: Option<slipwatch::sweep::Shard>,
        /// Output folder (default out/<name>-sweep/).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Continue the interrupted sweep in the output folder from its finished runs.
        #[arg(long)]
        resume: bool,
    },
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
                mcap: log.contains(&Log::Mcap),
            },
        ),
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
            out,
            resume,
        } => sweep(SweepArgs {
            args,
            runs,
            jobs,
            shard,
            out,
            resume,
        }),
    };
    ExitCode::from(code)
}

struct SweepArgs {
    args: Vec<PathBuf>,
    runs: Option<u32>,
    jobs: Option<usize>,
    shard: Option<slipwatch::sweep::Shard>,
    out: Option<PathBuf>,
    resume: bool,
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
            ("--resume", a.resume),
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
    slipwatch::sweep::sweep_command(
        &a.args[0],
        slipwatch::sweep::SweepOptions {
            runs,
            jobs: a.jobs,
            shard: a.shard,
            out: a.out,
            progress: true,
            resume: a.resume,
        },
    )
}

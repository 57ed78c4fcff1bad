//! The `slipwatch` command line: parse, delegate to the library, print.

use clap::{Parser, Subcommand};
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

#[derive(Subcommand)]
enum Command {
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Check { scenarios } => slipwatch::scenario::validate::check_command(&scenarios),
        Command::Plan { scenario, out } => slipwatch::plan::plan_command(&scenario, out.as_deref()),
    };
    ExitCode::from(code)
}

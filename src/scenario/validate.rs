//! Validation of scenarios (in progress).

use std::path::PathBuf;

/// `slipwatch check`: returns the process exit code.
pub fn check_command(_paths: &[PathBuf]) -> u8 {
    eprintln!("check: not implemented yet");
    1
}

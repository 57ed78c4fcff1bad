//! Planning (in progress).

use std::path::Path;

/// `slipwatch plan`: returns the process exit code.
pub fn plan_command(_scenario: &Path, _out: Option<&Path>) -> u8 {
    eprintln!("plan: not implemented yet");
    1
}

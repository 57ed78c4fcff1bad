//! Where the optional shared test data lives: four real ROS map_server maps from the Nav2
//! project (Apache-2.0), which the repository does not copy.
//!
//! Two places only: `$SLIPWATCH_SHARED` when it is set, else a `shared/` folder beside
//! the checkout. Tests and benches that exercise the real maps ask here, run when the
//! data is present and print one line saying they skipped when it is not, so a fresh
//! clone passes its own suite.

use std::path::{Path, PathBuf};

/// The environment variable naming the shared folder.
pub const ENV: &str = "SLIPWATCH_SHARED";

/// The shared folder for the checkout at `checkout`, if it exists.
pub fn shared_dir(checkout: &Path) -> Option<PathBuf> {
    let dir = match std::env::var_os(ENV) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => checkout.join("../shared"),
    };
    dir.is_dir().then_some(dir)
}

/// The folder of the Nav2 maps (`maps/nav2` in the shared folder), if it exists.
pub fn nav2_maps(checkout: &Path) -> Option<PathBuf> {
    let dir = shared_dir(checkout)?.join("maps/nav2");
    dir.is_dir().then_some(dir)
}

/// The one line a test or bench prints when it skips for want of the Nav2 maps.
pub fn skip_line(what: &str) -> String {
    format!(
        "skipped {what}: Nav2 maps not found (../shared/maps/nav2 beside the checkout, or ${ENV}/maps/nav2)"
    )
}

/// Print [`skip_line`] to stderr past the test harness's capture, so a passing
/// `cargo test` still names what it skipped.
pub fn report_skip(what: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{}", skip_line(what));
}

/// If `missing` (a file that could not be found) lies inside a folder named `shared`
/// that is itself absent, that folder: the input is optional shared data, not a mistake.
pub fn absent_shared_root(missing: &Path) -> Option<PathBuf> {
    missing
        .ancestors()
        .find(|a| a.file_name().is_some_and(|n| n == "shared"))
        .filter(|root| !root.is_dir())
        .map(Path::to_path_buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absent_shared_root_only_for_missing_shared_folders() {
        let tmp = std::env::temp_dir().join(format!("slipwatch-shared-{}", std::process::id()));
        let gone = tmp.join("shared/maps/nav2/depot.yaml");
        assert_eq!(absent_shared_root(&gone), Some(tmp.join("shared")));
        std::fs::create_dir_all(tmp.join("shared")).unwrap();
        // The folder is there but the file is not: a real error, not a skip.
        assert_eq!(absent_shared_root(&gone), None);
        std::fs::remove_dir_all(&tmp).unwrap();
        assert_eq!(absent_shared_root(Path::new("maps/office.yaml")), None);
    }
}

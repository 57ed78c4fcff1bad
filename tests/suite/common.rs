//! What the suite's modules share: where the checkout is, the built binary, and scenario
//! text made writable anywhere (its map and zone paths absolute). One test crate, so one
//! copy of each helper; a module's own helpers stay in its file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The checkout (the crate's manifest folder): `maps/`, `tests/fixtures/` and
/// `tests/scenarios/` are found from here, whatever the test's working folder.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The `slipwatch` binary cargo built for this test crate, as a command to add arguments to.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_slipwatch"))
}

/// `slipwatch ARGS` run in `dir`, its output captured.
pub fn slipwatch_in(dir: &Path, args: &[&str]) -> Output {
    bin()
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the slipwatch binary runs")
}

/// The optional Nav2 test maps beside the checkout (`None` when absent: the test skips).
pub fn nav2_maps() -> Option<PathBuf> {
    slipwatch::shared_data::nav2_maps(root())
}

/// `text` (a scenario from `maps/`) with its map `"shelves.yaml"` and zone file
/// `"spill.toml"` named by absolute path, so the file can be written into a temporary folder.
pub fn with_absolute_maps(text: &str) -> String {
    let maps = root().join("maps");
    text.replace(
        "\"shelves.yaml\"",
        &format!("{:?}", maps.join("shelves.yaml")),
    )
    .replace("\"spill.toml\"", &format!("{:?}", maps.join("spill.toml")))
}

/// `text` (a scenario from `tests/scenarios/`) with its `../../maps/` paths absolute.
pub fn with_absolute_map_dir(text: &str) -> String {
    text.replace("../../maps/", &format!("{}/maps/", root().display()))
}

/// `tests/scenarios/clean.toml` (a fault-free route) with its map paths absolute.
pub fn clean_text() -> String {
    let text = std::fs::read_to_string(root().join("tests/scenarios/clean.toml"))
        .expect("tests/scenarios/clean.toml reads");
    with_absolute_map_dir(&text)
}

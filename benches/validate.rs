//! How long `slipwatch check` takes: validating the embedded default, the office
//! scenario (mask zone), and decoding + classifying the Nav2 warehouse map
//! when `$SLIPWATCH_SHARED` (or ../shared) has it.

use slipwatch::scenario::validate::{load, validate};
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::map;
use std::path::{Path, PathBuf};

fn main() {
    divan::main();
}

#[divan::bench]
fn validate_embedded_default() {
    let ls = LoadedScenario::embedded_default();
    divan::black_box(validate(&ls).is_ok());
}

#[divan::bench]
fn validate_office() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/office.toml");
    let ls = load(&path).unwrap();
    divan::black_box(validate(&ls).is_ok());
}

fn nav2() -> Option<PathBuf> {
    slipwatch::shared_data::nav2_maps(Path::new(env!("CARGO_MANIFEST_DIR")))
}

#[divan::bench]
fn load_nav2_warehouse_grid() {
    let Some(dir) = nav2() else { return };
    let src = Source::Dir(dir);
    let p = map::read_yaml(&src, Path::new("warehouse.yaml")).unwrap();
    divan::black_box(map::load_grid(&src, &p).unwrap().counts());
}

//! Whole-run benchmarks: `slipwatch run` of the default scenario, through the library.
//!
//! `cargo bench --bench pipeline`. The default scenario halts at its detection (26 s
//! simulated); `full_route` removes its faults and zones so the robot drives the whole
//! route to the goal (48.7 s simulated). Frames are written to a temporary folder.

use slipwatch::run::{LoopOptions, simulate};
use slipwatch::scenario::{FramesKind, LoadedScenario, validate};

fn main() {
    divan::main();
}

fn setup(clean: bool) -> (slipwatch::scenario::Scenario, slipwatch::world::World) {
    let mut ls = LoadedScenario::embedded_default();
    if clean {
        ls.scenario.faults.clear();
        ls.scenario.floor.zones.clear();
    }
    let (world, _) = validate::validate(&ls).expect("valid default");
    (ls.scenario, world)
}

#[divan::bench(sample_count = 10)]
fn default_frames_none(b: divan::Bencher) {
    let (s, w) = setup(false);
    b.bench(|| {
        simulate(&s, &w, &LoopOptions::default())
            .unwrap()
            .summary
            .steps
    });
}

#[divan::bench(sample_count = 10)]
fn full_route_frames_none(b: divan::Bencher) {
    let (s, w) = setup(true);
    b.bench(|| {
        simulate(&s, &w, &LoopOptions::default())
            .unwrap()
            .summary
            .steps
    });
}

#[divan::bench(sample_count = 5)]
fn full_route_camera_frames(b: divan::Bencher) {
    let (s, w) = setup(true);
    let dir = tempfile::tempdir().unwrap();
    let opts = LoopOptions {
        frames: Some((FramesKind::Camera, dir.path().to_path_buf())),
        ..LoopOptions::default()
    };
    b.bench(|| simulate(&s, &w, &opts).unwrap().summary.frames_written);
}

/// The cost of `run.mcap` (camera PNGs every step, particles, poses) without frame files.
#[divan::bench(sample_count = 5)]
fn full_route_mcap_log(b: divan::Bencher) {
    let (s, w) = setup(true);
    let dir = tempfile::tempdir().unwrap();
    let opts = LoopOptions {
        mcap: Some(dir.path().join("run.mcap")),
        ..LoopOptions::default()
    };
    b.bench(|| simulate(&s, &w, &opts).unwrap().mcap.map(|m| m.bytes));
}

//! Camera benchmarks: render + perceive per frame, and PNG frame writing.
//!
//! `cargo bench --bench camera`

use divan::{Bencher, black_box, counter::ItemsCount};
use slipwatch::camera::{self, Camera, FrameWriter};
use slipwatch::model::Pose;
use slipwatch::rng::stream;
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::World;
use std::path::Path;

fn main() {
    divan::main();
}

/// Default map, 640 × 480 window at 0.025 m/px, noise 0.02.
fn windowed() -> Camera {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.camera.window = Some([2.0, 0.0, 18.0, 12.0]);
    let w = World::build(&ls).unwrap();
    let c = Camera::new(&ls.scenario, &w);
    assert_eq!((c.model().width, c.model().height), (640, 480));
    found(&c, Pose::new(10.5, 5.0, 0.0));
    c
}

/// The benchmarked scene must actually contain a findable robot.
fn found(c: &Camera, p: Pose) {
    let f = c.render(p, &mut stream(0, "camera")).unwrap();
    let z = camera::perceive(&f, c.model(), None).expect("robot found");
    assert!(z.pose.distance(&p) < 0.01);
}

/// Nav2 warehouse (1006 × 1674 @ 0.03 m/px), noise 0.02.
fn warehouse() -> Option<Camera> {
    let dir = slipwatch::shared_data::nav2_maps(Path::new(env!("CARGO_MANIFEST_DIR")))?;
    let text = "name = \"nav2-warehouse\"\n[map]\nyaml = \"warehouse.yaml\"\n\
                [task]\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\n\
                [camera]\nmeters_per_pixel = 0.03\nnoise = 0.02\n";
    let ls =
        LoadedScenario::from_text(dir.join("inline.toml"), Source::Dir(dir), text.into()).ok()?;
    let w = World::build(&ls).ok()?;
    let c = Camera::new(&ls.scenario, &w);
    assert_eq!((c.model().width, c.model().height), (1006, 1674));
    found(&c, WAREHOUSE_POSE);
    Some(c)
}

/// A free spot of the Nav2 warehouse.
const WAREHOUSE_POSE: Pose = Pose::new(0.5, 0.0, 0.0);

/// Poses along a line (sub-pixel steps) so frames differ.
fn pose(k: usize, base: Pose) -> Pose {
    Pose::new(
        base.x + 0.003 * (k % 200) as f64,
        base.y,
        base.theta + 0.01 * k as f64,
    )
}

#[divan::bench]
fn render_640x480(b: Bencher) {
    let cam = windowed();
    let mut rng = stream(1, "camera");
    let mut k = 0;
    b.bench_local(|| {
        k += 1;
        black_box(cam.render(pose(k, Pose::new(10.5, 5.0, 0.0)), &mut rng))
    });
}

#[divan::bench(args = [true, false])]
fn render_perceive_640x480(b: Bencher, hint: bool) {
    let cam = windowed();
    let mut rng = stream(1, "camera");
    let mut k = 0;
    b.bench_local(|| {
        k += 1;
        let p = pose(k, Pose::new(10.5, 5.0, 0.0));
        let f = cam.render(p, &mut rng).unwrap();
        let h = hint.then(|| Pose::new(p.x + 0.05, p.y - 0.05, p.theta));
        black_box(camera::perceive(&f, cam.model(), h))
    });
}

#[divan::bench(args = [true, false])]
fn render_perceive_warehouse_full_map(b: Bencher, hint: bool) {
    let Some(cam) = warehouse() else {
        eprintln!("Nav2 warehouse map absent: skipping");
        return;
    };
    let mut rng = stream(1, "camera");
    let mut k = 0;
    let base = WAREHOUSE_POSE;
    b.bench_local(|| {
        k += 1;
        let p = pose(k, base);
        let f = cam.render(p, &mut rng).unwrap();
        let h = hint.then(|| Pose::new(p.x + 0.05, p.y - 0.05, p.theta));
        black_box(camera::perceive(&f, cam.model(), h))
    });
}

/// The same as `render_perceive_640x480` with a hint, perception's window alone rendered
/// (`Camera::render_window_at` into a reused buffer, as a run without frames does); the
/// unit test `windowed_render_perceives_as_the_whole_frame` shows the measurements equal.
#[divan::bench]
fn render_window_perceive_640x480(b: Bencher) {
    let cam = windowed();
    let mut rng = stream(1, "camera");
    let mut k = 0;
    let mut spare = None;
    b.bench_local(|| {
        k += 1;
        let p = pose(k, Pose::new(10.5, 5.0, 0.0));
        let h = Pose::new(p.x + 0.05, p.y - 0.05, p.theta);
        let f = cam
            .render_window_at(p, 0.0, h, &mut rng, spare.take())
            .unwrap();
        let z = black_box(camera::perceive(&f, cam.model(), Some(h)));
        spare = Some(f);
        z
    });
}

/// Writing 200 noisy 640 × 480 frames through the writer (2 worker threads).
#[divan::bench(sample_count = 5, sample_size = 1)]
fn write_200_frames_640x480(b: Bencher) {
    let cam = windowed();
    let mut rng = stream(2, "camera");
    let frames: Vec<_> = (0..200)
        .map(|k| {
            cam.render(pose(k, Pose::new(10.5, 5.0, 0.0)), &mut rng)
                .unwrap()
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    b.counter(ItemsCount::new(frames.len()))
        .with_inputs(|| frames.clone())
        .bench_local_values(|frames| {
            let fw = FrameWriter::new(dir.path()).unwrap();
            for (k, f) in frames.into_iter().enumerate() {
                fw.submit(format!("camera_{k:05}.png"), f);
            }
            fw.finish().unwrap()
        });
}

/// One-off cost per run: static background + noise table (default map, 800 × 480).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn camera_new_default_map(b: Bencher) {
    let ls = LoadedScenario::embedded_default();
    let w = World::build(&ls).unwrap();
    b.bench_local(|| black_box(Camera::new(&ls.scenario, &w)));
}

/// One-off cost per run on the Nav2 warehouse (1006 × 1674).
#[divan::bench(sample_count = 5, sample_size = 1)]
fn camera_new_warehouse(b: Bencher) {
    b.bench_local(|| black_box(warehouse()));
}

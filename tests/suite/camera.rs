//! Camera: renderer + perception accuracy, failure modes, frame writing, view.

use crate::common::nav2_maps;
use rand::RngExt;
use slipwatch::camera::{self, Camera, FrameWriter, ViewOverlay};
use slipwatch::model::{Pose, wrap_angle};
use slipwatch::rng::{Stream, stream};
use slipwatch::scenario::{LoadedScenario, Source};
use slipwatch::world::World;

fn default_with(f: impl FnOnce(&mut slipwatch::scenario::Scenario)) -> (LoadedScenario, World) {
    let mut ls = LoadedScenario::embedded_default();
    f(&mut ls.scenario);
    let w = World::build(&ls).expect("default world");
    (ls, w)
}

/// A random pose in free space away from walls (clearance > robot radius).
fn free_pose(world: &World, radius: f64, rng: &mut Stream, area: [f64; 4]) -> Pose {
    loop {
        let x = rng.random_range(area[0]..area[2]);
        let y = rng.random_range(area[1]..area[3]);
        if world.clearance(x, y, 1.0) > radius {
            let th = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            return Pose::new(x, y, th);
        }
    }
}

struct Stats {
    n: usize,
    found: usize,
    pos_sq: f64,
    th_sq: f64,
    max_px: f64,
    /// Σ of squared normalised errors (x, y, θ): ≈ 1 each when the covariance is honest.
    nees: [f64; 3],
}

fn run_accuracy(noise: f64, hint: bool, n: usize, seed: u64) -> Stats {
    run_accuracy_at(noise, hint, n, seed, 0.025)
}

fn run_accuracy_at(noise: f64, hint: bool, n: usize, seed: u64, mpp: f64) -> Stats {
    let (ls, world) = default_with(|s| {
        s.camera.noise = noise;
        s.camera.drop_rate = 0.0;
        s.camera.meters_per_pixel = mpp;
        s.seed = seed;
    });
    let s = &ls.scenario;
    let cam = Camera::new(s, &world);
    let mpp = cam.model().meters_per_pixel();
    let mut poses = stream(seed, "test-poses");
    let mut rng = stream(seed, "camera");
    let b = world.grid.bounds();
    let mut st = Stats {
        n,
        found: 0,
        pos_sq: 0.0,
        th_sq: 0.0,
        max_px: 0.0,
        nees: [0.0; 3],
    };
    for _ in 0..n {
        let p = free_pose(&world, s.robot.radius, &mut poses, b);
        let frame = cam.render(p, &mut rng).expect("no drops");
        let h = hint.then(|| Pose::new(p.x + 0.1, p.y - 0.08, p.theta + 0.2));
        let Some(m) = camera::perceive(&frame, cam.model(), h) else {
            continue;
        };
        st.found += 1;
        let e = [
            (m.pose.x - p.x) / mpp,
            (m.pose.y - p.y) / mpp,
            wrap_angle(m.pose.theta - p.theta),
        ];
        let d2 = e[0] * e[0] + e[1] * e[1];
        st.pos_sq += d2;
        st.th_sq += e[2] * e[2];
        st.max_px = st.max_px.max(d2.sqrt());
        let sd = [
            m.cov[0][0].sqrt() / mpp,
            m.cov[1][1].sqrt() / mpp,
            m.cov[2][2].sqrt(),
        ];
        for k in 0..3 {
            st.nees[k] += (e[k] / sd[k]).powi(2);
        }
    }
    st
}

fn report(label: &str, st: &Stats) -> (f64, f64) {
    let k = st.found.max(1) as f64;
    let rms_px = (st.pos_sq / k).sqrt();
    let rms_deg = (st.th_sq / k).sqrt().to_degrees();
    println!(
        "{label}: found {}/{}  RMS position {rms_px:.4} px (max {:.3})  RMS heading {rms_deg:.4}°  \
         mean NEES x {:.2} y {:.2} θ {:.2}",
        st.found,
        st.n,
        st.max_px,
        st.nees[0] / k,
        st.nees[1] / k,
        st.nees[2] / k
    );
    (rms_px, rms_deg)
}

#[test]
fn accuracy_on_500_random_poses_noise_free_and_noisy() {
    let clean = run_accuracy(0.0, false, 500, 7);
    let (p0, h0) = report("noise 0.00, no hint", &clean);
    let noisy = run_accuracy(0.05, false, 500, 8);
    let (p1, h1) = report("noise 0.05, no hint", &noisy);
    let hinted = run_accuracy(0.05, true, 500, 9);
    let (p2, h2) = report("noise 0.05, hint", &hinted);
    assert_eq!(clean.found, 500, "every clean pose must be found");
    assert!(
        noisy.found >= 495 && hinted.found >= 495,
        "noisy poses must be found"
    );
    assert!(p0 <= 0.25 && h0 <= 0.5, "noise-free: {p0} px, {h0}°");
    assert!(p1 <= 0.5 && h1 <= 1.5, "noise 0.05: {p1} px, {h1}°");
    assert!(
        p2 <= 0.5 && h2 <= 1.5,
        "noise 0.05 with hint: {p2} px, {h2}°"
    );
    // The covariance is honest: mean normalised squared error per axis within [0.5, 2].
    for st in [&noisy, &hinted] {
        for k in 0..3 {
            let v = st.nees[k] / st.found as f64;
            assert!((0.5..2.0).contains(&v), "NEES axis {k} = {v}");
        }
    }
}

#[test]
fn works_across_resolutions() {
    // 0.05 m/px: the body is 4.4 px in radius, markers 1.3 px; 0.0125: 17.6 / 5.3 px.
    for (mpp, max_px, max_deg) in [(0.05, 0.5, 4.0), (0.0125, 0.5, 1.5)] {
        let st = run_accuracy_at(0.05, true, 100, 12, mpp);
        let (p, h) = report(&format!("mpp {mpp}, noise 0.05, hint"), &st);
        assert!(st.found >= 98, "found {}", st.found);
        assert!(p <= max_px && h <= max_deg, "{p} px {h}°");
    }
}

#[test]
fn heavy_noise_still_finds_the_robot_and_never_invents_one() {
    let (ls, world) = default_with(|s| s.camera.noise = 0.2);
    let cam = Camera::new(&ls.scenario, &world);
    let mut poses = stream(13, "test-poses");
    let mut rng = stream(13, "camera");
    let (mut sq, mut found) = (0.0, 0);
    for _ in 0..60 {
        let p = free_pose(&world, 0.22, &mut poses, world.grid.bounds());
        let f = cam.render(p, &mut rng).unwrap();
        if let Some(z) = camera::perceive(&f, cam.model(), None) {
            found += 1;
            sq += (z.pose.distance(&p) / cam.model().mpp).powi(2);
        }
        let empty = cam.render(Pose::new(-9.0, -9.0, 0.0), &mut rng).unwrap();
        assert!(camera::perceive(&empty, cam.model(), None).is_none());
    }
    let rms = (sq / found.max(1) as f64).sqrt();
    println!("noise 0.20: found {found}/60, RMS position {rms:.3} px");
    assert!(found >= 57 && rms < 0.5);
}

#[test]
fn sub_pixel_motion_changes_pixels_and_the_measurement() {
    let (ls, world) = default_with(|s| s.camera.noise = 0.0);
    let cam = Camera::new(&ls.scenario, &world);
    let a = Pose::new(5.0, 2.0, 0.3);
    let b = Pose::new(5.0 + 0.1 * cam.model().mpp, 2.0, 0.3);
    let (fa, fb) = (cam.render_clean(a), cam.render_clean(b));
    assert_ne!(fa.as_raw(), fb.as_raw());
    let ma = camera::perceive(&fa, cam.model(), None).unwrap();
    let mb = camera::perceive(&fb, cam.model(), None).unwrap();
    let dx = (mb.pose.x - ma.pose.x) / cam.model().mpp;
    println!("0.1 px move measured as {dx:.4} px");
    assert!((dx - 0.1).abs() < 0.03, "{dx}");
}

#[test]
fn dropped_frames_and_empty_scenes_give_none() {
    let (ls, world) = default_with(|s| s.camera.drop_rate = 1.0);
    let cam = Camera::new(&ls.scenario, &world);
    let mut rng = stream(1, "camera");
    assert!(cam.render(Pose::new(1.0, 1.0, 0.0), &mut rng).is_none());

    // Partial drop rate: about the right fraction, and deterministic.
    let (ls, world) = default_with(|s| s.camera.drop_rate = 0.3);
    let cam = Camera::new(&ls.scenario, &world);
    let count = |seed| {
        let mut rng = stream(seed, "camera");
        (0..200)
            .filter(|_| cam.render(Pose::new(1.0, 1.0, 0.0), &mut rng).is_none())
            .count()
    };
    let d = count(3);
    assert_eq!(d, count(3));
    assert!((30..90).contains(&d), "{d} of 200 dropped");

    // A noisy frame of the background alone (zones tinted) never yields a pose.
    let (ls, world) = default_with(|s| s.camera.noise = 0.08);
    let cam = Camera::new(&ls.scenario, &world);
    let mut rng = stream(2, "camera");
    for _ in 0..30 {
        // Robot far outside the view: the frame is the scene only.
        let f = cam.render(Pose::new(-50.0, -50.0, 0.0), &mut rng).unwrap();
        assert!(camera::perceive(&f, cam.model(), None).is_none());
        let hint = Some(Pose::new(17.0, 1.5, 0.0)); // on the spill
        assert!(camera::perceive(&f, cam.model(), hint).is_none());
    }
}

#[test]
fn slip_zone_tint_is_visible_and_not_confused_with_markers() {
    let (ls, world) = default_with(|s| {
        s.camera.noise = 0.05;
        s.camera.show_zones = true;
    });
    let cam = Camera::new(&ls.scenario, &world);
    let m = cam.model().clone();
    // The spill is tinted in the background.
    let [u, v] = m.world_to_pixel(17.0, 1.5);
    let zone = cam.background().get_pixel(u as u32, v as u32).0;
    let [u, v] = m.world_to_pixel(17.0, 5.0);
    let floor = cam.background().get_pixel(u as u32, v as u32).0;
    assert_ne!(zone, floor);
    assert!(
        zone[1] > zone[0] && zone[1] > zone[2],
        "tint is green: {zone:?}"
    );
    // A robot on the spill (and across its edge) is measured correctly.
    let mut rng = stream(4, "camera");
    let mut worst: f64 = 0.0;
    for k in 0..100 {
        let p = Pose::new(
            16.0 + 0.03 * k as f64,
            2.9 + 0.015 * k as f64,
            0.2 * k as f64,
        );
        let f = cam.render(p, &mut rng).unwrap();
        let z = camera::perceive(&f, &m, None).expect("robot on the spill is found");
        worst = worst.max(z.pose.distance(&p) / m.mpp);
        assert!(wrap_angle(z.pose.theta - p.theta).abs() < 0.1);
    }
    println!("robot on/at the spill edge, noise 0.05: worst position error {worst:.3} px");
    assert!(worst < 1.5);
    // Without show_zones the spill is plain floor.
    let (ls, world) = default_with(|s| s.camera.show_zones = false);
    let cam = Camera::new(&ls.scenario, &world);
    let [u, v] = m.world_to_pixel(17.0, 1.5);
    assert_eq!(
        cam.background().get_pixel(u as u32, v as u32).0,
        camera::render::Camera::new(&ls.scenario, &world)
            .background()
            .get_pixel(u as u32, (v - 100.0) as u32)
            .0
    );
}

#[test]
fn timed_zones_appear_only_while_active_with_render_at() {
    let (ls, world) = default_with(|s| {
        s.floor.zone.push(slipwatch::scenario::ZoneSpec {
            name: Some("puddle".into()),
            friction: Some(0.1),
            shape: slipwatch::scenario::ZoneShape::Circle,
            center: Some([5.0, 2.0]),
            radius: Some(0.5),
            active: Some([10.0, 20.0]),
            ..Default::default()
        });
    });
    let cam = Camera::new(&ls.scenario, &world);
    let [u, v] = cam.model().world_to_pixel(5.0, 2.0);
    let at = |img: &image::RgbImage| img.get_pixel(u as u32, v as u32).0;
    let floor = camera::palette::FLOOR;
    assert_ne!(at(cam.background()), floor, "render() shows every zone");
    assert_eq!(at(cam.background_at(5.0)), floor);
    assert_ne!(at(cam.background_at(10.0)), floor);
    assert_ne!(at(cam.background_at(19.9)), floor);
    assert_eq!(at(cam.background_at(20.0)), floor);
    // The spill (always active) stays tinted at every time.
    let [su, sv] = cam.model().world_to_pixel(17.0, 1.5);
    assert_ne!(
        cam.background_at(5.0).get_pixel(su as u32, sv as u32).0,
        floor
    );
    let p = Pose::new(8.0, 2.0, 0.0);
    let f = cam.render_at(p, 12.0, &mut stream(1, "camera")).unwrap();
    assert_ne!(at(&f), floor);
    assert!(
        camera::perceive(&f, cam.model(), None)
            .unwrap()
            .pose
            .distance(&p)
            < 0.01
    );
}

#[test]
fn robot_partly_outside_the_window_is_none_or_correct() {
    let window = [4.0, 0.5, 8.0, 2.5];
    for blur in [0.0, 1.0] {
        let (ls, world) = default_with(|s| {
            s.camera.window = Some(window);
            s.camera.noise = 0.03;
            s.camera.blur = blur;
        });
        let cam = Camera::new(&ls.scenario, &world);
        let m = cam.model().clone();
        assert_eq!((m.width, m.height), (160, 80));
        let mut rng = stream(5, "camera");
        let (mut none, mut ok) = (0, 0);
        // Sweep the robot across the right and bottom edges of the window at many headings.
        for k in 0..400 {
            let t = 0.002 * k as f64;
            for p in [
                Pose::new(7.5 + t, 1.5, 0.37 * k as f64),
                Pose::new(6.0, 1.0 - t, 0.37 * k as f64),
            ] {
                let f = cam.render(p, &mut rng).unwrap();
                for hint in [None, Some(p)] {
                    match camera::perceive(&f, &m, hint) {
                        None => none += 1,
                        Some(z) => {
                            ok += 1;
                            let e = z.pose.distance(&p) / m.mpp;
                            let eth = wrap_angle(z.pose.theta - p.theta).abs();
                            assert!(
                                e < 1.0 && eth < 0.05,
                                "wrong pose at {p:?}: {e} px, {eth} rad"
                            );
                        }
                    }
                }
            }
        }
        println!("blur {blur}: robot across the window edge: {ok} correct, {none} none");
        assert!(ok > 0 && none > 0);
        // Entirely outside: none.
        let f = cam.render(Pose::new(12.0, 1.5, 0.0), &mut rng).unwrap();
        assert!(camera::perceive(&f, &m, None).is_none());
    }
}

#[test]
fn a_wrong_hint_falls_back_to_the_whole_frame() {
    let (ls, world) = default_with(|s| s.camera.noise = 0.05);
    let cam = Camera::new(&ls.scenario, &world);
    let p = Pose::new(10.5, 5.0, 2.0);
    let f = cam.render(p, &mut stream(3, "camera")).unwrap();
    for hint in [
        Pose::new(2.0, 2.0, 0.0),
        Pose::new(10.9, 5.0, 0.0),
        Pose::new(f64::NAN, 0.0, 0.0),
    ] {
        let z = camera::perceive(&f, cam.model(), Some(hint)).expect("found by fallback");
        assert!(z.pose.distance(&p) < 0.01, "{z:?}");
    }
}

#[test]
fn blur_keeps_perception_accurate() {
    let (ls, world) = default_with(|s| {
        s.camera.blur = 0.8;
        s.camera.noise = 0.02;
    });
    let cam = Camera::new(&ls.scenario, &world);
    let mut poses = stream(6, "test-poses");
    let mut rng = stream(6, "camera");
    let (mut sq, mut n) = (0.0, 0);
    for _ in 0..100 {
        let p = free_pose(&world, 0.22, &mut poses, world.grid.bounds());
        let f = cam.render(p, &mut rng).unwrap();
        let z = camera::perceive(&f, cam.model(), None).expect("found under blur");
        sq += (z.pose.distance(&p) / cam.model().mpp).powi(2);
        n += 1;
    }
    let rms = (sq / n as f64).sqrt();
    println!("blur 0.8 px, noise 0.02: RMS position {rms:.3} px");
    assert!(rms < 0.5);
}

#[test]
fn rendering_is_deterministic() {
    let (ls, world) = default_with(|s| s.camera.noise = 0.05);
    let cam = Camera::new(&ls.scenario, &world);
    let p = Pose::new(10.5, 5.0, 1.0);
    let a = cam.render(p, &mut stream(9, "camera")).unwrap();
    let b = Camera::new(&ls.scenario, &world)
        .render(p, &mut stream(9, "camera"))
        .unwrap();
    assert_eq!(a.as_raw(), b.as_raw());
    let c = cam.render(p, &mut stream(10, "camera")).unwrap();
    assert_ne!(a.as_raw(), c.as_raw());
}

#[test]
fn bad_camera_keys_are_errors_not_panics() {
    let (mut ls, world) = default_with(|_| {});
    ls.scenario.camera.meters_per_pixel = 0.0;
    let e = Camera::try_new(&ls.scenario, &world).err().expect("error");
    assert!(e.to_string().contains("camera.meters_per_pixel"), "{e}");
    ls.scenario.camera.meters_per_pixel = 0.025;
    ls.scenario.camera.window = Some([1.0, 1.0, 0.5, 2.0]);
    let e = Camera::try_new(&ls.scenario, &world).err().expect("error");
    assert!(e.to_string().contains("camera.window"), "{e}");
}

#[test]
fn frame_writer_writes_all_frames_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("frames");
    let (ls, world) = default_with(|_| {});
    let cam = Camera::new(&ls.scenario, &world);
    let fw = FrameWriter::new(&out).unwrap();
    let mut rng = stream(1, "camera");
    for k in 0..24 {
        let f = cam
            .render(Pose::new(1.0 + 0.05 * k as f64, 1.0, 0.0), &mut rng)
            .unwrap();
        fw.submit(format!("camera_{k:05}.png"), f);
    }
    assert_eq!(fw.finish().unwrap(), 24);
    let names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names.len(), 24, "no temporary files left: {names:?}");
    let img = image::open(out.join("camera_00007.png")).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (cam.model().width, cam.model().height));
    // A bad name is reported by finish, not a panic.
    let fw = FrameWriter::new(&out).unwrap();
    fw.submit("a/b.png".into(), img);
    assert!(fw.finish().is_err());
}

#[test]
fn annotate_draws_overlay_and_fault_banner() {
    let (ls, world) = default_with(|_| {});
    let cam = Camera::new(&ls.scenario, &world);
    let p = Pose::new(5.0, 2.0, 0.5);
    let f = cam.render_clean(p);
    let parts = [Pose::new(5.1, 2.0, 0.5), Pose::new(4.9, 2.1, 0.4)];
    let path = [[1.0, 1.0], [5.0, 2.0], [10.0, 2.0]];
    let mut ov = ViewOverlay {
        true_pose: p,
        measured: Some(Pose::new(5.01, 2.0, 0.5)),
        estimate: Some(Pose::new(5.05, 2.02, 0.45)),
        particles: &parts,
        path: &path,
        fault_declared: false,
        fault_active: false,
    };
    let a = camera::annotate(&f, cam.model(), &ov);
    assert_eq!(a.dimensions(), f.dimensions());
    assert_ne!(a.as_raw(), f.as_raw());
    assert_ne!(a.get_pixel(400, 2).0, [220, 0, 0]);
    ov.fault_declared = true;
    let b = camera::annotate(&f, cam.model(), &ov);
    assert_eq!(b.get_pixel(400, 2).0, [220, 0, 0]);
}

fn nav2_warehouse() -> Option<(LoadedScenario, World)> {
    let Some(dir) = nav2_maps() else {
        slipwatch::shared_data::report_skip("the real-map camera test");
        return None;
    };
    println!(
        "exercising the real Nav2 warehouse map in {}",
        dir.display()
    );
    let text = "name = \"nav2-warehouse\"\n[map]\nyaml = \"warehouse.yaml\"\n\
                [task]\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 1.0]\n\
                [camera]\nmeters_per_pixel = 0.03\nnoise = 0.02\n";
    let ls = LoadedScenario::from_text(dir.join("inline.toml"), Source::Dir(dir), text.into())
        .expect("scenario");
    let w = World::build(&ls).expect("nav2 warehouse world");
    Some((ls, w))
}

#[test]
fn nav2_warehouse_full_frame() {
    let Some((ls, world)) = nav2_warehouse() else {
        return;
    };
    let cam = Camera::new(&ls.scenario, &world);
    assert_eq!((cam.model().width, cam.model().height), (1006, 1674));
    let mut poses = stream(11, "test-poses");
    let mut rng = stream(11, "camera");
    let (mut sq, mut found) = (0.0, 0);
    for _ in 0..40 {
        let p = free_pose(&world, 0.22, &mut poses, world.grid.bounds());
        let f = cam.render(p, &mut rng).unwrap();
        if let Some(z) = camera::perceive(&f, cam.model(), None) {
            found += 1;
            sq += (z.pose.distance(&p) / cam.model().mpp).powi(2);
        }
    }
    let rms = (sq / found.max(1) as f64).sqrt();
    println!("nav2 warehouse: found {found}/40, RMS {rms:.3} px");
    assert_eq!(found, 40);
    assert!(rms < 0.5);
}

//! Detectors on synthetic runs: the ideal robot of Eq. 1 with a camera of
//! 1 cm / 0.02 rad noise; faults are kinematic (the body moves at a fraction of
//! what the encoders report, which keep reporting full speed).

use rand_distr::{Distribution, Normal};
use slipwatch::detect::{Detector, DetectorKind, DetectorStep};
use slipwatch::filter::{FilterStep, Observation, ParticleFilter};
use slipwatch::model::{DiffDrive, Pose, wrap_angle};
use slipwatch::rng::{Stream, stream};
use slipwatch::scenario::{DetectorParams, FilterParams};

const DT: f64 = 0.1;
const ROBOT: DiffDrive = DiffDrive {
    wheel_radius: 0.05,
    half_axle: 0.15,
};

/// What the true robot does with the encoder speeds from `onset` on.
#[derive(Clone, Copy, Debug)]
enum Fault {
    None,
    /// Both wheels move the body at this fraction of the encoder speed.
    Slip(f64),
    /// One wheel (0 = left, 1 = right) moves the body at this fraction.
    OneWheel(usize, f64),
    /// The body is pushed forward by this much per step on top of the wheels.
    Push(f64),
    /// The body slides sideways (left) this much per step.
    Slide(f64),
}

/// Filter settings matched to this file's synthetic camera (1 cm, 0.02 rad) and its
/// noisier synthetic wheels, not to the rendered camera the scenario defaults fit.
fn synthetic_filter() -> FilterParams {
    FilterParams {
        wheel_speed_noise: 0.3,
        camera_sigma: [0.02, 0.02, 0.05],
        ..FilterParams::default()
    }
}

fn command(t: usize) -> [f64; 2] {
    ROBOT.wheel_speeds(0.5, 0.3 * (t as f64 * 0.02).sin())
}

struct Run {
    steps: Vec<(FilterStep, DetectorStep, f64)>,
}

impl Run {
    fn first_alarm(&self) -> Option<usize> {
        self.steps.iter().position(|(_, d, _)| d.first_alarm)
    }
}

fn simulate(
    kind: DetectorKind,
    seed: u64,
    steps: usize,
    fault: Fault,
    onset: usize,
    fp: &FilterParams,
) -> Run {
    let mut rng: Stream = stream(seed, "detect-test");
    let wheel_noise = Normal::new(0.0, 0.05).unwrap();
    let cam_p = Normal::new(0.0, 0.01).unwrap();
    let cam_t = Normal::new(0.0, 0.02).unwrap();
    let mut truth = Pose::new(1.0, 1.0, 0.2);
    let mut pf = ParticleFilter::new(fp, ROBOT, DT, truth, seed);
    let mut det = Detector::new(&DetectorParams {
        kind,
        warmup_steps: Some(5),
        ..DetectorParams::default()
    });
    let mut out = Vec::new();
    for t in 0..steps {
        let cmd = command(t);
        let w = [
            cmd[0] + wheel_noise.sample(&mut rng),
            cmd[1] + wheel_noise.sample(&mut rng),
        ];
        let enc = w;
        let faulty = t >= onset;
        truth = match (faulty, fault) {
            (false, _) | (true, Fault::None) => ROBOT.propagate(truth, w, DT),
            (true, Fault::Slip(eta)) => ROBOT.propagate(truth, [w[0] * eta, w[1] * eta], DT),
            (true, Fault::OneWheel(i, eta)) => {
                let mut ww = w;
                ww[i] *= eta;
                ROBOT.propagate(truth, ww, DT)
            }
            (true, Fault::Push(d)) => {
                let p = ROBOT.propagate(truth, w, DT);
                Pose::new(p.x + d * p.theta.cos(), p.y + d * p.theta.sin(), p.theta)
            }
            (true, Fault::Slide(d)) => {
                let p = ROBOT.propagate(truth, w, DT);
                Pose::new(p.x - d * p.theta.sin(), p.y + d * p.theta.cos(), p.theta)
            }
        };
        let z = Observation::new(Pose::new(
            truth.x + cam_p.sample(&mut rng),
            truth.y + cam_p.sample(&mut rng),
            wrap_angle(truth.theta + cam_t.sample(&mut rng)),
        ));
        // 5 % of frames dropped.
        let z = if (t * 7919 + seed as usize) % 20 == 3 {
            None
        } else {
            Some(z)
        };
        let fs = pf.step(enc, z.as_ref());
        let d = det.update(&fs, z.as_ref());
        let err = z.map_or(f64::NAN, |z| fs.estimate.distance(&z.pose));
        out.push((fs, d, err));
    }
    Run { steps: out }
}

#[test]
fn nominal_runs_never_alarm() {
    let fp = synthetic_filter();
    for kind in [
        DetectorKind::Nis,
        DetectorKind::Cusum,
        DetectorKind::Threshold,
    ] {
        let mut max_score: f64 = 0.0;
        for seed in 0..20 {
            let run = simulate(kind, seed, 600, Fault::None, usize::MAX, &fp);
            assert_eq!(run.first_alarm(), None, "{kind:?} false alarm, seed {seed}");
            for (_, d, _) in &run.steps[5..] {
                max_score = max_score.max(d.score);
            }
        }
        println!("{kind:?}: max nominal score {max_score:.3}");
    }
}

fn latency(kind: DetectorKind, fault: Fault, fp: &FilterParams) -> Vec<usize> {
    (0..8)
        .map(|seed| {
            let onset = 100 + 13 * seed as usize;
            let run = simulate(kind, seed, onset + 60, fault, onset, fp);
            let a = run
                .first_alarm()
                .unwrap_or_else(|| panic!("{kind:?} {fault:?} missed, seed {seed}"));
            assert!(
                a >= onset,
                "{kind:?} {fault:?} alarm before onset, seed {seed}"
            );
            a - onset
        })
        .collect()
}

#[test]
fn nis_and_cusum_catch_a_slip_within_three_steps() {
    // Latency = alarm step − first step the body moved wrongly (at 0.5 m/s the
    // discrepancy exceeds a 2.5 cm camera pixel on that very step).
    for fp in [
        synthetic_filter(),
        FilterParams {
            camera_sigma: [0.01, 0.01, 0.02],
            ..synthetic_filter()
        },
    ] {
        for kind in [DetectorKind::Nis, DetectorKind::Cusum] {
            for fault in [Fault::Slip(0.0), Fault::Slip(0.3)] {
                let l = latency(kind, fault, &fp);
                println!(
                    "camera_sigma {:?} {kind:?} {fault:?}: latency steps {l:?}",
                    fp.camera_sigma
                );
                assert!(l.iter().all(|&l| l <= 3), "{kind:?} {fault:?}: {l:?}");
            }
        }
    }
}

#[test]
fn threshold_detector_needs_two_metres() {
    let fp = synthetic_filter();
    let onset = 50;
    let run = simulate(
        DetectorKind::Threshold,
        4,
        400,
        Fault::Slip(0.0),
        onset,
        &fp,
    );
    let a = run.first_alarm().expect("threshold detector never fired");
    for (i, (fs, d, err)) in run.steps.iter().enumerate() {
        assert!(
            i > a || !fs.recovered,
            "recovery at step {i} would reset the error"
        );
        if i < a {
            assert!(!d.alarm);
            assert!(d.score <= 2.0 || d.warmup);
        } else {
            assert!(d.alarm);
        }
        if i == a {
            assert!(*err > 2.0 && d.score > 2.0, "{err}");
            println!(
                "threshold alarm {} steps after onset, error {err:.3} m",
                a - onset
            );
        }
    }
    // Much slower than the NIS test.
    assert!(a - onset > 10);
}

#[test]
fn warmup_missing_data_and_latching() {
    let fp = synthetic_filter();
    let start = Pose::new(0.0, 0.0, 0.0);
    for kind in [
        DetectorKind::Threshold,
        DetectorKind::Nis,
        DetectorKind::Cusum,
    ] {
        let mut pf = ParticleFilter::new(&fp, ROBOT, DT, start, 1);
        // A constant far measurement is a steady disagreement the filter would
        // re-lock onto; this test is about the detector's mechanics.
        pf.set_relock(false);
        let mut det = Detector::new(&DetectorParams {
            kind,
            warmup_steps: Some(5),
            ..DetectorParams::default()
        });
        // A wildly wrong (but not lost) measurement during warm-up: no alarm.
        let bad = Observation::new(Pose::new(3.0, 0.0, 0.0));
        for _ in 0..5 {
            let fs = pf.step([0.0, 0.0], Some(&bad));
            let d = det.update(&fs, Some(&bad));
            assert!(d.warmup && !d.alarm, "{kind:?}");
        }
        // Missing data: state and score held, no alarm.
        let fs = pf.step([0.0, 0.0], None);
        let d1 = det.update(&fs, None);
        assert!(d1.held && !d1.alarm && !d1.warmup);
        let d2 = det.update(&pf.step([0.0, 0.0], None), None);
        assert_eq!(d1.score, d2.score);
        // Now the far measurement after warm-up: alarm, latched.
        let mut first = None;
        for i in 0..10 {
            let far = Observation::new(Pose::new(3.0 + 0.01 * i as f64, 0.0, 0.0));
            let fs = pf.step([0.0, 0.0], Some(&far));
            let d = det.update(&fs, Some(&far));
            if d.first_alarm {
                assert!(first.is_none());
                first = Some(i);
            }
            if first.is_some() {
                assert!(d.alarm);
            }
        }
        assert!(first.is_some(), "{kind:?} never alarmed");
        // Stays latched on good data and on missing data.
        let d = det.update(&pf.step([0.0, 0.0], None), None);
        assert!(d.alarm && !d.first_alarm);
    }
}

#[test]
fn defaults_and_descriptions() {
    let mk = |kind, f: fn(&mut DetectorParams)| {
        let mut p = DetectorParams {
            kind,
            ..DetectorParams::default()
        };
        f(&mut p);
        Detector::new(&p)
    };
    let t = mk(DetectorKind::Threshold, |_| {});
    assert_eq!(t.threshold(), 2.0);
    assert_eq!(t.kind(), DetectorKind::Threshold);
    assert!(t.describe().contains("2 m"), "{}", t.describe());
    let n = mk(DetectorKind::Nis, |_| {});
    assert!((n.threshold() - 30.664_849_706_154_268).abs() < 1e-9);
    assert!(n.describe().contains("30.665"), "{}", n.describe());
    let n5 = mk(DetectorKind::Nis, |p| p.window = Some(5));
    // χ²(15) upper 1e-6.
    assert!((n5.threshold() - 56.493_442_499_699_6).abs() < 1e-9);
    let nf = mk(DetectorKind::Nis, |p| p.false_alarm = Some(1e-3));
    assert!((nf.threshold() - 16.266_236_196_238_13).abs() < 1e-9);
    let ng = mk(DetectorKind::Nis, |p| p.threshold = Some(12.0));
    assert_eq!(ng.threshold(), 12.0);
    assert!(ng.describe().contains("given"));
    let c = mk(DetectorKind::Cusum, |_| {});
    assert_eq!(c.threshold(), 30.0);
    assert!(
        c.describe().contains("NIS - 6") && c.describe().contains("h = 30"),
        "{}",
        c.describe()
    );
    // The parameters' rules live in validation, the one place that refuses bad values
    // (naming the key) before any detector is built.
    let refused = |kind: DetectorKind, edit: fn(&mut DetectorParams)| {
        let mut ls = slipwatch::scenario::LoadedScenario::embedded_default();
        ls.scenario.detector.kind = kind;
        edit(&mut ls.scenario.detector);
        match slipwatch::scenario::validate::validate(&ls) {
            Ok(_) => Vec::new(),
            Err(errors) => errors.into_iter().filter_map(|e| e.key).collect::<Vec<_>>(),
        }
    };
    assert!(refused(DetectorKind::Nis, |_| {}).is_empty());
    for (kind, edit, key) in [
        (
            DetectorKind::Nis,
            (|p| p.window = Some(0)) as fn(&mut DetectorParams),
            "detector.window",
        ),
        (
            DetectorKind::Nis,
            |p| p.false_alarm = Some(0.0),
            "detector.false_alarm",
        ),
        (
            DetectorKind::Nis,
            |p| p.threshold = Some(-1.0),
            "detector.threshold",
        ),
        (
            DetectorKind::Nis,
            |p| p.threshold = Some(f64::NAN),
            "detector.threshold",
        ),
        (
            DetectorKind::Cusum,
            |p| p.drift = Some(f64::INFINITY),
            "detector.drift",
        ),
    ] {
        let keys = refused(kind, edit);
        assert!(keys.iter().any(|k| k == key), "{key}: {keys:?}");
    }
}

/// Every synthetic fault pattern (both wheels, one wheel, pushed forward, sliding
/// sideways) raises the NIS alarm soon after onset and not before.
#[test]
fn every_fault_pattern_is_detected_after_onset() {
    let onset = 80;
    for seed in 0..4 {
        for fault in [
            Fault::Slip(0.0),
            Fault::Slip(0.3),
            Fault::OneWheel(0, 0.0),
            Fault::OneWheel(1, 0.0),
            Fault::Push(0.04),
            Fault::Slide(0.04),
        ] {
            let run = simulate(
                DetectorKind::Nis,
                seed,
                onset + 40,
                fault,
                onset,
                &synthetic_filter(),
            );
            let a = run
                .first_alarm()
                .unwrap_or_else(|| panic!("{fault:?} missed (seed {seed})"));
            assert!((onset..onset + 40).contains(&a), "{fault:?}: alarm at {a}");
        }
    }
}

#[test]
fn windowed_nis_is_quiet_nominally_and_still_fast() {
    let fp = synthetic_filter();
    let run_with = |seed: u64, fault: Fault, onset: usize, steps: usize| {
        let mut rng: Stream = stream(seed, "window-test");
        let cam = Normal::new(0.0, 0.01).unwrap();
        let mut truth = Pose::new(0.0, 0.0, 0.0);
        let mut pf = ParticleFilter::new(&fp, ROBOT, DT, truth, seed);
        let mut det = Detector::new(&DetectorParams {
            kind: DetectorKind::Nis,
            window: Some(3),
            warmup_steps: Some(5),
            ..DetectorParams::default()
        });
        for t in 0..steps {
            let u = command(t);
            let eta = match fault {
                Fault::Slip(e) if t >= onset => e,
                _ => 1.0,
            };
            truth = ROBOT.propagate(truth, [u[0] * eta, u[1] * eta], DT);
            let z = Observation::new(Pose::new(
                truth.x + cam.sample(&mut rng),
                truth.y + cam.sample(&mut rng),
                truth.theta + 2.0 * cam.sample(&mut rng),
            ));
            let d = det.update(&pf.step(u, Some(&z)), Some(&z));
            if d.first_alarm {
                return Some(t);
            }
        }
        None
    };
    // χ²(9) bound at 1e-6.
    let d = Detector::new(&DetectorParams {
        kind: DetectorKind::Nis,
        window: Some(3),
        ..DetectorParams::default()
    });
    assert!((d.threshold() - 44.810_937_870_620_26).abs() < 1e-9);
    for seed in 0..10 {
        assert_eq!(run_with(seed, Fault::None, usize::MAX, 600), None);
        let a = run_with(seed, Fault::Slip(0.3), 100, 160).expect("window-3 NIS missed the slip");
        assert!((100..=104).contains(&a), "alarm at {a}");
    }
}

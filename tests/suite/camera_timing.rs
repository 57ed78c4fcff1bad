//! The camera in time: its own rate, latency, jitter and bursts of losses, and the
//! robot's fixed lag behind them (each frame used at the step it was taken).

use slipwatch::run::{LoopOptions, Summary, simulate};
use slipwatch::scenario::{CameraParams, LoadedScenario, validate};
use slipwatch::sweep::monte_carlo::run_scenario;

fn run_with(camera: CameraParams, seed: Option<u64>) -> Summary {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.camera = camera;
    let (world, _) = validate::validate(&ls).expect("valid camera");
    let s = match seed {
        Some(r) => run_scenario(&ls.scenario, r),
        None => ls.scenario,
    };
    simulate(&s, &world, &LoopOptions::default())
        .unwrap()
        .summary
}

fn camera(rate: Option<f64>, latency: f64, jitter: f64) -> CameraParams {
    CameraParams {
        rate,
        latency,
        latency_jitter: jitter,
        ..CameraParams::default()
    }
}

fn latency_s(s: &Summary) -> f64 {
    s.detection
        .as_ref()
        .and_then(|d| d.latency_s)
        .unwrap_or_else(|| panic!("no detection\n{}", s.text()))
}

#[test]
fn the_default_camera_is_the_explicit_every_step_camera() {
    let a = run_with(CameraParams::default(), None);
    let b = run_with(camera(Some(10.0), 0.0, 0.0), None);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

#[test]
fn latency_delays_detection_by_at_most_the_latency_and_a_frame() {
    let base = run_with(CameraParams::default(), None);
    let b = latency_s(&base);
    for (rate, latency, jitter) in [
        (10.0, 0.1, 0.0),
        (10.0, 0.3, 0.0),
        (5.0, 0.1, 0.0),
        (10.0, 0.1, 0.2),
    ] {
        let s = run_with(camera(Some(rate), latency, jitter), None);
        let l = latency_s(&s);
        println!(
            "rate {rate} Hz, latency {latency} s, jitter {jitter} s: {l:.2} s (ideal camera {b:.2} s)"
        );
        assert!(!s.false_alarm && !s.missed, "{}", s.text());
        // The fixed lag is ⌈(latency + jitter) / dt⌉ steps; a slower camera sees the slip
        // up to one frame later.
        let bound = b + latency + jitter + 1.0 / rate + 1e-9;
        assert!(
            l >= b + latency - 1e-9 && l <= bound,
            "latency {l} s outside [{}, {bound}]",
            b + latency
        );
    }
}

#[test]
fn jittered_out_of_order_frames_are_deterministic_and_bursts_lose_frames() {
    let c = CameraParams {
        burst_rate: 0.02,
        burst_length: 4.0,
        ..camera(Some(10.0), 0.05, 0.25)
    };
    let a = run_with(c.clone(), None);
    let b = run_with(c, None);
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    assert!(a.dropped_frames > 0, "no frame lost\n{}", a.text());
    assert!(!a.false_alarm, "{}", a.text());
}

#[test]
fn ten_seeds_at_ten_hz_and_a_tenth_of_a_second_detect_every_observable_slip() {
    for r in 0..10 {
        let s = run_with(camera(Some(10.0), 0.1, 0.0), Some(r));
        assert!(!s.false_alarm, "run {r}: false alarm\n{}", s.text());
        if s.observable_step.is_some() {
            assert!(
                s.detection.is_some(),
                "run {r}: observable slip missed\n{}",
                s.text()
            );
        }
    }
}

#[test]
fn a_camera_faster_than_the_control_loop_is_rejected_by_key() {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.camera.rate = Some(30.0);
    let errs = validate::validate(&ls).unwrap_err();
    let text: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
    assert!(
        text.iter()
            .any(|t| t.contains("camera.rate") && t.contains("1/dt")),
        "{text:?}"
    );
    ls.scenario.camera.rate = None;
    ls.scenario.camera.latency = f64::NAN;
    ls.scenario.camera.burst_length = 0.5;
    let text: Vec<String> = validate::validate(&ls)
        .unwrap_err()
        .iter()
        .map(|e| e.to_string())
        .collect();
    assert!(
        text.iter().any(|t| t.contains("camera.latency")),
        "{text:?}"
    );
    assert!(
        text.iter().any(|t| t.contains("camera.burst_length")),
        "{text:?}"
    );
}

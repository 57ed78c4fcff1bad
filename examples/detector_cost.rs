//! What an external detector costs per control step, against the whole built-in step.
//!
//! `cargo run --release --example detector_cost [SCENARIO [REPEAT]]` (default:
//! `tests/scenarios/clean.toml`, a fault-free drive to the goal, 3 repeats) runs the scenario
//! with the built-in `cusum` and with `examples/detectors/cusum.py` (`frames = "none"`),
//! timing each detector's `step` (request, the child's answer, reply) apart from the rest
//! of the step, and the child's start-up (spawn to `ready`) apart from both. Wall time on a
//! shared host includes waiting to be scheduled, so the CPU time of each whole run (this
//! process and its reaped children, getrusage(2)) is reported too: the external run's
//! extra CPU per step, start-up included, is what the detector costs the machine. Prints
//! the medians in µs per step.

use slipwatch::detect::external::External;
use slipwatch::detect::{Detector, FaultDetector, Output, StepInput};
use slipwatch::run::{LoopOptions, simulate, simulate_with};
use slipwatch::scenario::{DetectorKind, LoadedScenario, validate};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A detector wrapper summing the time spent in `step`.
struct Timed<D> {
    inner: D,
    spent: std::rc::Rc<std::cell::Cell<Duration>>,
}

impl<D: FaultDetector> FaultDetector for Timed<D> {
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn step(&mut self, x: &StepInput) -> Result<Output, String> {
        let t = Instant::now();
        let out = self.inner.step(x);
        self.spent.set(self.spent.get() + t.elapsed());
        out
    }
    fn rearm(&mut self, warmup: usize) -> Result<(), String> {
        self.inner.rearm(warmup)
    }
    fn finish(&mut self, steps: usize) -> Result<(), String> {
        self.inner.finish(steps)
    }
}

/// CPU time used so far by this process and by its reaped children, µs.
fn cpu_us() -> f64 {
    let of = |who| {
        // SAFETY: getrusage fills the struct it is given.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(who, &mut u) };
        let t = |v: libc::timeval| v.tv_sec as f64 * 1e6 + v.tv_usec as f64;
        t(u.ru_utime) + t(u.ru_stime)
    };
    of(libc::RUSAGE_SELF) + of(libc::RUSAGE_CHILDREN)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("tests/scenarios/clean.toml"));
    let repeat: usize = args.get(1).map_or(3, |r| r.parse().expect("REPEAT"));
    let mut ls = LoadedScenario::from_path(&path).expect("scenario loads");
    ls.scenario.output.frames = slipwatch::scenario::FramesKind::None;
    let (world, _) = validate::validate(&ls).expect("scenario is valid");
    let mut ext = ls.scenario.clone();
    ext.detector.kind = DetectorKind::External;
    ext.detector.command = vec![
        "python3".into(),
        root.join("examples/detectors/cusum.py")
            .to_string_lossy()
            .into(),
    ];
    let camera = slipwatch::camera::Camera::try_new(&ext, &world).expect("camera");
    let (mut whole, mut builtin, mut external, mut startup) = (vec![], vec![], vec![], vec![]);
    let (mut cpu_builtin, mut cpu_external, mut cpu_startup) = (vec![], vec![], vec![]);
    let mut steps = 0;
    for _ in 0..repeat {
        // Start-up alone: spawn, hello / ready, bye, reaped.
        let cpu0 = cpu_us();
        let mut e = External::start(&ext, camera.model()).expect("detector starts");
        e.finish(0).expect("bye");
        drop(e);
        cpu_startup.push(cpu_us() - cpu0);
        let t = Instant::now();
        let d = simulate(&ls.scenario, &world, &LoopOptions::default()).expect("run");
        steps = d.summary.steps;
        whole.push(t.elapsed().as_secs_f64() * 1e6 / steps as f64);
        for (kind, out) in [(0, &mut builtin), (1, &mut external)] {
            let cpu0 = cpu_us();
            let spent = std::rc::Rc::new(std::cell::Cell::new(Duration::ZERO));
            let det: Box<dyn FaultDetector> = if kind == 0 {
                Box::new(Timed {
                    inner: Detector::new(&ls.scenario.detector),
                    spent: spent.clone(),
                })
            } else {
                let e = External::start(&ext, camera.model()).expect("detector starts");
                startup.push(e.startup.as_secs_f64() * 1e3);
                Box::new(Timed {
                    inner: e,
                    spent: spent.clone(),
                })
            };
            let d = simulate_with(&ls.scenario, &world, &LoopOptions::default(), det).expect("run");
            assert_eq!(d.summary.steps, steps, "the detectors must agree");
            out.push(spent.get().as_secs_f64() * 1e6 / steps as f64);
            let cpu = (cpu_us() - cpu0) / steps as f64;
            if kind == 0 {
                cpu_builtin.push(cpu);
            } else {
                cpu_external.push(cpu);
            }
        }
    }
    let (w, b, e) = (median(whole), median(builtin), median(external));
    println!(
        "{}: {steps} steps, median of {repeat}",
        path.file_name().unwrap_or_default().to_string_lossy()
    );
    println!("  built-in step (whole loop, cusum)       {w:9.1} µs");
    println!("  built-in cusum detector step            {b:9.2} µs");
    println!(
        "  external cusum.py step (frames = none)  {e:9.1} µs = {:.1} % of the built-in step",
        100.0 * e / w
    );
    println!(
        "  external start-up (spawn to ready)      {:9.1} ms",
        median(startup)
    );
    let (cb, ce, cs) = (
        median(cpu_builtin),
        median(cpu_external),
        median(cpu_startup),
    );
    let per_step = ce - cb - cs / steps as f64;
    println!("  CPU per step, built-in run              {cb:9.1} µs");
    println!("  CPU per step, external run              {ce:9.1} µs");
    println!(
        "  CPU of the external start-up            {:9.1} ms",
        cs / 1e3
    );
    println!(
        "  CPU per step of the external detector   {per_step:9.1} µs = {:.1} % of the built-in step (start-up apart)",
        100.0 * per_step / cb
    );
}

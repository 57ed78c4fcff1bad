//! Profiling harness for the particle filter (what `benches/filter.rs` times):
//! `target/release/examples/filter_profile [N [STEPS [THREADS]]]` runs the bench's workload
//! (a slow S-curve, a measurement on 9 steps of 10, the default `[filter]`) with
//! N particles (default 10⁴) for STEPS steps (default 2000) inside a rayon pool of
//! THREADS threads (default 1; the loop runs on a pool thread, as a sweep's runs do),
//! and prints particle-steps per second (of wall and of CPU time) and a hash of every step's estimate, so a
//! change meant to keep the filter's values can be checked bit for bit. Under
//! `valgrind --tool=callgrind` (instructions, not seconds) or `perf record` it
//! shows where a step's time goes.

use slipwatch::filter::{Observation, ParticleFilter};
use slipwatch::model::{DiffDrive, Pose};
use slipwatch::scenario::FilterParams;
use std::hash::{DefaultHasher, Hasher};
use std::time::Instant;

const ROBOT: DiffDrive = DiffDrive {
    wheel_radius: 0.05,
    half_axle: 0.15,
};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("N, STEPS and THREADS are whole numbers"))
        .collect();
    let n = args.first().copied().unwrap_or(10_000);
    let steps = args.get(1).copied().unwrap_or(2_000);
    let threads = args.get(2).copied().unwrap_or(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool");
    pool.install(|| run(n, steps, threads));
}

fn run(n: usize, steps: usize, threads: usize) {
    let params = FilterParams {
        particles: n,
        ..FilterParams::default()
    };
    let mut truth = Pose::new(1.0, 1.0, 0.0);
    let mut pf = ParticleFilter::new(&params, ROBOT, 0.1, truth, 42);
    let mut hash = DefaultHasher::new();
    let mut resampled = 0;
    let cpu0 = cpu_seconds();
    let t0 = Instant::now();
    for t in 1..=steps as u64 {
        let u = ROBOT.wheel_speeds(0.5, 0.3 * (t as f64 * 0.05).sin());
        truth = ROBOT.propagate(truth, u, 0.1);
        let z = Observation::new(truth);
        let z = if t.is_multiple_of(10) { None } else { Some(&z) };
        let fs = pf.step(u, z);
        resampled += usize::from(fs.resampled);
        for v in [fs.estimate.x, fs.estimate.y, fs.estimate.theta, fs.n_eff] {
            hash.write_u64(v.to_bits());
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    let rate = |s: f64| (n * steps) as f64 / s * 1e-6;
    println!(
        "N {n}, {steps} steps, {threads} threads: {:.1} M particle-steps/s ({:.1} per CPU-second), resampled {resampled}, estimate hash {:016x}",
        rate(secs),
        rate(cpu),
        hash.finish()
    );
}

/// User + system CPU time of the process, s: unlike wall time, it leaves out the
/// time a virtual machine's CPU is stolen by its host.
fn cpu_seconds() -> f64 {
    // SAFETY: all-zero is a valid `rusage` (plain integers), which the call then fills.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a valid rusage for the call to write.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(u.ru_utime) + secs(u.ru_stime)
}

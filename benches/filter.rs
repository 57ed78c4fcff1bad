//! Particle-filter step throughput (particle-steps/s) at N = 10³…10⁶ on 1 and 2
//! rayon threads. Run: `cargo bench --bench filter`.
//!
//! The workload: a robot driving a slow S-curve, a measurement on 9 steps of 10
//! (every 10th frame dropped, like a lossy camera), the default `[filter]`
//! (camera σ 0.5 mm, so about one measured step in three resamples). After
//! divan's table a summary prints, per thread count and N, the median and mean
//! step as particle-steps/s of wall time, with 1 thread also the median of the
//! step's thread CPU time (`clock_gettime`; what to trust on a loaded machine,
//! where a step's wall time includes waiting for a core), the process CPU time
//! per particle-step (Linux `/proc/self/stat`), and the 1 → 2 thread speed-up of
//! the median.

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use slipwatch::filter::{Observation, ParticleFilter};
use slipwatch::model::{DiffDrive, Pose};
use slipwatch::scenario::FilterParams;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    divan::main();
    summary();
}

const ROBOT: DiffDrive = DiffDrive {
    wheel_radius: 0.05,
    half_axle: 0.15,
};

const SIZES: [usize; 4] = [1_000, 10_000, 100_000, 1_000_000];

/// The bench's filter and its simulated robot.
struct Workload {
    pool: Arc<rayon::ThreadPool>,
    pf: ParticleFilter,
    truth: Pose,
    t: u64,
}

impl Workload {
    fn new(threads: usize, n: usize) -> Self {
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a rayon pool"),
        );
        let params = FilterParams {
            particles: n,
            ..FilterParams::default()
        };
        let start = Pose::new(1.0, 1.0, 0.0);
        let pf = ParticleFilter::new(&params, ROBOT, 0.1, start, 42);
        Self {
            pool,
            pf,
            truth: start,
            t: 0,
        }
    }

    fn step(&mut self) -> bool {
        self.t += 1;
        let t = self.t;
        let u = ROBOT.wheel_speeds(0.5, 0.3 * (t as f64 * 0.05).sin());
        self.truth = ROBOT.propagate(self.truth, u, 0.1);
        // Every 10th frame dropped, like a lossy camera.
        let z = Observation::new(self.truth);
        let z = if t.is_multiple_of(10) { None } else { Some(&z) };
        let pf = &mut self.pf;
        // One block runs sequentially on the calling thread whatever the pool, and
        // `install` would only add a hand-off to a pool thread to every step.
        if pf.len() <= slipwatch::filter::BLOCK {
            black_box(pf.step(u, z)).resampled
        } else {
            self.pool.install(|| black_box(pf.step(u, z)).resampled)
        }
    }
}

#[divan::bench(consts = [1, 2], args = SIZES, max_time = 3)]
fn step<const THREADS: usize>(bencher: Bencher, n: usize) {
    let mut w = Workload::new(THREADS, n);
    bencher.counter(ItemsCount::new(n)).bench_local(|| w.step());
}

/// User + system CPU time of the whole process, s (`None` if the OS does not say).
fn cpu_seconds() -> Option<f64> {
    // SAFETY: all-zero is a valid `rusage` (plain integers), which the call then fills.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a valid rusage for the call to write.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return None;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(secs(u.ru_utime) + secs(u.ru_stime))
}

/// CPU time of the calling thread, s.
fn thread_cpu() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to write.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Summary of one (threads, N) run.
struct Row {
    /// Median and mean step, M particle-steps/s of wall time.
    median: f64,
    mean: f64,
    /// Median step, M particle-steps/s of thread CPU time (1 thread only).
    median_cpu: Option<f64>,
    /// M particle-steps per second of process CPU time.
    per_cpu: Option<f64>,
    /// Share of steps that resampled.
    resampled: f64,
}

fn measure(threads: usize, n: usize) -> Row {
    let w = Workload::new(threads, n);
    // The whole loop on one of the pool's threads, as a sweep runs its runs: with one
    // thread its CPU clock sees every step; with two the filter's blocks are shared with
    // the other worker without a hand-off into the pool from outside at every step (the
    // divan table above measures that hand-off: its closure runs on the main thread).
    let pool = Arc::clone(&w.pool);
    pool.install(move || run(w, n, threads == 1))
}

fn run(mut w: Workload, n: usize, cpu_clock: bool) -> Row {
    for _ in 0..20 {
        w.step();
    }
    // ≈ 3·10⁸ particle-steps, at least 40 steps; whole multiples of the 10-step pattern.
    let steps = (3e8 / n as f64).clamp(40.0, 20_000.0) as usize / 10 * 10;
    let mut times = Vec::with_capacity(steps);
    let mut cpu_times = Vec::with_capacity(steps);
    let mut resampled = 0usize;
    let cpu0 = cpu_seconds();
    let wall0 = Instant::now();
    for _ in 0..steps {
        let c0 = if cpu_clock { thread_cpu() } else { 0.0 };
        let t0 = Instant::now();
        resampled += usize::from(w.step());
        times.push(t0.elapsed().as_secs_f64());
        if cpu_clock {
            cpu_times.push(thread_cpu() - c0);
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
    times.sort_by(f64::total_cmp);
    cpu_times.sort_by(f64::total_cmp);
    let m = n as f64 * 1e-6;
    Row {
        median: m / times[times.len() / 2],
        mean: m * steps as f64 / wall,
        median_cpu: cpu_times.get(steps / 2).map(|t| m / t),
        per_cpu: cpu.filter(|&c| c > 0.05).map(|c| m * steps as f64 / c),
        resampled: resampled as f64 / steps as f64,
    }
}

fn summary() {
    println!(
        "\nfilter summary (M particle-steps/s; wall = per-step wall time, cpu = process CPU time)"
    );
    println!(
        "{:>7} {:>8} {:>12} {:>10} {:>11} {:>10} {:>10} {:>14}",
        "threads",
        "N",
        "median wall",
        "mean wall",
        "median cpu",
        "per cpu-s",
        "resampled",
        "median 2t / 1t"
    );
    for n in SIZES {
        let mut one = None;
        for threads in [1, 2] {
            let r = measure(threads, n);
            let speedup = one.map_or(String::new(), |o: f64| format!("{:.2}×", r.median / o));
            one.get_or_insert(r.median);
            let opt = |v: Option<f64>| v.map_or("–".to_string(), |c| format!("{c:.1}"));
            println!(
                "{threads:>7} {n:>8} {:>12.1} {:>10.1} {:>11} {:>10} {:>9.0} % {speedup:>14}",
                r.median,
                r.mean,
                opt(r.median_cpu),
                opt(r.per_cpu),
                r.resampled * 100.0
            );
        }
    }
}

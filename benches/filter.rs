//! Particle-filter step throughput (particle-steps/s) at N = 10³…10⁶ on 1 and 2
//! rayon threads. Run: `cargo bench --bench filter`.

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use slipwatch::filter::{Observation, ParticleFilter};
use slipwatch::model::{DiffDrive, Pose};
use slipwatch::scenario::FilterParams;

fn main() {
    divan::main();
}

const ROBOT: DiffDrive = DiffDrive {
    wheel_radius: 0.05,
    half_axle: 0.15,
};

#[divan::bench(consts = [1, 2], args = [1_000, 10_000, 100_000, 1_000_000], max_time = 3)]
fn step<const THREADS: usize>(bencher: Bencher, n: usize) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(THREADS)
        .build()
        .unwrap();
    let params = FilterParams {
        particles: n,
        ..FilterParams::default()
    };
    let start = Pose::new(1.0, 1.0, 0.0);
    let mut pf = ParticleFilter::new(&params, ROBOT, 0.1, start, 42);
    let mut truth = start;
    let mut t = 0u64;
    bencher.counter(ItemsCount::new(n)).bench_local(|| {
        t += 1;
        let u = ROBOT.wheel_speeds(0.5, 0.3 * (t as f64 * 0.05).sin());
        truth = ROBOT.propagate(truth, u, 0.1);
        // Every 10th frame dropped, like a lossy camera.
        let z = Observation::new(truth);
        let z = if t.is_multiple_of(10) { None } else { Some(&z) };
        // One block runs sequentially on the calling thread whatever the pool, and
        // `install` would only add a hand-off to a pool thread to every step.
        if n <= slipwatch::filter::BLOCK {
            black_box(pf.step(u, z))
        } else {
            black_box(pool.install(|| pf.step(u, z)))
        }
    });
}

//! Particle filter (Algorithm 1) against a simulated ideal robot: Eq. 1 with
//! noisy wheels for the truth, synthetic camera = true pose + Gaussian noise.

use rand::RngExt;
use rand_distr::{Distribution, Normal};
use slipwatch::filter::{FilterStep, Observation, ParticleFilter};
use slipwatch::model::{DiffDrive, Pose, wrap_angle};
use slipwatch::rng::{Stream, stream};
use slipwatch::scenario::FilterParams;

const DT: f64 = 0.1;
const ROBOT: DiffDrive = DiffDrive {
    wheel_radius: 0.05,
    half_axle: 0.15,
};
/// Synthetic camera noise: 1 cm in position, 0.02 rad in heading.
const CAM_POS: f64 = 0.01;
const CAM_TH: f64 = 0.02;

/// Wheel-speed commands of a wandering 0.5 m/s drive with gentle turns.
fn command(t: usize) -> [f64; 2] {
    let v = 0.5;
    let omega = 0.4 * (t as f64 * 0.03).sin();
    ROBOT.wheel_speeds(v, omega)
}

struct Sim {
    truth: Pose,
    rng: Stream,
}

impl Sim {
    fn new(seed: u64) -> Self {
        Self {
            truth: Pose::new(1.0, 1.0, 0.0),
            rng: stream(seed, "test-sim"),
        }
    }
    /// True wheels = command + small noise; encoders report the true wheels.
    fn step(&mut self, cmd: [f64; 2]) -> [f64; 2] {
        let n = Normal::new(0.0, 0.05).unwrap();
        let w = [
            cmd[0] + n.sample(&mut self.rng),
            cmd[1] + n.sample(&mut self.rng),
        ];
        self.truth = ROBOT.propagate(self.truth, w, DT);
        w
    }
    fn camera(&mut self) -> Observation {
        let p = Normal::new(0.0, CAM_POS).unwrap();
        let t = Normal::new(0.0, CAM_TH).unwrap();
        Observation::new(Pose::new(
            self.truth.x + p.sample(&mut self.rng),
            self.truth.y + p.sample(&mut self.rng),
            wrap_angle(self.truth.theta + t.sample(&mut self.rng)),
        ))
    }
}

/// Filter settings matched to this file's synthetic sensors (1 cm camera, noisy wheels),
/// not to the rendered camera that the scenario defaults are calibrated for.
fn params(n: usize) -> FilterParams {
    FilterParams {
        particles: n,
        wheel_speed_noise: 0.3,
        camera_sigma: [0.02, 0.02, 0.05],
        ..FilterParams::default()
    }
}

fn check_step(fs: &FilterStep, n: usize) {
    assert!(
        fs.n_eff >= 1.0 && fs.n_eff <= n as f64,
        "N_eff {}",
        fs.n_eff
    );
    let p = [fs.estimate.x, fs.estimate.y, fs.estimate.theta];
    let q = [fs.predicted.x, fs.predicted.y, fs.predicted.theta];
    assert!(p.iter().chain(&q).all(|v| v.is_finite()), "{fs:?}");
    assert!(fs.cov.iter().flatten().all(|v| v.is_finite()));
    assert!(fs.predicted_cov.iter().flatten().all(|v| v.is_finite()));
    for i in 0..3 {
        assert!(fs.cov[i][i] >= 0.0 && fs.predicted_cov[i][i] >= 0.0);
    }
    for v in [fs.nis, fs.log_likelihood].into_iter().flatten() {
        assert!(v.is_finite());
    }
    assert!(fs.innovation.is_some() == fs.nis.is_some());
}

#[test]
fn tracks_an_ideal_robot() {
    let n = 1000;
    let mut total_err = 0.0;
    let mut worst: f64 = 0.0;
    let mut nis_sum = 0.0;
    let mut nis_n = 0;
    let seeds = 5;
    let steps = 600;
    for seed in 0..seeds {
        let mut sim = Sim::new(seed);
        let mut pf = ParticleFilter::new(&params(n), ROBOT, DT, sim.truth, seed);
        for t in 0..steps {
            let enc = sim.step(command(t));
            let z = sim.camera();
            let fs = pf.step(enc, Some(&z));
            check_step(&fs, n);
            let e = fs.estimate.distance(&sim.truth);
            total_err += e;
            worst = worst.max(e);
            nis_sum += fs.nis.unwrap();
            nis_n += 1;
            assert!(pf.weights().iter().all(|w| w.is_finite() && *w >= 0.0));
        }
        assert!(pf.resamples() > 0, "never resampled");
        assert_eq!(pf.recoveries(), 0);
        let wsum: f64 = pf.weights().iter().sum();
        assert!((wsum - 1.0).abs() < 1e-9, "weights sum to {wsum}");
    }
    let mean = total_err / (seeds as usize * steps) as f64;
    println!(
        "mean error {mean:.4} m, max {worst:.4} m, mean NIS {:.2}",
        nis_sum / nis_n as f64
    );
    assert!(mean <= 0.03, "mean error {mean}");
    assert!(worst < 0.1, "max error {worst}");
    // The filter's model noise exceeds the simulated noise, so NIS stays
    // near or below its χ²(3) mean of 3.
    assert!(nis_sum / (nis_n as f64) < 4.0);
}

#[test]
fn zero_noise_filter_follows_eq1_exactly() {
    // σ_u = 0 and a point prior: every particle follows DiffDrive::propagate.
    let p = FilterParams {
        particles: 300,
        wheel_speed_noise: 0.0,
        prior_sigma: [0.0; 3],
        ..FilterParams::default()
    };
    let start = Pose::new(2.0, -1.0, 3.0);
    let mut pf = ParticleFilter::new(&p, ROBOT, DT, start, 1);
    let mut truth = start;
    for t in 0..200 {
        let u = [
            4.0 + (t as f64 * 0.1).sin() * 3.0,
            5.0 - (t as f64 * 0.07).cos() * 4.0,
        ];
        truth = ROBOT.propagate(truth, u, DT);
        let fs = pf.step(u, None);
        assert!(
            fs.estimate.distance(&truth) < 1e-9,
            "step {t}: {:?} vs {truth:?}",
            fs.estimate
        );
        assert!(wrap_angle(fs.estimate.theta - truth.theta).abs() < 1e-9);
        assert!(fs.cov.iter().flatten().all(|v| v.abs() < 1e-12));
    }
}

#[test]
fn single_particle_nis_and_likelihood_are_exact() {
    // One particle with no noise: P⁻ = 0, so S = R and the predictive
    // likelihood is N(z; x, R).
    let p = FilterParams {
        particles: 1,
        wheel_speed_noise: 0.0,
        prior_sigma: [0.0; 3],
        camera_sigma: [0.02, 0.03, 0.05],
        ..FilterParams::default()
    };
    let start = Pose::new(0.0, 0.0, 0.0);
    let mut pf = ParticleFilter::new(&p, ROBOT, DT, start, 3);
    let x = ROBOT.propagate(start, [10.0, 10.0], DT);
    let z = Observation::new(Pose::new(x.x + 0.01, x.y - 0.03, x.theta + 0.1));
    let fs = pf.step([10.0, 10.0], Some(&z));
    let nu = fs.innovation.unwrap();
    assert!(
        (nu[0] - 0.01).abs() < 1e-12 && (nu[1] + 0.03).abs() < 1e-12 && (nu[2] - 0.1).abs() < 1e-12
    );
    let want_nis = (0.01f64 / 0.02).powi(2) + (0.03f64 / 0.03).powi(2) + (0.1f64 / 0.05).powi(2);
    assert!((fs.nis.unwrap() - want_nis).abs() < 1e-9, "{:?}", fs.nis);
    let want_ll =
        -0.5 * want_nis - 1.5 * (2.0 * std::f64::consts::PI).ln() - (0.02f64 * 0.03 * 0.05).ln();
    assert!((fs.log_likelihood.unwrap() - want_ll).abs() < 1e-9);
    // With a perception covariance it is added to R.
    let mut pf = ParticleFilter::new(&p, ROBOT, DT, start, 3);
    let extra = [[0.0004 * 3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
    let z2 = Observation {
        cov: Some(extra),
        ..z
    };
    let fs = pf.step([10.0, 10.0], Some(&z2));
    let want_nis = 0.01f64.powi(2) / 0.0016 + 1.0 + 4.0;
    assert!((fs.nis.unwrap() - want_nis).abs() < 1e-9);
}

#[test]
fn n_eff_and_resampling() {
    let n = 2000;
    let mut sim = Sim::new(7);
    let mut pf = ParticleFilter::new(&params(n), ROBOT, DT, sim.truth, 7);
    let mut resampled = 0;
    let mut below = 0;
    for t in 0..200 {
        let enc = sim.step(command(t));
        let z = sim.camera();
        let fs = pf.step(enc, Some(&z));
        check_step(&fs, n);
        if fs.resampled {
            resampled += 1;
            // Resampling happens exactly when N̂_eff < N_T = 0.5 N.
            assert!(fs.n_eff < 0.5 * n as f64);
            let w = pf.weights();
            assert!(w.iter().all(|&w| (w - 1.0 / n as f64).abs() < 1e-15));
        } else {
            assert!(fs.n_eff >= 0.5 * n as f64);
        }
        if fs.n_eff < n as f64 * 0.999 {
            below += 1;
        }
    }
    assert!(resampled > 5, "resampled {resampled} times");
    assert!(below > 100);
}

#[test]
fn predict_only_without_measurement() {
    let n = 1500;
    let mut sim = Sim::new(11);
    let mut pf = ParticleFilter::new(&params(n), ROBOT, DT, sim.truth, 11);
    for t in 0..20 {
        let enc = sim.step(command(t));
        pf.step(enc, Some(&sim.camera()));
    }
    let w0 = pf.weights();
    let spread0 = pf.covariance()[0][0] + pf.covariance()[1][1];
    for t in 20..40 {
        let enc = sim.step(command(t));
        let fs = pf.step(enc, None);
        check_step(&fs, n);
        assert!(fs.innovation.is_none() && fs.nis.is_none() && fs.log_likelihood.is_none());
        assert!(!fs.resampled && !fs.recovered);
        assert_eq!(fs.estimate, fs.predicted);
        assert_eq!(fs.cov, fs.predicted_cov);
    }
    assert_eq!(pf.weights(), w0, "weights changed without a measurement");
    // The cloud grows while dead reckoning, yet stays on the robot.
    let spread1 = pf.covariance()[0][0] + pf.covariance()[1][1];
    assert!(spread1 > spread0, "{spread1} vs {spread0}");
    assert!(pf.estimate().distance(&sim.truth) < 0.1);
    // And it recovers accuracy once measurements return.
    let mut e = 0.0;
    for t in 40..60 {
        let enc = sim.step(command(t));
        let fs = pf.step(enc, Some(&sim.camera()));
        e = fs.estimate.distance(&sim.truth);
    }
    assert!(e < 0.03, "{e}");
}

#[test]
fn recovers_from_a_10m_jump_and_never_nans() {
    let n = 1000;
    let mut sim = Sim::new(5);
    let mut pf = ParticleFilter::new(&params(n), ROBOT, DT, sim.truth, 5);
    for t in 0..30 {
        let enc = sim.step(command(t));
        pf.step(enc, Some(&sim.camera()));
    }
    // Kidnap: the robot is suddenly 10 m away.
    sim.truth.x += 10.0;
    let enc = sim.step(command(30));
    let fs = pf.step(enc, Some(&sim.camera()));
    check_step(&fs, n);
    assert!(fs.recovered);
    assert_eq!(pf.recoveries(), 1);
    assert!(fs.nis.unwrap() > 1e5, "the jump shows in NIS: {:?}", fs.nis);
    assert!(
        fs.estimate.distance(&sim.truth) < 0.1,
        "{:?} vs {:?}",
        fs.estimate,
        sim.truth
    );
    assert!((fs.n_eff - n as f64).abs() < 1e-9);
    for t in 31..80 {
        let enc = sim.step(command(t));
        let fs = pf.step(enc, Some(&sim.camera()));
        check_step(&fs, n);
        assert!(!fs.recovered);
    }
    assert!(pf.estimate().distance(&sim.truth) < 0.03);

    // Garbage in: NaN/∞ wheel speeds and measurements never produce NaN.
    let bad = Observation::new(Pose::new(f64::NAN, 1.0, 0.0));
    let fs = pf.step([f64::NAN, f64::INFINITY], Some(&bad));
    check_step(&fs, n);
    assert!(fs.nis.is_none(), "a non-finite measurement counts as none");
    let inf = Observation::new(Pose::new(f64::INFINITY, 0.0, 0.0));
    let fs = pf.step([1.0, 1.0], Some(&inf));
    check_step(&fs, n);
    // Huge but finite measurement: recovery, still finite.
    let far = Observation::new(Pose::new(1e12, -1e12, 100.0));
    let fs = pf.step([1.0, 1.0], Some(&far));
    check_step(&fs, n);
    assert!(fs.recovered);
}

#[test]
fn a_distant_measurement_inside_the_gate_does_not_recover() {
    // 3 m off: beyond the point where linear weights would underflow, but inside
    // the 5 m recovery gate — the filter keeps its cloud (so a paper-style
    // 2 m error threshold can still fire).
    let mut sim = Sim::new(9);
    let mut pf = ParticleFilter::new(&params(1000), ROBOT, DT, sim.truth, 9);
    for t in 0..10 {
        let enc = sim.step(command(t));
        pf.step(enc, Some(&sim.camera()));
    }
    let enc = sim.step(command(10));
    let mut z = sim.camera();
    z.pose.y += 3.0;
    let fs = pf.step(enc, Some(&z));
    check_step(&fs, 1000);
    assert!(!fs.recovered);
    assert!(fs.estimate.distance(&z.pose) > 2.5);
    assert!(
        fs.n_eff < 2.0,
        "all weight on the nearest particles: {}",
        fs.n_eff
    );
    let mut pf2 = pf.clone();
    pf2.set_recovery_distance(1.0);
    let fs = pf2.step(enc, Some(&z));
    assert!(fs.recovered);
}

fn run(n: usize, seed: u64, steps: usize) -> (Vec<FilterStep>, Vec<Pose>) {
    let mut sim = Sim::new(seed);
    let mut pf = ParticleFilter::new(&params(n), ROBOT, DT, sim.truth, seed);
    let mut out = Vec::new();
    for t in 0..steps {
        let enc = sim.step(command(t));
        let z = sim.camera();
        // Drop every 5th frame.
        let zr = if t % 5 == 4 { None } else { Some(&z) };
        out.push(pf.step(enc, zr));
    }
    (out, pf.particles())
}

fn bits(fs: &FilterStep) -> Vec<u64> {
    let mut v = vec![
        fs.estimate.x.to_bits(),
        fs.estimate.y.to_bits(),
        fs.estimate.theta.to_bits(),
        fs.n_eff.to_bits(),
        fs.predicted.x.to_bits(),
        fs.predicted.theta.to_bits(),
        fs.resampled as u64,
    ];
    v.extend(fs.cov.iter().flatten().map(|x| x.to_bits()));
    v.extend(fs.nis.map(f64::to_bits));
    v.extend(fs.log_likelihood.map(f64::to_bits));
    v
}

#[test]
fn deterministic_for_a_seed() {
    let (a, pa) = run(3000, 21, 60);
    let (b, pb) = run(3000, 21, 60);
    assert_eq!(
        a.iter().map(bits).collect::<Vec<_>>(),
        b.iter().map(bits).collect::<Vec<_>>()
    );
    assert_eq!(pa, pb);
    let (c, _) = run(3000, 22, 60);
    assert_ne!(
        a.iter().map(bits).collect::<Vec<_>>(),
        c.iter().map(bits).collect::<Vec<_>>()
    );
}

#[test]
fn independent_of_thread_count() {
    // 5000 particles = 5 blocks; resampling and recovery included.
    let go = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let (steps, parts) = run(5000, 33, 80);
            assert!(steps.iter().any(|s| s.resampled));
            (steps.iter().map(bits).collect::<Vec<_>>(), parts)
        })
    };
    let one = go(1);
    assert_eq!(one, go(2));
    assert_eq!(one, go(3));
}

#[test]
fn wheel_innovation_points_at_the_lagging_wheel() {
    // The robot's right wheel does not grip: the body pivots about the left one.
    let n = 1000;
    let start = Pose::new(0.0, 0.0, 0.5);
    let mut pf = ParticleFilter::new(&params(n), ROBOT, DT, start, 2);
    let mut truth = start;
    let mut rng = stream(2, "noise");
    let mut fs = None;
    for t in 0..40 {
        let enc = [10.0, 10.0];
        let real = if t >= 30 { [10.0, 0.0] } else { enc };
        truth = ROBOT.propagate(truth, real, DT);
        let z = Observation::new(Pose::new(
            truth.x + rng.random_range(-0.005..0.005),
            truth.y + rng.random_range(-0.005..0.005),
            truth.theta,
        ));
        fs = Some(pf.step(enc, Some(&z)));
    }
    let wi = fs.unwrap().wheel_innovation.unwrap();
    println!("wheel innovation {wi:?}");
    assert!(wi[1] < -0.05 && wi[1] < 3.0 * wi[0], "{wi:?}");
}

#[test]
fn builds_from_the_default_scenario_and_reports_uniform_n_eff_after_resampling() {
    let ls = slipwatch::scenario::LoadedScenario::embedded_default();
    let sc = &ls.scenario;
    let mut pf = ParticleFilter::for_scenario(sc, sc.seed);
    assert_eq!(pf.len(), sc.filter.particles);
    let start = Pose::new(sc.task.start[0], sc.task.start[1], sc.task.start[2]);
    assert!(pf.estimate().distance(&start) < 0.01);
    let n = pf.len() as f64;
    let mut truth = start;
    let mut saw = false;
    for t in 0..100 {
        let u = command(t);
        truth = ROBOT.propagate(truth, u, sc.dt);
        let fs = pf.step(u, Some(&Observation::new(truth)));
        if fs.resampled {
            let next = pf.step(u, None);
            truth = ROBOT.propagate(truth, u, sc.dt);
            assert_eq!(next.n_eff, n, "uniform weights after resampling");
            saw = true;
        }
    }
    assert!(saw);
}

#[test]
fn degenerate_robot_or_parameters_do_not_nan() {
    let p = FilterParams {
        particles: 0,
        resample_threshold: f64::NAN,
        wheel_speed_noise: f64::INFINITY,
        camera_sigma: [0.0, -0.02, f64::NAN],
        prior_sigma: [f64::NAN, 0.0, -1.0],
        ..FilterParams::default()
    };
    let mut pf = ParticleFilter::new(
        &p,
        DiffDrive::new(0.05, 0.0),
        DT,
        Pose::new(0.0, 0.0, 0.0),
        1,
    );
    assert_eq!(pf.len(), 1);
    for _ in 0..5 {
        let fs = pf.step(
            [1.0, 2.0],
            Some(&Observation::new(Pose::new(0.01, 0.0, 0.0))),
        );
        check_step(&fs, 1);
    }
}

// ------------------------------------------------------------------ re-lock (issue 14.2)

/// A robot on Eq. 1 with a sub-millimetre camera (the scenario defaults'
/// accuracy), whose body moves only `grip` of what its encoders say during
/// `slip` steps (wheel slip), and exactly as they say otherwise.
struct Slipper {
    truth: Pose,
    rng: Stream,
}

const CAM_FINE: [f64; 3] = [0.0005, 0.0005, 0.002];

impl Slipper {
    fn step(&mut self, t: usize, grip: f64) -> ([f64; 2], Observation) {
        // Slip: the body moves `grip` of the way, and yaws as if the left wheel gripped less.
        self.step_body(t, |enc| {
            if grip < 1.0 {
                [enc[0] * grip * 0.8, enc[1] * grip]
            } else {
                enc
            }
        })
    }

    /// One step whose body moves as Eq. 1 with the wheel speeds `body(encoders)`.
    fn step_body(
        &mut self,
        t: usize,
        body: impl Fn([f64; 2]) -> [f64; 2],
    ) -> ([f64; 2], Observation) {
        let n = Normal::new(0.0, 0.02).unwrap();
        let cmd = command(t);
        let enc = [
            cmd[0] + n.sample(&mut self.rng),
            cmd[1] + n.sample(&mut self.rng),
        ];
        self.truth = ROBOT.propagate(self.truth, body(enc), DT);
        let c: [Normal<f64>; 3] = CAM_FINE.map(|s| Normal::new(0.0, s).unwrap());
        let z = Observation::new(Pose::new(
            self.truth.x + c[0].sample(&mut self.rng),
            self.truth.y + c[1].sample(&mut self.rng),
            wrap_angle(self.truth.theta + c[2].sample(&mut self.rng)),
        ));
        (enc, z)
    }
}

fn fine_params(n: usize) -> FilterParams {
    FilterParams {
        particles: n,
        wheel_speed_noise: 0.05,
        camera_sigma: CAM_FINE,
        ..FilterParams::default()
    }
}

#[test]
fn relock_constants_are_the_chi2_quantiles() {
    use slipwatch::detect::chi2::chi2_sf;
    use slipwatch::filter::{RELOCK_NIS, STEADY_INCREMENT, STEADY_WINDOW};
    assert!((chi2_sf(3.0, RELOCK_NIS) / 1e-9 - 1.0).abs() < 1e-4);
    assert!((chi2_sf(3.0, STEADY_WINDOW) / 1e-2 - 1.0).abs() < 1e-4);
    assert!((chi2_sf(3.0, STEADY_INCREMENT) / 1e-4 - 1.0).abs() < 1e-4);
}

/// Slip for 30 steps (the body moves half of what the encoders say): the
/// estimate falls far behind and the filter does *not* re-lock while the slip
/// lasts (so the growing error stays visible); within 5 steps after it ends the
/// estimate is back within 1 cm of the truth.
#[test]
fn relocks_within_5_steps_after_a_slip_and_not_during_it() {
    for seed in 0..6u64 {
        let mut sim = Slipper {
            truth: Pose::new(1.0, 1.0, 0.0),
            rng: stream(seed, "slipper"),
        };
        let mut pf = ParticleFilter::new(&fine_params(2000), ROBOT, DT, sim.truth, seed);
        let (slip_from, slip_to) = (60, 90);
        let mut worst_lag: f64 = 0.0;
        let mut back = None;
        for t in 0..150 {
            let grip = if (slip_from..slip_to).contains(&t) {
                0.5
            } else {
                1.0
            };
            let (enc, z) = sim.step(t, grip);
            let fs = pf.step(enc, Some(&z));
            check_step(&fs, 2000);
            if fs.relocked {
                // What the step reports is the disagreement before the re-seed.
                assert!(fs.nis.unwrap() > slipwatch::filter::RELOCK_NIS);
                assert!(fs.predicted.distance(&sim.truth) > 0.1);
            }
            let err = fs.estimate.distance(&sim.truth);
            if t < slip_from {
                assert!(err < 0.01, "seed {seed} step {t}: nominal error {err}");
            } else if t < slip_to {
                assert!(
                    !fs.relocked,
                    "seed {seed}: re-locked during the slip at {t}"
                );
                worst_lag = worst_lag.max(err);
                assert!(fs.nis.unwrap() > 1e3 || t < slip_from + 2, "{:?}", fs.nis);
            } else if back.is_none() && err < 0.01 {
                back = Some(t - slip_to + 1);
            }
            if t >= slip_to + 5 {
                assert!(
                    err < 0.01,
                    "seed {seed} step {t}: error {err} after the slip"
                );
            }
        }
        let back = back.expect("re-locked");
        println!(
            "seed {seed}: lag at slip end {worst_lag:.3} m, within 1 cm after {back} steps, {} re-locks",
            pf.relocks()
        );
        assert!(worst_lag > 0.3, "the slip was visible: {worst_lag}");
        assert!(back <= 5, "seed {seed}: {back} steps");
        assert!(pf.relocks() >= 1 && pf.relocks() <= 2, "{}", pf.relocks());
        assert_eq!(pf.recoveries(), 0);
    }
}

/// The same run without re-locking stays lost (the behaviour issue 14 reports).
#[test]
fn without_relock_the_cloud_stays_behind() {
    let mut sim = Slipper {
        truth: Pose::new(1.0, 1.0, 0.0),
        rng: stream(1, "slipper"),
    };
    let mut pf = ParticleFilter::new(&fine_params(2000), ROBOT, DT, sim.truth, 1);
    pf.set_relock(false);
    let mut err = 0.0;
    for t in 0..120 {
        let grip = if (60..90).contains(&t) { 0.5 } else { 1.0 };
        let (enc, z) = sim.step(t, grip);
        err = pf.step(enc, Some(&z)).estimate.distance(&sim.truth);
    }
    assert!(err > 0.1, "{err}");
    assert_eq!(pf.relocks(), 0);
}

/// No false re-locks over long nominal runs (5 × 3000 steps, dropped frames included).
#[test]
fn no_relock_in_nominal_runs() {
    for seed in 0..5u64 {
        let mut sim = Slipper {
            truth: Pose::new(1.0, 1.0, 0.0),
            rng: stream(seed, "nominal"),
        };
        let mut pf = ParticleFilter::new(&fine_params(1000), ROBOT, DT, sim.truth, seed);
        let mut max_err: f64 = 0.0;
        for t in 0..3000 {
            let (enc, z) = sim.step(t, 1.0);
            let fs = pf.step(enc, (t % 7 != 3).then_some(&z));
            assert!(
                !fs.relocked,
                "seed {seed}: false re-lock at step {t}: {fs:?}"
            );
            max_err = max_err.max(fs.estimate.distance(&sim.truth));
        }
        assert_eq!(pf.relocks(), 0);
        assert!(max_err < 0.01, "{max_err}");
    }
}

/// A slip that turns the body by ~1 rad (as μ = 0 under one wheel does in the default
/// scenario): afterwards the cloud is off in heading, so its position offset grows every
/// step although the robot moves as its encoders say, and the steady test never passes.
/// Undeclared, the filter keeps its cloud (the growing lag is what the paper's 2 m
/// detector waits for); once its detector has declared the fault (3 steps into the slip,
/// the CUSUM's latency) it tracks the camera and is within 1 cm within 5 steps of the end.
#[test]
fn relocks_after_a_slip_that_turned_the_body_once_declared() {
    for declared in [false, true] {
        for seed in 0..3u64 {
            let mut sim = Slipper {
                truth: Pose::new(1.0, 1.0, 0.0),
                rng: stream(seed, "spinner"),
            };
            let mut pf = ParticleFilter::new(&fine_params(1000), ROBOT, DT, sim.truth, seed);
            let (from, to) = (40, 60);
            let mut back = None;
            let mut heading_off: f64 = 0.0;
            let mut err = 0.0;
            for t in 0..100 {
                if declared && t == from + 3 {
                    pf.set_fault_declared(true);
                }
                let (enc, z) = if (from..to).contains(&t) {
                    // The left wheel spins on nothing; the right one grips: the body yaws left.
                    sim.step_body(t, |e| [0.0, 0.5 * e[1]])
                } else {
                    sim.step(t, 1.0)
                };
                let fs = pf.step(enc, Some(&z));
                check_step(&fs, 1000);
                err = fs.estimate.distance(&sim.truth);
                if (from..to).contains(&t) {
                    assert!(
                        declared || !fs.relocked,
                        "seed {seed}: re-locked during the slip at {t}"
                    );
                    heading_off =
                        heading_off.max(wrap_angle(fs.predicted.theta - sim.truth.theta).abs());
                } else if t >= to && back.is_none() && err < 0.01 {
                    back = Some(t - to + 1);
                }
                if declared && t >= to + 5 {
                    assert!(err < 0.01, "seed {seed} step {t}: error {err}");
                }
            }
            println!(
                "declared {declared} seed {seed}: heading off up to {heading_off:.2} rad, back after {back:?} steps, error at the end {err:.3} m"
            );
            if declared {
                assert!(back.is_some_and(|b| b <= 5), "seed {seed}: {back:?}");
            } else {
                assert!(heading_off > 0.3, "the slip turned the body: {heading_off}");
                assert!(err > 0.5, "undeclared: the lag stays visible, {err}");
            }
        }
    }
}

/// A robot pinned against a wall, wheels turning: the encoder-driven model is wrong for
/// as long as it lasts. Without a declared fault the filter does not re-seed while pinned
/// (the disagreement stays visible to any detector); once its detector has declared the
/// fault it tracks the camera — within 1 cm on every step after the first
/// `RELOCK_STEPS`, and after the pin — and every re-seed step still reports the
/// disagreement before it.
#[test]
fn tracks_the_camera_through_a_pin_after_a_declared_fault() {
    use slipwatch::filter::{RELOCK_NIS, RELOCK_STEPS};
    for declared in [false, true] {
        let mut sim = Slipper {
            truth: Pose::new(1.0, 1.0, 0.0),
            rng: stream(7, "pinned"),
        };
        let mut pf = ParticleFilter::new(&fine_params(1000), ROBOT, DT, sim.truth, 7);
        let (from, to) = (30, 70);
        let mut worst_late: f64 = 0.0;
        let mut reseeds = 0;
        for t in 0..100 {
            if t == from && declared {
                pf.set_fault_declared(true);
            }
            let (enc, z) = if (from..to).contains(&t) {
                sim.step_body(t, |_| [0.0, 0.0])
            } else {
                sim.step(t, 1.0)
            };
            let fs = pf.step(enc, Some(&z));
            check_step(&fs, 1000);
            let err = fs.estimate.distance(&sim.truth);
            if fs.relocked {
                reseeds += 1;
                assert!(fs.nis.unwrap() > RELOCK_NIS, "{:?}", fs.nis);
            }
            if (from..to).contains(&t) {
                assert!(
                    declared || !fs.relocked,
                    "re-seeded before a declared fault at {t}"
                );
                if t >= from + RELOCK_STEPS as usize {
                    worst_late = worst_late.max(err);
                }
            }
            if declared && t >= to + 5 {
                assert!(err < 0.01, "step {t}: error {err}");
            }
        }
        println!(
            "declared {declared}: worst error while pinned {worst_late:.4} m, {reseeds} re-seeds"
        );
        if declared {
            assert!(worst_late < 0.01, "{worst_late}");
            assert!(reseeds >= (to - from) - RELOCK_STEPS as usize, "{reseeds}");
        } else {
            assert!(worst_late > 1.0, "the pin went unnoticed: {worst_late}");
        }
    }
}

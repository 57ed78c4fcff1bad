//! Closed-loop tracking WITHOUT physics: the controller drives an ideal
//! unicycle (Eq. 1 via `DiffDrive::propagate`) on the default scenario's
//! planned trajectory, seeing only a noisy pose estimate (as from the
//! particle filter), with noisy wheel speeds. Reports cross-track error and
//! time to goal.

use crate::common::root;
use rand::RngExt;
use rand_distr::{Distribution, Normal};
use slipwatch::control::Controller;
use slipwatch::model::{DiffDrive, Pose, wrap_angle};
use slipwatch::plan::{self, Trajectory};
use slipwatch::rng::stream;
use slipwatch::scenario::{LoadedScenario, Scenario};
use slipwatch::world::World;

fn cross_track(path: &[[f64; 2]], x: f64, y: f64) -> f64 {
    path.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            let t = if l2 > 0.0 {
                (((x - a[0]) * dx + (y - a[1]) * dy) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x - a[0] - t * dx).hypot(y - a[1] - t * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

struct Run {
    reached_at: Option<f64>,
    mean_ct: f64,
    max_ct: f64,
    final_dist: f64,
    max_cmd: f64,
}

/// `slip(t)`: fraction of the commanded wheel speed actually achieved.
fn closed_loop(
    s: &Scenario,
    world: &World,
    est_sigma: f64,
    wheel_sigma: f64,
    lag: f64,
    slip: impl Fn(f64) -> f64,
) -> Run {
    let p = plan::plan(s, world).expect("default scenario plans");
    let traj = Trajectory::new(&p.path, s);
    let t_ref = traj.duration();
    let mut ctrl = Controller::new(s, traj);
    let dd = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
    let mut rng = stream(s.seed, "control-test");
    let n_est = Normal::new(0.0, est_sigma.max(1e-12)).unwrap();
    let n_wheel = Normal::new(0.0, wheel_sigma.max(1e-12)).unwrap();
    let mut pose = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
    let mut wheels = [0.0f64; 2];
    let (mut sum, mut n, mut max_ct, mut max_cmd) = (0.0, 0usize, 0.0f64, 0.0f64);
    let dt = s.dt;
    let sub = 10;
    let mut t = 0.0;
    let mut reached_at = None;
    while t < t_ref + 30.0 {
        let est = Pose::new(
            pose.x + n_est.sample(&mut rng),
            pose.y + n_est.sample(&mut rng),
            wrap_angle(pose.theta + 0.5 * n_est.sample(&mut rng)),
        );
        let cmd = ctrl.update(t, est);
        max_cmd = max_cmd.max(cmd[0].abs()).max(cmd[1].abs());
        if ctrl.goal_reached() {
            assert_eq!(cmd, [0.0, 0.0]);
            reached_at = Some(t);
            break;
        }
        // Wheel loop as a first-order lag (time constant `lag`), `sub` substeps.
        let h = dt / sub as f64;
        for _ in 0..sub {
            let k = if lag > 0.0 { (h / lag).min(1.0) } else { 1.0 };
            for i in 0..2 {
                wheels[i] += k * (cmd[i] - wheels[i]);
            }
            let f = slip(t);
            let w = [
                wheels[0] * f + n_wheel.sample(&mut rng),
                wheels[1] * f + n_wheel.sample(&mut rng),
            ];
            pose = dd.propagate(pose, w, h);
        }
        t += dt;
        let ct = cross_track(&p.path, pose.x, pose.y);
        sum += ct;
        n += 1;
        max_ct = max_ct.max(ct);
        // Stays collision-free with the real footprint.
        assert!(
            world.clearance(pose.x, pose.y, 1.0) >= s.robot.radius,
            "collision at t={t:.1}: {pose:?}"
        );
    }
    let g = s.task.goal;
    Run {
        reached_at,
        mean_ct: sum / n.max(1) as f64,
        max_ct,
        final_dist: (pose.x - g[0]).hypot(pose.y - g[1]),
        max_cmd,
    }
}

fn default_scenario() -> (Scenario, World) {
    scenario("maps/default.toml")
}

fn scenario(rel: &str) -> (Scenario, World) {
    let ls = LoadedScenario::from_path(&root().join(rel)).unwrap();
    let w = World::build(&ls).unwrap();
    (ls.scenario, w)
}

#[test]
fn tracks_default_trajectory_to_goal_with_noisy_estimate() {
    let (s, w) = default_scenario();
    let p = plan::plan(&s, &w).unwrap();
    let t_ref = Trajectory::new(&p.path, &s).duration();
    for (est, wheel, lag) in [(0.0, 0.0, 0.0), (0.01, 0.2, 0.0), (0.03, 0.3, 0.05)] {
        let r = closed_loop(&s, &w, est, wheel, lag, |_| 1.0);
        println!(
            "estimate σ={est} m, wheel σ={wheel} rad/s, lag {lag} s: goal at {:?} s (reference {t_ref:.1} s), \
             cross-track mean {:.4} m max {:.4} m, final distance {:.3} m, max |cmd| {:.2} rad/s",
            r.reached_at, r.mean_ct, r.max_ct, r.final_dist, r.max_cmd
        );
        let at = r.reached_at.expect("goal reached");
        assert!(at <= t_ref + 5.0, "took {at} s");
        // The controller stops by its estimate, which is off by ~est (σ per axis).
        assert!(r.final_dist <= s.task.goal_tolerance + 2.0 * est);
        assert!(r.max_ct < 0.1, "max cross-track {}", r.max_ct);
        assert!(r.mean_ct < 0.03, "mean cross-track {}", r.mean_ct);
        assert!(r.max_cmd <= s.robot.max_wheel_speed + 1e-12);
    }
}

#[test]
fn slipping_wheels_do_not_make_the_reference_run_away() {
    // Wheels achieve only 20 % of the command for 4 s: the controller's
    // reference clock waits; the robot still arrives.
    let (s, w) = default_scenario();
    let r = closed_loop(&s, &w, 0.02, 0.2, 0.0, |t| {
        if (10.0..14.0).contains(&t) { 0.2 } else { 1.0 }
    });
    println!(
        "slip: goal at {:?} s, cross-track mean {:.4} max {:.4} m",
        r.reached_at, r.mean_ct, r.max_ct
    );
    assert!(r.reached_at.is_some());
    assert!(r.max_ct < 0.15, "max cross-track {}", r.max_ct);
}

#[test]
fn stops_at_goal_and_stays_stopped() {
    let (s, w) = default_scenario();
    let p = plan::plan(&s, &w).unwrap();
    let traj = Trajectory::new(&p.path, &s);
    let mut c = Controller::new(&s, traj);
    let g = s.task.goal;
    // Far from goal at t=0: moves (or turns).
    let _ = c.update(0.0, Pose::new(1.0, 1.0, 0.0));
    assert!(!c.goal_reached());
    // Jump to the end with the estimate at the goal.
    let mut t = 0.0;
    while t < c.trajectory().duration() + 1.0 {
        t += 0.1;
        let r = c.trajectory().reference(t);
        let _ = c.update(t, r.pose);
    }
    assert_eq!(
        c.update(t + 0.1, Pose::new(g[0] + 0.05, g[1], 1.0)),
        [0.0, 0.0]
    );
    assert!(c.goal_reached());
    let mut rng = stream(1, "x");
    let far = Pose::new(rng.random_range(0.0..5.0), 1.0, 0.0);
    assert_eq!(c.update(t + 0.2, far), [0.0, 0.0]);
}

#[test]
fn tracks_office_trajectory_to_goal() {
    let (s, w) = scenario("maps/office.toml");
    let r = closed_loop(&s, &w, 0.02, 0.2, 0.05, |_| 1.0);
    println!(
        "office: goal at {:?} s, cross-track mean {:.4} max {:.4} m",
        r.reached_at, r.mean_ct, r.max_ct
    );
    assert!(r.reached_at.is_some_and(|t| t < s.duration));
    assert!(r.max_ct < 0.1, "max cross-track {}", r.max_ct);
}

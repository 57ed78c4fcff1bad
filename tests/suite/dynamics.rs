//! Tests of the Lagrangian model (paper Eq. 2–8, `model::dynamics`).

use slipwatch::model::dynamics::{DynParams, DynState, Dynamics};
use slipwatch::model::{DiffDrive, Pose};
use slipwatch::scenario::RobotParams;

fn model(d: f64) -> Dynamics {
    let r = RobotParams {
        com_offset: d,
        ..Default::default()
    };
    Dynamics::new(DynParams::from_robot(&r))
}

/// Eq. 1 velocities lie in the null space of Λ(q) (Eq. 2) for any heading and wheel speeds.
#[test]
fn kinematic_velocities_satisfy_the_constraints() {
    let dyn_ = model(0.05);
    let dd = DiffDrive::new(dyn_.p.wheel_radius, dyn_.p.half_axle);
    for k in 0..50 {
        let theta = -3.0 + 0.12 * k as f64;
        let w = [3.0 * (k as f64).sin(), 7.0 - 0.2 * k as f64];
        let s = dyn_.with_wheel_speeds(Pose::new(1.0, -2.0, theta), w);
        let res = dyn_.constraint_residual(&s);
        assert!(res.norm() < 1e-12, "residual {res} at θ={theta}");
        let v = dd.body_velocity(theta, w);
        assert_eq!([s.qd[0], s.qd[1], s.qd[2]], v);
    }
}

/// Equal torques τ from rest: straight line, a = (2τ/R)/(m + 2 I_w/R²), whatever d is.
/// With the default robot and τ = 0.1 N m: a = 4 / 9.6 = 0.41667 m/s².
#[test]
fn equal_torques_accelerate_straight_as_derived() {
    for d in [0.0, 0.08] {
        let dyn_ = model(d);
        let tau = 0.1;
        let a = dyn_.p.straight_acceleration(tau);
        assert!((a - 4.0 / 9.6).abs() < 1e-12);
        let mut s = DynState::at_rest(Pose::new(0.0, 0.0, 0.7));
        let h = 0.002;
        let n = 2500; // 5 s
        for _ in 0..n {
            s = dyn_.step_rk4(&s, [tau, tau], h).0;
        }
        let t = n as f64 * h;
        let dist = s.q[0].hypot(s.q[1]);
        assert!((dist - 0.5 * a * t * t).abs() < 1e-9, "d={d}: {dist}");
        assert!((s.q[2] - 0.7).abs() < 1e-12, "heading changed: {}", s.q[2]);
        let speed = s.qd[0].hypot(s.qd[1]);
        assert!((speed - a * t).abs() < 1e-9);
        // Wheels roll: R φ̇ = v.
        assert!((s.qd[3] * dyn_.p.wheel_radius - speed).abs() < 1e-9);
    }
}

/// Kinetic energy ½ q̇ᵀ M q̇ equals the work of the torques along any torque profile
/// (constraint forces do no work), here with the centre of mass off the axle (d = 0.08,
/// so V ≠ 0 matters) on an arc and a turn in place. RK4 at h = 2 ms: relative error < 1e-8.
#[test]
fn kinetic_energy_matches_work_done() {
    let dyn_ = model(0.08);
    for tau in [[0.05, 0.12], [-0.08, 0.08], [0.1, -0.02]] {
        let mut s = DynState::at_rest(Pose::new(0.0, 0.0, 0.0));
        let mut work = 0.0;
        for k in 0..3000 {
            // A torque profile that changes over time.
            let g = 1.0 + 0.5 * (k as f64 * 0.004).sin();
            let t = [tau[0] * g, tau[1] * g];
            let (n, w) = dyn_.step_rk4(&s, t, 0.002);
            s = n;
            work += w;
        }
        let ke = dyn_.kinetic_energy(&s);
        assert!(ke > 0.01);
        assert!(
            ((ke - work) / work).abs() < 1e-8,
            "τ={tau:?}: KE {ke} vs work {work}"
        );
        assert!(dyn_.constraint_residual(&s).norm() < 1e-10);
    }
}

/// With d = 0 the derived V (Eq. 7 corrected) vanishes; with d ≠ 0 it is the centripetal
/// term of the centre of mass, V q̇ = −m d θ̇² (cos θ, sin θ, 0, 0, 0).
#[test]
fn coriolis_term_is_the_centre_of_mass_centripetal_force() {
    let s = Dynamics::new(DynParams::from_robot(&RobotParams::default()))
        .with_wheel_speeds(Pose::new(0.0, 0.0, 0.4), [2.0, 5.0]);
    assert_eq!(
        model(0.0).coriolis(&s.q, &s.qd) * s.qd,
        slipwatch::model::dynamics::Vec5::zeros()
    );
    let m = model(0.1);
    let vq = m.coriolis(&s.q, &s.qd) * s.qd;
    let w = s.qd[2];
    assert!((vq[0] + 8.0 * 0.1 * w * w * 0.4f64.cos()).abs() < 1e-12);
    assert!((vq[1] + 8.0 * 0.1 * w * w * 0.4f64.sin()).abs() < 1e-12);
    // λ keeps Λ q̈ + Λ̇ q̇ = 0.
    let qdd = m.acceleration(&s, [0.3, -0.1]);
    let r = m.constraints(&s.q) * qdd + m.constraints_dot(&s.q, &s.qd) * s.qd;
    assert!(r.norm() < 1e-10, "{r}");
    let lam = m.multipliers(&s, [0.3, -0.1]);
    assert!(lam.iter().all(|v| v.is_finite()));
}

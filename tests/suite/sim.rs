//! Tests of the rapier2d simulation (`sim`): validation against the analytic models,
//! slip, fault signatures, collisions and determinism.

use crate::common::{nav2_maps, root};
use slipwatch::model::dynamics::{DynParams, DynState, Dynamics};
use slipwatch::model::{DiffDrive, Pose, wrap_angle};
use slipwatch::scenario::{FaultKind, LoadedScenario, Source};
use slipwatch::sim::{ResolvedFault, Sim, SimParams, SimStep, resolve_faults};
use slipwatch::world::World;
use std::path::PathBuf;

/// A 40 m × 40 m empty map (0.1 m cells) in a temp dir, plus `extra` TOML appended.
fn free_scenario(extra: &str) -> (tempfile::TempDir, LoadedScenario, World) {
    let dir = tempfile::tempdir().unwrap();
    let mut pgm = b"P5\n400 400\n255\n".to_vec();
    pgm.extend(std::iter::repeat_n(254u8, 400 * 400));
    std::fs::write(dir.path().join("free.pgm"), pgm).unwrap();
    let text =
        format!("name = \"t\"\nseed = 7\n{extra}\n[map]\nimage = \"free.pgm\"\nresolution = 0.1\n");
    let ls = LoadedScenario::from_text(
        dir.path().join("t.toml"),
        Source::Dir(dir.path().to_path_buf()),
        text,
    )
    .unwrap();
    let w = World::build(&ls).unwrap();
    (dir, ls, w)
}

/// The default 20 × 12 m warehouse of maps/ with `extra` TOML.
fn warehouse(extra: &str) -> (LoadedScenario, World) {
    let maps = root().join("maps");
    let text = format!("name = \"w\"\nseed = 3\n{extra}\n[map]\nyaml = \"shelves.yaml\"\n");
    let ls = LoadedScenario::from_text(PathBuf::from("w.toml"), Source::Dir(maps), text).unwrap();
    let w = World::build(&ls).unwrap();
    (ls, w)
}

fn no_rr() -> SimParams {
    SimParams {
        rolling_resistance: 0.0,
        caster_resistance: 0.0,
        ..SimParams::default()
    }
}

// ---------------------------------------------------------------- validation (issue 3.5)

/// One torque profile: `[left, right]` N m as a function of time.
fn profile(kind: &str, t: f64) -> [f64; 2] {
    match kind {
        // accelerate 3 s then coast
        "straight" => {
            if t < 3.0 {
                [0.04, 0.04]
            } else {
                [0.0, 0.0]
            }
        }
        // accelerate, spin up a yaw rate, then coast along the arc
        "arc" => {
            if t < 3.0 {
                [0.04, 0.04]
            } else if t < 4.0 {
                [-0.01, 0.01]
            } else {
                [0.0, 0.0]
            }
        }
        // turn in place: spin up 2 s, coast
        _ => {
            if t < 2.0 {
                [-0.02, 0.02]
            } else {
                [0.0, 0.0]
            }
        }
    }
}

/// With high friction (μ = 1), no faults and no rolling resistance, the rapier trajectory
/// under a fixed torque profile (straight, arc, turn in place, 10 s each) matches the
/// Lagrangian model (RK4, same 2 ms step), for the centre of mass on the axle (d = 0) and
/// 5 cm ahead of it (d = 0.05), and the wheel speeds match Eq. 1 at every step.
///
/// Tolerances and why: the tyre is a stiff smooth friction law (slope μN/s₀ ≈ 3900 N/(m/s)
/// per wheel) rather than an ideal rolling constraint, so the wheels creep by F/k — under
/// 0.5 mm/s for these forces (≤ 1.1 N per wheel); rapier's symplectic Euler leads the RK4
/// solution by about h·v/2 in position and h·ω/2 in heading; rapier's velocities are f32
/// (the pose itself is kept in f64, see `sim::Sim`). Measured worst cases (printed): position
/// 3.2 mm and heading 4.2e-3 rad (d = 0.05, turn in place, 5.4 rad turned while drifting
/// 0.82 m), elsewhere ≤ 1.3 mm and ≤ 1.5e-3 rad; Eq. 1 twist vs body twist ≤ 0.25 mm/s and
/// ≤ 1e-3 rad/s. Asserted, ≈ 3× above: position ≤ 1 cm, heading ≤ 0.01 rad, ≤ 1 mm/s and
/// ≤ 3e-3 rad/s. Kinetic energy (chassis + wheels) matches the model's within 0.5 % and
/// never exceeds it: the tyre creep dissipates F·s (measured ≤ 0.24 %).
#[test]
fn rapier_matches_lagrangian_model_and_eq1() {
    for (d, kind) in [0.0, 0.05]
        .into_iter()
        .flat_map(|d| ["straight", "arc", "turn"].map(|k| (d, k)))
    {
        let (_d, mut ls, w) = free_scenario(&format!(
            "[robot]\ncom_offset = {d}\nencoder_noise = 0.0\n[floor]\nfriction = 1.0\n[task]\nstart = [10.0, 20.0, 0.3]\ngoal = [30.0, 20.0]",
        ));
        ls.scenario.duration = 10.0;
        let s = &ls.scenario;
        let mut sim = Sim::with_params(s, &w, &[], no_rr());
        let dynm = Dynamics::new(DynParams::from_robot(&s.robot));
        let dd = DiffDrive::new(s.robot.wheel_radius, s.robot.half_axle);
        let mut st = DynState::at_rest(Pose::new(10.0, 20.0, 0.3));
        let h = 1.0 / s.physics_hz as f64;
        let n = sim.substeps_per_step();
        let (mut max_pos, mut max_th, mut max_v, mut max_w) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for k in 0..100 {
            let t0 = k as f64 * s.dt;
            let tau = profile(kind, t0);
            let out = sim.step_torques(tau);
            for _ in 0..n {
                st = dynm.step_rk4(&st, tau, h).0;
            }
            let p = out.truth.pose;
            max_pos = max_pos.max((p.x - st.q[0]).hypot(p.y - st.q[1]));
            max_th = max_th.max(wrap_angle(sim.heading_unwrapped() - st.q[2]).abs());
            let (v_kin, w_kin) = dd.twist(out.truth.wheel_speeds);
            let th = sim.heading_unwrapped();
            let v_body = out.truth.velocity[0] * th.cos() + out.truth.velocity[1] * th.sin();
            max_v = max_v.max((v_body - v_kin).abs());
            max_w = max_w.max((out.truth.velocity[2] - w_kin).abs());
        }
        let travelled = (st.q[0] - 10.0).hypot(st.q[1] - 20.0);
        let (ke_sim, ke_model) = (sim.kinetic_energy(), dynm.kinetic_energy(&st));
        println!("d={d} {kind}: kinetic energy sim {ke_sim:.5} J, model {ke_model:.5} J");
        // Energy: the tyre creep dissipates F·s — in the coasting arc ≈ 2 × 0.7 N × 0.2 mm/s
        // ≈ 0.3 mW, 2 mJ over 6 s, 0.17 % of the kinetic energy (measured ≤ 0.24 %).
        assert!(
            ((ke_sim - ke_model) / ke_model).abs() < 5e-3 && ke_sim <= ke_model * (1.0 + 1e-4),
            "{kind}: KE"
        );
        println!(
            "d={d} {kind}: travelled {travelled:.3} m, turned {:.3} rad; max |Δpos| {max_pos:.2e} m, \
             |Δθ| {max_th:.2e} rad, |v−v_Eq1| {max_v:.2e} m/s, |ω−ω_Eq1| {max_w:.2e} rad/s",
            st.q[2] - 0.3
        );
        assert!(max_pos < 0.01, "{kind}: position error {max_pos}");
        assert!(max_th < 0.01, "{kind}: heading error {max_th}");
        assert!(max_v < 1e-3, "{kind}: v vs Eq. 1 {max_v}");
        assert!(max_w < 3e-3, "{kind}: ω vs Eq. 1 {max_w}");
    }
}

/// The wheel-speed PI loop tracks commands on a dry floor: within 2 % of a 10 rad/s step
/// after 0.5 s, and the body then moves as Eq. 1 says (1 cm/s).
#[test]
fn speed_loop_tracks_commands() {
    let (_d, ls, w) = free_scenario("[task]\nstart = [10.0, 20.0, 0.0]\ngoal = [30.0, 20.0]");
    let mut sim = Sim::new(&ls.scenario, &w, &[]);
    let mut last = None;
    for _ in 0..10 {
        last = Some(sim.step([10.0, 10.0]));
    }
    let out = last.unwrap();
    for i in 0..2 {
        assert!((out.truth.wheel_speeds[i] - 10.0).abs() < 0.2, "{out:?}");
        assert!((out.sensed.encoders[i] - 10.0).abs() < 0.3, "{out:?}");
    }
    let v = out.truth.velocity[0].hypot(out.truth.velocity[1]);
    assert!((v - 0.5).abs() < 0.01, "{v}");
}

// ---------------------------------------------------------------- slip (issue 3.6)

/// Drive onto a μ = 0.02 zone at 0.3 m/s, then ask for more speed and for a turn.
/// (a) encoders stay near the command, (b) the body speed departs from R·φ̇, (c) in the
/// turn the body slides sideways; on the dry floor none of this happens.
#[test]
fn slip_zone_is_real() {
    let zone = "[[floor.zone]]\nshape = \"rect\"\nmin = [12.0, 0.0]\nmax = [40.0, 40.0]\nfriction = 0.02\n";
    let run = |iced: bool| {
        let (_d, ls, w) = free_scenario(&format!(
            "[task]\nstart = [10.0, 20.0, 0.0]\ngoal = [30.0, 20.0]\n{}",
            if iced { zone } else { "" }
        ));
        let mut sim = Sim::new(&ls.scenario, &w, &[]);
        let r = 0.05;
        let mut on_ice_step = None;
        for k in 0..80 {
            let o = sim.step([6.0, 6.0]); // 0.3 m/s; reaches x = 12 at ~7 s
            if o.truth.on_slippery_floor && on_ice_step.is_none() {
                on_ice_step = Some(k);
            }
        }
        // (a), (b): speed up to 12 rad/s (0.6 m/s) for 1 s.
        let (mut enc_err, mut slip) = (0.0f64, 0.0f64);
        for _ in 0..10 {
            let o = sim.step([12.0, 12.0]);
            let v = o.truth.velocity[0].hypot(o.truth.velocity[1]);
            slip = slip.max(r * 0.5 * (o.truth.wheel_speeds[0] + o.truth.wheel_speeds[1]) - v);
            enc_err = enc_err.max((o.sensed.encoders[0] - o.truth.wheel_speeds[0]).abs());
        }
        let last = sim.step([12.0, 12.0]);
        // (c): turn [4, 12] rad/s for 2 s: Eq. 1 says ω = 0.05/0.3·8 = 1.33 rad/s.
        let mut lat = 0.0f64;
        let mut yaw_err = 0.0f64;
        for _ in 0..20 {
            let o = sim.step([4.0, 12.0]);
            let th = o.truth.pose.theta;
            let v_lat = -o.truth.velocity[0] * th.sin() + o.truth.velocity[1] * th.cos();
            lat = lat.max(v_lat.abs());
            yaw_err = yaw_err.max((o.truth.velocity[2] - 4.0 / 3.0).abs());
        }
        (on_ice_step, enc_err, slip, last, lat, yaw_err)
    };
    let (ice_step, enc_err, slip, last, lat, yaw_err) = run(true);
    println!(
        "ice: on slippery floor from step {ice_step:?}; encoder vs wheel {enc_err:.3} rad/s; \
         R·φ̇ − v up to {slip:.3} m/s; encoders {:?}; lateral slide up to {lat:.3} m/s; \
         yaw-rate error {yaw_err:.3} rad/s",
        last.sensed.encoders
    );
    assert!(ice_step.is_some_and(|k| (60..75).contains(&k)));
    // (a) the wheels spin at the command and the encoders say so.
    assert!(last.sensed.encoders.iter().all(|e| (e - 12.0).abs() < 0.5));
    assert!(enc_err < 0.5);
    // (b) the body lags far behind: μ g = 0.196 m/s² caps its acceleration.
    assert!(slip > 0.15, "{slip}");
    // (c) sideways slide.
    assert!(lat > 0.05, "{lat}");
    let (_, _, dry_slip, _, dry_lat, dry_yaw) = run(false);
    println!("dry: R·φ̇ − v up to {dry_slip:.4}, lateral {dry_lat:.4}, yaw err {dry_yaw:.3}");
    assert!(dry_slip < 0.01 && dry_lat < 0.01);
}

fn fault_run(fault_toml: &str, cmd: [f64; 2], steps: usize) -> (Vec<SimStep>, Vec<SimStep>) {
    let base =
        "[robot]\nencoder_noise = 0.0\n[task]\nstart = [20.0, 20.0, 0.0]\ngoal = [30.0, 20.0]\n";
    let go = |extra: &str| {
        let (_d, ls, w) = free_scenario(&format!("{base}{extra}"));
        let f = resolve_faults(&ls.scenario);
        let mut sim = Sim::new(&ls.scenario, &w, &f);
        (0..steps).map(|_| sim.step(cmd)).collect::<Vec<_>>()
    };
    (go(""), go(fault_toml))
}

/// Slip fault (μ = 0.02 under both wheels from 0 s to 3 s) while accelerating from rest:
/// wheels reach the command, the body does not (its acceleration is capped at μg).
#[test]
fn slip_fault_signature() {
    let (nom, f) = fault_run(
        "[[fault]]\nkind = \"slip\"\nstart = 0.0\nduration = 3.0\n",
        [10.0, 10.0],
        40,
    );
    let (a, b) = (&nom[9], &f[9]);
    let v = |o: &SimStep| o.truth.velocity[0].hypot(o.truth.velocity[1]);
    println!(
        "slip fault at 1 s: body {:.3} vs nominal {:.3} m/s; encoders {:?}",
        v(b),
        v(a),
        b.sensed.encoders
    );
    assert!(b.truth.fault_active && !a.truth.fault_active);
    assert!((b.sensed.encoders[0] - 10.0).abs() < 0.5);
    assert!(v(b) < 0.25 && v(a) > 0.45);
    assert!(!f[35].truth.fault_active && nom.iter().all(|o| !o.truth.fault_active));
    // After the window the tyres grip again and the body catches up with the wheels.
    assert!((v(&f[39]) - 0.5).abs() < 0.02, "{}", v(&f[39]));
}

/// Actuator fault: the left motor delivers no torque (gain 0) from 2 s to 4 s while
/// cruising: the left wheel slows, the encoder shows it, and the robot turns left (CCW).
#[test]
fn actuator_fault_signature() {
    let (nom, f) = fault_run(
        "[[fault]]\nkind = \"actuator\"\nwheel = \"left\"\nstart = 2.0\nduration = 2.0\ntorque_gain = 0.0\n",
        [8.0, 8.0],
        40,
    );
    let (a, b) = (&nom[34], &f[34]);
    println!(
        "actuator: enc {:?} vs {:?}; θ {:.3} vs {:.3}",
        b.sensed.encoders, a.sensed.encoders, b.truth.pose.theta, a.truth.pose.theta
    );
    assert!(b.sensed.encoders[0] < 6.0 && (b.sensed.encoders[1] - 8.0).abs() < 0.5);
    assert!(b.truth.pose.theta > 0.3 && a.truth.pose.theta.abs() < 0.01);
    assert!(f[30].truth.torques[0] == 0.0);
}

/// Encoder faults: gain 0.5 on the right from 1 s: the loop drives the sensed speed to the
/// command, so the right wheel really turns twice as fast while its encoder reads nominal —
/// the robot curves left (CCW). A stuck left encoder freezes its reading while the loop
/// winds the wheel up to its speed limit. A +1 rad/s bias slows the true wheel by 1 rad/s.
#[test]
fn encoder_fault_signatures() {
    let (nom, f) = fault_run(
        "[[fault]]\nkind = \"encoder\"\nwheel = \"right\"\nstart = 1.0\nduration = 5.0\nspeed_gain = 0.5\n",
        [5.0, 5.0],
        30,
    );
    let b = &f[29];
    println!(
        "encoder gain: enc {:?} true {:?} θ {:.3}",
        b.sensed.encoders, b.truth.wheel_speeds, b.truth.pose.theta
    );
    assert!((b.sensed.encoders[1] - 5.0).abs() < 0.3, "reads nominal");
    assert!(
        (b.truth.wheel_speeds[1] - 10.0).abs() < 0.5,
        "really spins at 2×"
    );
    assert!(b.truth.pose.theta > 0.5 && nom[29].truth.pose.theta.abs() < 0.01);

    let (_, f) = fault_run(
        "[[fault]]\nkind = \"encoder\"\nwheel = \"left\"\nstart = 0.05\nduration = 5.0\nstuck = true\n",
        [6.0, 6.0],
        30,
    );
    // Stuck from the very first step: frozen at 0, the loop winds up to the speed limit.
    assert!(f[20].sensed.encoders[0] == f[5].sensed.encoders[0]);
    println!(
        "stuck: enc {:?} true {:?}",
        f[20].sensed.encoders, f[20].truth.wheel_speeds
    );
    assert!(f[20].truth.wheel_speeds[0] > 11.0);

    let (nom, f) = fault_run(
        "[[fault]]\nkind = \"encoder\"\nwheel = \"both\"\nstart = 1.0\nduration = 5.0\nspeed_bias = 1.0\n",
        [5.0, 5.0],
        30,
    );
    // Bias +1: the loop settles the true speed 1 rad/s below the command.
    assert!(
        (f[29].truth.wheel_speeds[0] - 4.0).abs() < 0.2
            && (f[29].sensed.encoders[0] - 5.0).abs() < 0.3
    );
    assert!((nom[29].truth.wheel_speeds[0] - 5.0).abs() < 0.2);
}

/// Encoder readings are tick-quantised average speeds: multiples of 2π/(ticks·dt).
#[test]
fn encoder_quantisation() {
    let (_d, ls, w) = free_scenario(
        "[robot]\nencoder_noise = 0.0\nencoder_ticks = 64\n[task]\nstart = [20.0, 20.0, 0.0]\ngoal = [30.0, 20.0]",
    );
    let mut sim = Sim::new(&ls.scenario, &w, &[]);
    let q = std::f64::consts::TAU / 64.0 / 0.1;
    for _ in 0..20 {
        let o = sim.step([3.0, 7.0]);
        for e in o.sensed.encoders {
            assert!(((e / q) - (e / q).round()).abs() < 1e-6, "{e}");
        }
    }
}

// ---------------------------------------------------------------- collisions (issue 3.7)

/// Drive at full speed into a shelf of the default warehouse (its face at x = 3.0):
/// the robot stops at the wall, never passes it, and the contact is counted once.
#[test]
fn robot_stops_at_walls() {
    let (ls, w) = warehouse("[task]\nstart = [1.5, 5.0, 0.0]\ngoal = [18.0, 10.0]");
    let mut sim = Sim::new(&ls.scenario, &w, &[]);
    let mut max_x = 0.0f64;
    let mut last = None;
    for _ in 0..60 {
        let o = sim.step([12.0, 12.0]);
        max_x = max_x.max(o.truth.pose.x);
        last = Some(o);
    }
    let o = last.unwrap();
    println!(
        "wall: max x {max_x:.4} (face 3.0 − r 0.22 = 2.78), contacts {}",
        o.truth.contacts
    );
    assert!(max_x < 2.78 + 0.01, "{max_x}");
    assert!(max_x > 2.76);
    assert!(o.truth.in_contact);
    assert_eq!(o.truth.contacts, 1);
    assert!(o.truth.velocity[0].abs() < 0.02);
}

// ---------------------------------------------------------------- determinism (issue 3.8)

fn trace(seed: u64) -> (Vec<u64>, Vec<ResolvedFault>) {
    let (_d, mut ls, w) = free_scenario(
        "[task]\nstart = [20.0, 20.0, 0.0]\ngoal = [30.0, 20.0]\n[[fault]]\nkind = \"slip\"\nstart = \"random\"\nduration = \"random\"\n",
    );
    ls.scenario.seed = seed;
    ls.scenario.duration = 10.0;
    let f = resolve_faults(&ls.scenario);
    let mut sim = Sim::new(&ls.scenario, &w, &f);
    let mut bits = Vec::new();
    for k in 0..60 {
        let o = sim.step([6.0 + (k % 7) as f64, 8.0]);
        for v in [
            o.truth.pose.x,
            o.truth.pose.y,
            o.truth.pose.theta,
            o.truth.velocity[0],
            o.truth.velocity[2],
        ]
        .into_iter()
        .chain(o.truth.wheel_speeds)
        .chain(o.sensed.encoders)
        {
            bits.push(v.to_bits());
        }
    }
    (bits, f)
}

/// Same scenario + seed → bit-identical traces; another seed → other fault draws.
#[test]
fn deterministic_and_seeded() {
    let (a, fa) = trace(11);
    let (b, fb) = trace(11);
    assert_eq!(a, b);
    assert_eq!(fa, fb);
    let (c, fc) = trace(12);
    assert_ne!(fa[0].start, fc[0].start);
    assert_ne!(a, c);
    for f in [&fa[0], &fc[0]] {
        assert_eq!(f.kind, FaultKind::Slip);
        assert!(
            (2.0..=7.0).contains(&f.start),
            "onset in 20–70 % of 10 s: {f:?}"
        );
        let d = f.end - f.start;
        assert!((1.0..=4.0).contains(&d));
        assert_eq!(f.friction, 0.02);
    }
}

// ---------------------------------------------------------------- floor details

/// An inclined zone (5.7° downhill towards +y): on the dry floor the parked robot (wheels
/// held at 0 by the speed loop) barely moves; on an icy slope (μ = 0.02, μg = 0.2 m/s² <
/// g sin 0.1 = 0.98 m/s²) it slides downhill.
#[test]
fn incline_pulls_downhill() {
    let run = |mu: f64| {
        let (_d, ls, w) = free_scenario(&format!(
            "[task]\nstart = [20.0, 20.0, 0.0]\ngoal = [30.0, 20.0]\n[[floor.zone]]\nshape = \"rect\"\nmin = [15.0, 15.0]\nmax = [25.0, 25.0]\nfriction = {mu}\nincline = {{ direction = 1.5707963, angle = 0.1 }}\n"
        ));
        let mut sim = Sim::new(&ls.scenario, &w, &[]);
        let mut last = None;
        for _ in 0..20 {
            last = Some(sim.step([0.0, 0.0]));
        }
        last.unwrap()
    };
    let dry = run(0.7);
    let ice = run(0.02);
    println!(
        "incline 2 s: dry Δy {:.4} m, ice Δy {:.4} m",
        dry.truth.pose.y - 20.0,
        ice.truth.pose.y - 20.0
    );
    assert!((dry.truth.pose.y - 20.0).abs() < 0.01);
    // a = g sin θ − μ g ≈ 0.78 m/s² sideways: ≈ 1.5 m in 2 s.
    assert!(ice.truth.pose.y - 20.0 > 1.0, "{:?}", ice.truth.pose);
    // μ = 0.7 is below the nominal 0.8, so both count as slippery floor.
    assert!(ice.truth.on_slippery_floor && dry.truth.on_slippery_floor);
}

/// Encoder noise: with ideal ticks the reading error has σ ≈ `robot.encoder_noise`.
#[test]
fn encoder_noise_has_the_configured_sigma() {
    let (_d, ls, w) = free_scenario(
        "[robot]\nencoder_noise = 0.05\nencoder_ticks = 0\n[task]\nstart = [20.0, 20.0, 0.0]\ngoal = [30.0, 20.0]",
    );
    let mut sim = Sim::new(&ls.scenario, &w, &[]);
    let mut prev = [0.0; 2];
    let mut sq = 0.0;
    let mut n = 0.0;
    for k in 0..200 {
        let o = sim.step([4.0, 4.0]);
        let ang = [sim.wheels()[0].angle, sim.wheels()[1].angle];
        if k > 0 {
            for i in 0..2 {
                let true_avg = (ang[i] - prev[i]) / 0.1;
                sq += (o.sensed.encoders[i] - true_avg).powi(2);
                n += 1.0;
            }
        }
        prev = ang;
    }
    let sigma = (sq / n).sqrt();
    println!("encoder noise σ measured {sigma:.4} (configured 0.05)");
    assert!((sigma - 0.05).abs() < 0.008);
}

/// A slip fault (μ = 0) on the right wheel from 1 s to 3 s while turning, with the command
/// switched to straight at 1.5 s. A steady turn does not reveal it (the grip of the left
/// wheel alone keeps the motion consistent with Eq. 1), but the change does: without grip on
/// the right the robot cannot stop turning, so its yaw departs from what the (honest)
/// encoders imply through Eq. 1.
#[test]
fn one_wheel_slip_fault_breaks_eq1() {
    let go = |fault: &str| {
        let (_d, ls, w) = free_scenario(&format!(
            "[robot]\nencoder_noise = 0.0\n[task]\nstart = [20.0, 20.0, 0.0]\ngoal = [30.0, 20.0]\n{fault}"
        ));
        let f = resolve_faults(&ls.scenario);
        let mut sim = Sim::new(&ls.scenario, &w, &f);
        (0..30)
            .map(|k| sim.step(if k < 15 { [4.0, 10.0] } else { [8.0, 8.0] }))
            .collect::<Vec<_>>()
    };
    let nom = go("");
    let f = go(
        "[[fault]]\nkind = \"slip\"\nwheel = \"right\"\nstart = 1.0\nduration = 2.0\nfriction = 0.0\n",
    );
    let dd = DiffDrive::new(0.05, 0.15);
    let err = |tr: &[SimStep]| {
        tr[17..29]
            .iter()
            .map(|o| (o.truth.velocity[2] - dd.twist(o.sensed.encoders).1).abs())
            .fold(0.0f64, f64::max)
    };
    println!(
        "one-wheel slip: yaw vs Eq. 1 from encoders {:.3} rad/s (nominal {:.3})",
        err(&f),
        err(&nom)
    );
    assert!(err(&f) > 0.1 && err(&nom) < 0.02);
}

/// The real Nav2 warehouse map (1006×1674 cells, 2084 wall rectangles): the simulation
/// builds and drives. Skipped, with a printed line, when ../shared/maps/nav2 is absent.
#[test]
fn nav2_warehouse_smoke() {
    let Some(dir) = nav2_maps() else {
        slipwatch::shared_data::report_skip("nav2_warehouse_smoke");
        return;
    };
    println!("using the Nav2 warehouse map at {}", dir.display());
    let text = "name = \"n\"\n[map]\nyaml = \"warehouse.yaml\"\n[task]\nstart = [-0.1, 0.25, 0.0]\ngoal = [0.0, 0.0]\n";
    let ls =
        LoadedScenario::from_text(PathBuf::from("n.toml"), Source::Dir(dir), text.into()).unwrap();
    let w = World::build(&ls).unwrap();
    let mut sim = Sim::new(&ls.scenario, &w, &[]);
    let mut o = None;
    for _ in 0..20 {
        o = Some(sim.step([8.0, 8.0]));
    }
    let o = o.unwrap();
    assert!(o.truth.pose.x > 0.6 && o.truth.contacts == 0, "{o:?}");
}

/// `Sim` can move to another thread (sweeps run scenarios in parallel).
#[test]
fn sim_is_send() {
    fn is_send<T: Send>() {}
    is_send::<Sim>();
    is_send::<SimStep>();
}

// ---------------------------------------------------------------- free flight (issue 13.3)

/// Free flight (rapier skipped while no wall is within reach) gives the same
/// motion as stepping rapier every substep: in the open, with a slip fault and
/// turns, and into a wall and along it.
#[test]
fn free_flight_matches_rapier_every_substep() {
    let (_d, ls, w) = free_scenario(
        "[task]\nstart = [20.0, 20.0, 0.3]\ngoal = [30.0, 20.0]\n[[fault]]\nkind = \"slip\"\nstart = 3.0\nduration = 1.5\nwheel = \"left\"\n",
    );
    let faults = resolve_faults(&ls.scenario);
    let (wl, ww) = warehouse("[task]\nstart = [1.5, 5.0, 0.2]\ngoal = [18.0, 10.0]");
    for (name, ls, w, faults, cmd) in [
        ("open", &ls, &w, faults, [9.0, 11.0]),
        ("wall", &wl, &ww, vec![], [12.0, 11.0]),
    ] {
        let mut a = Sim::new(&ls.scenario, w, &faults);
        let mut b = Sim::new(&ls.scenario, w, &faults);
        b.set_free_flight(false);
        let (mut dp, mut dv): (f64, f64) = (0.0, 0.0);
        for k in 0..80 {
            let c = if k % 20 < 10 { cmd } else { [cmd[1], cmd[0]] };
            let (oa, ob) = (a.step(c), b.step(c));
            dp = dp
                .max(oa.truth.pose.distance(&ob.truth.pose))
                .max(wrap_angle(oa.truth.pose.theta - ob.truth.pose.theta).abs());
            dv = dv
                .max((oa.truth.velocity[0] - ob.truth.velocity[0]).abs())
                .max((oa.truth.velocity[1] - ob.truth.velocity[1]).abs());
            assert_eq!(oa.truth.in_contact, ob.truth.in_contact, "{name} step {k}");
            assert_eq!(oa.truth.contacts, ob.truth.contacts, "{name} step {k}");
        }
        let total = 80 * a.substeps_per_step();
        println!(
            "{name}: max pose difference {dp:.2e}, velocity {dv:.2e}; rapier substeps {} vs {total}",
            a.rapier_substeps()
        );
        // f32 rounding of the velocities; at the wall rapier's f32 contact solver amplifies it.
        let tol = if name == "open" { 1e-5 } else { 1e-3 };
        assert!(dp < tol && dv < tol, "{name}: {dp} {dv}");
        assert_eq!(b.rapier_substeps(), total);
        if name == "open" {
            assert!(
                a.rapier_substeps() < total / 20,
                "free flight skipped rapier"
            );
        } else {
            assert!(a.rapier_substeps() > total / 4, "rapier ran near the wall");
            assert!(a.step(cmd).truth.contacts >= 1);
        }
    }
}

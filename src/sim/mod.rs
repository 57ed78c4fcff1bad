//! The physics simulation of the robot: rapier2d chassis, driven wheels, encoders, faults.
//!
//! [`Sim::step`] advances one control period `dt` as `round(physics_hz · dt)` fixed
//! substeps of `h = 1/physics_hz`. Each substep:
//!
//! 1. reads the chassis state from rapier and, per wheel (`[left, right]`, left at +L on the
//!    body y axis), the contact point, its velocity and the floor there
//!    (`world.friction.sample`: μ and slope), with μ overridden by an active slip fault;
//! 2. runs the wheel-speed PI loop on the sensed (encoder-faulted) wheel speed → motor
//!    torque (clamped, speed-limited) → actuator faults;
//! 3. computes the tyre force implicitly from the slip velocity (`wheel::tyre_force`,
//!    friction circle μ·N with N = m g / 2) and integrates the wheel spin
//!    `I_w φ̈ = τ − R F_long + τ_roll`;
//! 4. resets the chassis user forces (rapier keeps them otherwise) and applies each tyre
//!    force, plus the downhill force `m/2 · slope_accel` of an inclined zone, at the
//!    wheel's contact point, and an active push fault's force at the centre of mass, then
//!    steps rapier — or, while no wall is within reach of the
//!    footprint, integrates the same forces itself without rapier (free flight, see
//!    `FreeFlight`: rapier would only integrate them, at the fixed cost of a rapier step).
//!
//! The chassis state (centre of mass, heading, velocity) is kept in f64 and is what the
//! wheels, the caster and [`SimStep`] read; rapier's f32 body follows it.
//!
//! After the substeps the encoders are read (`encoder`): tick-quantised average wheel
//! speed over the step, noise, encoder faults. The body never enters the encoder reading.
//!
//! Validated against the Lagrangian model Eq. 5–8 (`model::dynamics`) and the kinematic
//! model Eq. 1 in `tests/suite/sim.rs`.
//!
//! A step returns a [`SimStep`]: its [`Sensed`] half is what the robot's own stages
//! get (time, encoders, motor effort) and its [`Truth`] half goes to the recorder and the
//! metrics only. A robot-side stage written against `Sensed` cannot reach the truth:
//!
//! ```compile_fail
//! use slipwatch::sim::Sensed;
//! fn cheat(x: &Sensed) -> f64 {
//!     x.pose.x // no such field: the true pose is in `Truth`
//! }
//! ```

pub mod encoder;
pub mod faults;
pub mod wheel;
pub mod world;

pub use faults::{ResolvedFault, resolve_faults};
pub use wheel::{Wheel, WheelParams};

use crate::model::{Pose, wrap_angle};
use crate::rng;
use crate::scenario::{RobotParams, Scenario};
use crate::world::{FrictionField, World};
use encoder::Encoders;
use rapier2d::prelude::Vector;
use world::PhysWorld;

/// Standard gravity, m/s².
pub const G: f64 = 9.81;

/// Modelling constants that are not scenario keys (defaults documented per field).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimParams {
    /// Tyre regularisation slip speed s₀, m/s. Default 0.01.
    pub slip_speed: f64,
    /// Rolling-resistance coefficient C_rr. Default 0.01.
    pub rolling_resistance: f64,
    /// Rolling resistance of the passive caster, as a fraction of the robot's weight; it acts
    /// on the chassis whatever the drive wheels' traction, so a robot coasting on ice slows
    /// down. Default 0.01 (a caster carrying ~30 % of the weight at C_rr ≈ 0.03).
    pub caster_resistance: f64,
    /// Wheel PI proportional gain, N m per rad/s. Default 0.4 (capped at 0.8·I_w·physics_hz
    /// for stability of the explicit loop on a free-spinning wheel).
    pub kp: f64,
    /// Wheel PI integral gain, N m per rad. Default 8.
    pub ki: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            slip_speed: 0.01,
            rolling_resistance: 0.01,
            caster_resistance: 0.01,
            kp: 0.4,
            ki: 8.0,
        }
    }
}

/// What drives the wheels during a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// Wheel-speed commands `[left, right]`, rad/s, through the PI loop.
    Speed([f64; 2]),
    /// Open-loop motor torques `[left, right]`, N m (before actuator faults; for validation).
    Torque([f64; 2]),
}

/// What a real robot has after one control step: its own sensors. The filter, the
/// detectors, the diagnosis, the supervisor and every plug-in get this and nothing of
/// [`Truth`] — by type, not by convention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Time at end of step, s (the robot's clock).
    pub t: f64,
    /// Encoder readings for this step `[left, right]`, rad/s.
    pub encoders: [f64; 2],
    /// Motor effort `[left, right]`: the wheel loop's torque command (PI output after the
    /// speed limit, before actuator faults) averaged over the step, / `max_torque`. What a
    /// motor-current reading tells a real robot; the diagnosis uses it.
    pub effort: [f64; 2],
}

/// Ground truth of one control step: for the recorder, the metrics and the camera's
/// renderer (the world side) only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// True axle-centre pose at end of step.
    pub pose: Pose,
    /// World vx, vy (axle centre) and ω.
    pub velocity: [f64; 3],
    /// True wheel spin rates at end of step `[left, right]`, rad/s.
    pub wheel_speeds: [f64; 2],
    /// Any `[[fault]]` active during this step.
    pub fault_active: bool,
    /// A wheel contact point lay in an active zone with μ < floor.friction during the step.
    pub on_slippery_floor: bool,
    /// Cumulative count of new wall contacts since start.
    pub contacts: u64,
    /// The chassis touched a wall during this step.
    pub in_contact: bool,
    /// Motor torques of the last substep (after actuator faults) `[left, right]`, N m.
    pub torques: [f64; 2],
    /// The torque the motors really delivered (after actuator faults), averaged over the
    /// step, / `max_torque`.
    pub effort_delivered: [f64; 2],
}

impl Truth {
    /// The robot is off nominal this step: an injected fault or a slippery floor.
    pub fn faulty(&self) -> bool {
        self.fault_active || self.on_slippery_floor
    }

    /// Speed of the axle centre over the floor, m/s.
    pub fn speed(&self) -> f64 {
        self.velocity[0].hypot(self.velocity[1])
    }
}

/// The result of one control step, split into what the robot has and what only the
/// world knows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimStep {
    pub sensed: Sensed,
    pub truth: Truth,
}

/// The simulated robot in its world.
pub struct Sim {
    phys: PhysWorld,
    field: FrictionField,
    faults: Vec<ResolvedFault>,
    robot: RobotParams,
    wp: WheelParams,
    wheels: [Wheel; 2],
    enc: Encoders,
    /// PI feedback: last sensed speed and stuck-hold per wheel.
    pi_last: [f64; 2],
    pi_hold: [Option<f64>; 2],
    /// W = (w_long, w_lat): inverse mass seen at a wheel contact, 1/kg.
    inv_mass: [f64; 2],
    physics_hz: f64,
    h: f64,
    n_sub: u64,
    substeps: u64,
    /// f64 master state of the chassis: centre of mass and unwrapped heading (see `substep`).
    com: [f64; 2],
    theta: f64,
    /// Rapier's heading after the last substep (f32), to follow it through contacts.
    raw_theta: f64,
    /// The chassis touched a wall in the last substep.
    contact: bool,
    /// Caster rolling-resistance force scale μ_c·m·g, N, and slip speed s₀.
    caster_force: f64,
    slip_speed: f64,
    /// Sums over the current step's substeps of commanded and delivered torque, N m.
    effort_acc: [[f64; 2]; 2],
    /// f64 master velocity of the chassis: centre of mass (world) and ω.
    vel: [f64; 2],
    omega: f64,
    /// Free flight (see [`Sim::set_free_flight`]).
    free: FreeFlight,
}

/// Substeps without rapier while no wall is within reach.
///
/// Away from walls rapier does nothing for the chassis but integrate the
/// applied forces (semi-implicit Euler, no damping, no gravity), which is what
/// [`Sim`] does with its f64 master state anyway — yet a rapier step has a fixed
/// cost (solver set-up, narrow and broad phase: ≈ 20 k instructions for this one
/// body, several times the rest of the substep). Rapier acts on the chassis only
/// through contacts, and its narrow phase makes contact points only for gaps
/// below its prediction distance (2 cm: 0.02 × length_unit 1 m). So while the
/// footprint stays more than [`FREE_MARGIN`] (> 2 cm) from every wall all along
/// the substep's motion, the substep integrates v += h F/m, ω += h τ/I,
/// x += h v, θ += h ω in f64 and skips rapier; rapier's body is brought up to
/// date (pose and velocity) before the next substep it runs. Contacts only ever
/// happen in rapier substeps, so collisions are unchanged.
///
/// The test is exact and cheap enough to run every substep: the footprint is a
/// disc about the axle, so its gap is the distance from the axle to the nearest
/// wall rectangle minus the radius, and only the few walls near the robot are
/// measured — those within [`NEAR_SLACK`] + radius + margin of a centre, listed
/// again (a scan of all walls) once the axle has moved [`NEAR_SLACK`] from it.
#[derive(Clone, Debug)]
struct FreeFlight {
    enabled: bool,
    /// Centre of the `near` list, m; `None`: no list yet.
    near_centre: Option<[f64; 2]>,
    /// Every wall rectangle within `NEAR_SLACK + radius + FREE_MARGIN` of `near_centre`.
    near: Vec<[f64; 4]>,
    /// Rapier's body lags the f64 state (free substeps since the last rapier one).
    stale: bool,
    /// Rapier substeps run so far (the first builds rapier's broad phase).
    rapier_steps: u64,
}

/// Gap between footprint and walls that a free substep keeps, m: rapier's contact
/// prediction distance (2 cm) plus 5 mm for f32 rounding of rapier's walls and pose.
pub const FREE_MARGIN: f64 = 0.025;
/// How far the axle may move from the centre of the near-wall list before it is
/// rebuilt, m.
const NEAR_SLACK: f64 = 0.25;

/// Squared distance from point `p` to rectangle `r` = `[x0, y0, x1, y1]` (0 inside).
fn rect_distance_sq(p: [f64; 2], r: &[f64; 4]) -> f64 {
    let dx = (r[0] - p[0]).max(p[0] - r[2]).max(0.0);
    let dy = (r[1] - p[1]).max(p[1] - r[3]).max(0.0);
    dx * dx + dy * dy
}

impl Sim {
    /// The robot at `s.task.start`, at rest, with default [`SimParams`].
    pub fn new(s: &Scenario, world: &World, faults: &[ResolvedFault]) -> Sim {
        Self::with_params(s, world, faults, SimParams::default())
    }

    /// As [`Sim::new`] with explicit modelling constants.
    pub fn with_params(
        s: &Scenario,
        world: &World,
        faults: &[ResolvedFault],
        sp: SimParams,
    ) -> Sim {
        let mut r = s.robot.clone();
        // Scenario validation rejects non-positive masses and inertias; guard here anyway so
        // a bad value gives a visibly wrong simulation instead of NaNs.
        r.mass = r.mass.max(1e-6);
        r.inertia = r.inertia.max(1e-9);
        r.wheel_inertia = r.wheel_inertia.max(1e-9);
        let hz = s.physics_hz.max(1) as f64;
        let h = 1.0 / hz;
        let start = Pose::new(s.task.start[0], s.task.start[1], s.task.start[2]);
        let phys = PhysWorld::new(world, &r, start, s.physics_hz.max(1));
        let wp = WheelParams {
            radius: r.wheel_radius,
            inertia: r.wheel_inertia,
            max_torque: r.max_torque,
            max_speed: r.max_wheel_speed,
            normal_force: r.mass * G / 2.0,
            slip_speed: sp.slip_speed,
            rolling_resistance: sp.rolling_resistance,
            kp: sp.kp.min(0.8 * r.wheel_inertia / h),
            ki: sp.ki,
        };
        let inv_mass = [
            r.wheel_radius * r.wheel_radius / r.wheel_inertia
                + 1.0 / r.mass
                + r.half_axle * r.half_axle / r.inertia,
            1.0 / r.mass + r.com_offset * r.com_offset / r.inertia,
        ];
        let raw_theta = phys.world.bodies[phys.robot].rotation().angle() as f64;
        let com = [
            start.x + r.com_offset * libm::cos(start.theta),
            start.y + r.com_offset * libm::sin(start.theta),
        ];
        let caster_force = sp.caster_resistance * r.mass * G;
        Sim {
            phys,
            field: world.friction.clone(),
            faults: faults.to_vec(),
            enc: Encoders::new(
                r.encoder_ticks,
                r.encoder_noise,
                rng::stream(s.seed, "encoders"),
            ),
            robot: r,
            wp,
            wheels: [Wheel::default(); 2],
            pi_last: [0.0; 2],
            pi_hold: [None; 2],
            inv_mass,
            physics_hz: hz,
            h,
            n_sub: ((s.dt * hz).round() as u64).max(1),
            substeps: 0,
            com,
            theta: start.theta,
            raw_theta,
            contact: false,
            caster_force,
            slip_speed: sp.slip_speed,
            effort_acc: [[0.0; 2]; 2],
            vel: [0.0; 2],
            omega: 0.0,
            free: FreeFlight {
                enabled: true,
                near_centre: None,
                near: Vec::new(),
                stale: false,
                rapier_steps: 0,
            },
        }
    }

    /// Skip rapier for substeps while no wall is within reach (default on; see
    /// `FreeFlight`). Off: rapier steps every substep (for validation).
    pub fn set_free_flight(&mut self, on: bool) {
        self.free.enabled = on;
        self.free.near_centre = None;
    }

    /// Substeps run through rapier so far (the rest were free flight).
    pub fn rapier_substeps(&self) -> u64 {
        self.free.rapier_steps
    }

    /// Velocity of the chassis at world point `p`, from the f64 master state.
    fn point_velocity(&self, p: [f64; 2]) -> [f64; 2] {
        let (rx, ry) = (p[0] - self.com[0], p[1] - self.com[1]);
        [self.vel[0] - self.omega * ry, self.vel[1] + self.omega * rx]
    }

    /// Advance one control period with wheel-speed commands `[left, right]`, rad/s
    /// (clamped to ±`max_wheel_speed`): `round(physics_hz · dt)` substeps, so exactly `dt`
    /// when `physics_hz · dt` is an integer (the defaults: 50).
    pub fn step(&mut self, cmd: [f64; 2]) -> SimStep {
        self.advance(Drive::Speed(cmd))
    }

    /// Advance one control period with open-loop motor torques `[left, right]`, N m.
    pub fn step_torques(&mut self, tau: [f64; 2]) -> SimStep {
        self.advance(Drive::Torque(tau))
    }

    /// True axle-centre pose (θ wrapped to (−π, π]).
    pub fn pose(&self) -> Pose {
        let a = self.axle();
        Pose::new(a[0], a[1], wrap_angle(self.theta))
    }

    /// Axle centre from the f64 master state.
    fn axle(&self) -> [f64; 2] {
        let (s, c) = libm::sincos(self.theta);
        let d = self.robot.com_offset;
        [self.com[0] - d * c, self.com[1] - d * s]
    }

    /// Heading without wrapping (accumulated over substeps), rad.
    pub fn heading_unwrapped(&self) -> f64 {
        self.theta
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.substeps as f64 / self.physics_hz
    }

    /// The two wheels `[left, right]`.
    pub fn wheels(&self) -> &[Wheel; 2] {
        &self.wheels
    }

    /// The resolved faults this simulation injects.
    pub fn faults(&self) -> &[ResolvedFault] {
        &self.faults
    }

    /// World velocity of the axle centre (vx, vy) and ω.
    pub fn velocity(&self) -> [f64; 3] {
        let v = self.point_velocity(self.axle());
        [v[0], v[1], self.omega]
    }

    /// Kinetic energy of chassis and wheels, J.
    pub fn kinetic_energy(&self) -> f64 {
        let w = self.omega;
        let vc2 = self.vel[0].powi(2) + self.vel[1].powi(2);
        0.5 * self.robot.mass * vc2
            + 0.5 * self.robot.inertia * w * w
            + self
                .wheels
                .iter()
                .map(|wh| 0.5 * self.robot.wheel_inertia * wh.speed * wh.speed)
                .sum::<f64>()
    }

    /// Substeps per control step.
    pub fn substeps_per_step(&self) -> u64 {
        self.n_sub
    }

    fn advance(&mut self, drive: Drive) -> SimStep {
        let t0 = self.time();
        let mut fault_active = false;
        let mut slippery = false;
        let mut in_contact = false;
        for _ in 0..self.n_sub {
            let t = self.time();
            fault_active |= self.faults.iter().any(|f| f.active(t));
            slippery |= self.substep(drive, t);
            self.substeps += 1;
            in_contact |= self.contact;
        }
        let t1 = self.time();
        // A fault that starts within the step's last substep still shapes this step's
        // encoder reading (which spans [t0, t1)), so the step counts as faulty.
        fault_active |= self.faults.iter().any(|f| f.overlaps(t0, t1));
        let angles = [self.wheels[0].angle, self.wheels[1].angle];
        let encoders = self.enc.read(angles, t0, t1, &self.faults);
        let scale = 1.0 / (self.n_sub as f64 * self.robot.max_torque.max(1e-9));
        let [cmd_sum, del_sum] = std::mem::take(&mut self.effort_acc);
        SimStep {
            sensed: Sensed {
                t: t1,
                encoders,
                effort: cmd_sum.map(|v| v * scale),
            },
            truth: Truth {
                pose: self.pose(),
                velocity: self.velocity(),
                wheel_speeds: [self.wheels[0].speed, self.wheels[1].speed],
                fault_active,
                on_slippery_floor: slippery,
                contacts: self.phys.contacts(),
                in_contact,
                torques: [self.wheels[0].torque, self.wheels[1].torque],
                effort_delivered: del_sum.map(|v| v * scale),
            },
        }
    }

    /// The caster's rolling resistance: a smooth Coulomb force against the motion of the
    /// caster point, behind the axle (it swivels, so it resists motion in any direction).
    fn caster_drag(&self, axle: [f64; 2], forward: [f64; 2]) -> Option<([f64; 2], [f64; 2])> {
        if self.caster_force <= 0.0 {
            return None;
        }
        let back = 0.7 * self.robot.radius;
        let p = [axle[0] - back * forward[0], axle[1] - back * forward[1]];
        let [vx, vy] = self.point_velocity(p);
        let speed = vx.hypot(vy);
        if speed < 1e-9 {
            return None;
        }
        let k = -self.caster_force * (speed / self.slip_speed).tanh() / speed;
        Some(([k * vx, k * vy], p))
    }

    /// One physics substep at time `t`; returns whether a wheel stood on slippery floor.
    fn substep(&mut self, drive: Drive, t: f64) -> bool {
        let h = self.h;
        let wp = self.wp;
        let half_mass = 0.5 * self.robot.mass;
        let (s, c) = libm::sincos(self.theta);
        let d = self.robot.com_offset;
        // = self.axle(), sharing its sin/cos.
        let pos = [self.com[0] - d * c, self.com[1] - d * s];
        let ef = [c, s];
        let el = [-s, c];
        let mut slippery = false;
        let mut forces = [([0.0f64; 2], [0.0f64; 2]); 2];
        for i in 0..2 {
            let side = if i == 0 { 1.0 } else { -1.0 };
            let l = side * self.robot.half_axle;
            let p = [pos[0] + l * el[0], pos[1] + l * el[1]];
            let v = self.point_velocity(p);
            let v_long = v[0] * ef[0] + v[1] * ef[1];
            let v_lat = v[0] * el[0] + v[1] * el[1];
            let floor = self.field.sample(p[0], p[1], t);
            slippery |= floor.mu < self.field.nominal;
            let mu = faults::slip_friction(&self.faults, i, t, floor.mu);
            let wheel = &mut self.wheels[i];
            let tau = match drive {
                Drive::Speed(cmd) => {
                    let sensed = faults::sense(
                        &self.faults,
                        i,
                        t,
                        wheel.speed,
                        self.pi_last[i],
                        &mut self.pi_hold[i],
                    );
                    self.pi_last[i] = sensed;
                    wheel.motor_torque(&wp, cmd[i], sensed, h)
                }
                Drive::Torque(tq) => tq[i],
            };
            self.effort_acc[0][i] += tau;
            let tau = faults::actuate(&self.faults, i, t, tau);
            self.effort_acc[1][i] += tau;
            let roll = wheel::rolling_torque(&wp, wheel.speed);
            let spin_pred = wheel.speed + h * (tau + roll) / wp.inertia;
            let slip = [wp.radius * spin_pred - v_long, -v_lat];
            let f = wheel::tyre_force(slip, self.inv_mass, mu * wp.normal_force, wp.slip_speed, h);
            wheel.integrate(&wp, tau, roll, f[0], h);
            wheel.force = f;
            let fw = [
                f[0] * ef[0] + f[1] * el[0] + half_mass * floor.slope_accel[0],
                f[0] * ef[1] + f[1] * el[1] + half_mass * floor.slope_accel[1],
            ];
            forces[i] = (fw, p);
        }
        let caster = self.caster_drag(pos, ef);
        let mut applied = [([0.0f64; 2], [0.0f64; 2]); 4];
        applied[..2].copy_from_slice(&forces);
        let mut n_applied = 2;
        if let Some(c) = caster {
            applied[n_applied] = c;
            n_applied += 1;
        }
        if let Some(f) = faults::push_force(&self.faults, t, self.theta) {
            applied[n_applied] = (f, self.com);
            n_applied += 1;
        }
        let applied = &applied[..n_applied];
        if self.free_substep(applied, pos) {
            return slippery;
        }
        self.rapier_substep(applied);
        slippery
    }

    /// Try the substep without rapier (see `FreeFlight`) from axle centre `axle`; false
    /// when a wall may be within reach, and then nothing changed.
    fn free_substep(&mut self, applied: &[([f64; 2], [f64; 2])], axle: [f64; 2]) -> bool {
        if !self.free.enabled || self.free.rapier_steps == 0 || self.contact {
            return false;
        }
        let h = self.h;
        let (mut fx, mut fy, mut tau) = (0.0, 0.0, 0.0);
        for (f, p) in applied {
            fx += f[0];
            fy += f[1];
            tau += (p[0] - self.com[0]) * f[1] - (p[1] - self.com[1]) * f[0];
        }
        let vel = [
            self.vel[0] + h * fx / self.robot.mass,
            self.vel[1] + h * fy / self.robot.mass,
        ];
        let omega = self.omega + h * tau / self.robot.inertia;
        let com = [self.com[0] + h * vel[0], self.com[1] + h * vel[1]];
        let theta = self.theta + h * omega;
        let (s, c) = libm::sincos(theta);
        let d = self.robot.com_offset;
        if !self.clear_of_walls(axle, [com[0] - d * c, com[1] - d * s]) {
            return false;
        }
        self.vel = vel;
        self.omega = omega;
        self.com = com;
        self.theta = theta;
        self.free.stale = true;
        true
    }

    /// Whether the footprint, its centre moving from `from` to `to`, stays more than
    /// [`FREE_MARGIN`] from every wall (see `FreeFlight`).
    fn clear_of_walls(&mut self, from: [f64; 2], to: [f64; 2]) -> bool {
        // Every point of the segment lies within |to − from| of `to`. (Lengths of metres:
        // √(x² + y²) needs no overflow guard, so no hypot.)
        let dist = |p: [f64; 2]| ((to[0] - p[0]).powi(2) + (to[1] - p[1]).powi(2)).sqrt();
        let step = dist(from);
        let reach = self.robot.radius + FREE_MARGIN;
        if self
            .free
            .near_centre
            .is_none_or(|c| dist(c) + step > NEAR_SLACK)
        {
            if step > NEAR_SLACK {
                return false;
            }
            let r = reach + NEAR_SLACK;
            self.free.near.clear();
            self.free.near.extend(
                self.phys
                    .walls
                    .iter()
                    .filter(|w| rect_distance_sq(to, w) <= r * r),
            );
            self.free.near_centre = Some(to);
        }
        let r = reach + step;
        self.free
            .near
            .iter()
            .all(|w| rect_distance_sq(to, w) > r * r)
    }

    /// The substep through rapier: forces at their points, step, read back.
    fn rapier_substep(&mut self, applied: &[([f64; 2], [f64; 2])]) {
        let h = self.h;
        let rb = &mut self.phys.world.bodies[self.phys.robot];
        if self.free.stale {
            // Bring rapier's body up to the f64 state after free substeps.
            let (s, c) = libm::sincos(self.theta);
            let d = self.robot.com_offset;
            let a = Vector::new((self.com[0] - d * c) as f32, (self.com[1] - d * s) as f32);
            rb.set_position(
                rapier2d::math::Pose::new(a, wrap_angle(self.theta) as f32),
                false,
            );
            rb.set_linvel(Vector::new(self.vel[0] as f32, self.vel[1] as f32), true);
            rb.set_angvel(self.omega as f32, true);
            self.raw_theta = rb.rotation().angle() as f64;
            self.free.stale = false;
        }
        rb.reset_forces(true);
        rb.reset_torques(true);
        for (f, p) in applied {
            rb.add_force_at_point(
                Vector::new(f[0] as f32, f[1] as f32),
                Vector::new(p[0] as f32, p[1] as f32),
                true,
            );
        }
        self.phys.step();
        self.free.rapier_steps += 1;
        // rapier2d works in f32: at 10–30 m from the origin its position update x += h·v
        // rounds by up to ~1e-6 m per substep, systematically for a steady velocity (≈ 1 mm/s
        // of drift). So the chassis pose is kept in f64 here — centre of mass and heading
        // integrated with rapier's post-step velocities, exactly rapier's own symplectic
        // update — and written back to rapier each substep. While the chassis touches a wall
        // the contact solver also moves it, so then rapier's pose is adopted instead.
        let contact = self.phys.in_contact();
        let rb = &mut self.phys.world.bodies[self.phys.robot];
        let raw = rb.rotation().angle() as f64;
        let v = rb.linvel();
        self.vel = [v.x as f64, v.y as f64];
        self.omega = rb.angvel() as f64;
        if contact || self.contact {
            let c = rb.center_of_mass();
            self.com = [c.x as f64, c.y as f64];
            self.theta += wrap_angle(raw - self.raw_theta);
            self.raw_theta = raw;
        } else {
            self.com[0] += h * self.vel[0];
            self.com[1] += h * self.vel[1];
            self.theta += h * self.omega;
            let (s, c) = libm::sincos(self.theta);
            let d = self.robot.com_offset;
            let a = Vector::new((self.com[0] - d * c) as f32, (self.com[1] - d * s) as f32);
            let th = wrap_angle(self.theta) as f32;
            rb.set_position(rapier2d::math::Pose::new(a, th), false);
            self.raw_theta = rb.rotation().angle() as f64;
        }
        self.contact = contact;
    }
}

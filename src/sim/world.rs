//! The rapier2d world: fixed wall colliders and the robot chassis.
//!
//! Top-down, so gravity is zero. Walls are one parentless (fixed) cuboid collider per
//! merged obstacle rectangle of the occupancy grid (`World::obstacle_rects`, not one per
//! cell), plus four walls around the map (outside the map counts as blocked). The chassis is
//! one dynamic body whose origin is the **axle centre**, carrying a ball collider of the
//! footprint radius with zero density and explicit mass properties: mass m, inertia I about
//! the centre of mass, centre of mass d ahead of the axle. Wheels are force generators
//! (see `wheel`), not bodies. Fixed timestep `dt = 1/physics_hz`; no query pipeline.
//!
//! Collisions: rapier's narrow phase handles the chassis–wall contact. At cruise speed
//! (≤ R·max_wheel_speed = 0.6 m/s by default) the robot moves ~1 mm per 2 ms substep against
//! walls at least one cell (3–5 cm) thick, so no tunnelling is possible; CCD is enabled on
//! the chassis anyway as a guard for extreme parameters (it costs little for one body).
//! New contacts are counted from `CollisionEvent::Started` events.

use crate::model::Pose;
use crate::scenario::RobotParams;
use crate::world::World;
use rapier2d::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Wall friction coefficient (chassis bumper against walls).
pub const WALL_FRICTION: f32 = 0.3;

/// Counts contact-begin events of the robot.
#[derive(Default)]
pub struct ContactCounter {
    pub started: AtomicU64,
}

impl EventHandler for ContactCounter {
    fn handle_collision_event(
        &self,
        _bodies: &RigidBodySet,
        _colliders: &ColliderSet,
        event: CollisionEvent,
        _contact_pair: Option<&ContactPair>,
    ) {
        if event.started() {
            self.started.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn handle_contact_force_event(
        &self,
        _dt: f32,
        _bodies: &RigidBodySet,
        _colliders: &ColliderSet,
        _contact_pair: &ContactPair,
        _total_force_magnitude: f32,
    ) {
    }

    fn handle_soft_body_tear_event(
        &self,
        _soft_bodies: &SoftBodySet,
        _event: &rapier2d::dynamics::SoftBodyTearEvent,
    ) {
    }
}

/// A rapier world with walls and (optionally) the robot.
pub struct PhysWorld {
    pub world: PhysicsWorld,
    pub robot: RigidBodyHandle,
    pub robot_collider: ColliderHandle,
    pub events: ContactCounter,
    /// The wall rectangles `[x0, y0, x1, y1]` of the fixed colliders, m ([`wall_rects`]).
    pub walls: Vec<[f64; 4]>,
}

/// The wall rectangles `[x0, y0, x1, y1]` of `world`: its merged obstacle rectangles, then
/// four 1 m thick walls around the map.
pub fn wall_rects(world: &World) -> Vec<[f64; 4]> {
    let mut rects = world.obstacle_rects();
    let b = world.grid.bounds();
    let t = 1.0;
    rects.extend([
        [b[0] - t, b[1] - t, b[2] + t, b[1]],
        [b[0] - t, b[3], b[2] + t, b[3] + t],
        [b[0] - t, b[1], b[0], b[3]],
        [b[2], b[1], b[2] + t, b[3]],
    ]);
    rects
}

/// A zero-gravity physics world holding the walls of `world`, stepping at `physics_hz`.
pub fn walls(world: &World, physics_hz: u32) -> PhysicsWorld {
    walls_of(&wall_rects(world), physics_hz)
}

/// A zero-gravity physics world holding one fixed cuboid per rectangle of `rects`.
fn walls_of(rects: &[[f64; 4]], physics_hz: u32) -> PhysicsWorld {
    let mut pw = PhysicsWorld::new();
    pw.gravity = Vector::ZERO;
    pw.integration_parameters.dt = 1.0 / physics_hz.max(1) as f32;
    for &r in rects {
        pw.colliders.insert(wall(r));
    }
    pw
}

fn wall(r: [f64; 4]) -> Collider {
    let hx = 0.5 * (r[2] - r[0]);
    let hy = 0.5 * (r[3] - r[1]);
    ColliderBuilder::cuboid(hx as f32, hy as f32)
        .translation(Vector::new((r[0] + hx) as f32, (r[1] + hy) as f32))
        .friction(WALL_FRICTION)
        .restitution(0.0)
        .build()
}

impl PhysWorld {
    /// Walls of `world` plus the chassis of `robot` at `start` (axle-centre pose), at rest.
    pub fn new(world: &World, robot: &RobotParams, start: Pose, physics_hz: u32) -> Self {
        let rects = wall_rects(world);
        let mut pw = walls_of(&rects, physics_hz);
        let body = RigidBodyBuilder::dynamic()
            .translation(Vector::new(start.x as f32, start.y as f32))
            .rotation(start.theta as f32)
            .additional_mass_properties(MassProperties::new(
                Vector::new(robot.com_offset as f32, 0.0),
                robot.mass as f32,
                robot.inertia as f32,
            ))
            .can_sleep(false)
            .ccd_enabled(true)
            .build();
        let robot_body = pw.bodies.insert(body);
        let col = ColliderBuilder::ball(robot.radius as f32)
            .density(0.0)
            .friction(WALL_FRICTION)
            .restitution(0.0)
            .active_events(ActiveEvents::COLLISION_EVENTS)
            .build();
        let robot_collider = pw
            .colliders
            .insert_with_parent(col, robot_body, &mut pw.bodies);
        Self {
            world: pw,
            robot: robot_body,
            robot_collider,
            events: ContactCounter::default(),
            walls: rects,
        }
    }

    /// One physics substep.
    pub fn step(&mut self) {
        self.world.step_with_events(&(), &self.events);
    }

    /// Whether the chassis touches a wall now.
    pub fn in_contact(&self) -> bool {
        self.world
            .narrow_phase
            .contact_pairs_with(self.robot_collider)
            .any(|p| p.has_any_active_contact())
    }

    /// Contact-begin events so far.
    pub fn contacts(&self) -> u64 {
        self.events.started.load(Ordering::Relaxed)
    }
}

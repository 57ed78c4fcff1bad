//! The world side of a control step: the physics and the camera (its renderer and its
//! clock: rate, losses, latency).
//!
//! Everything here may read ground truth — the renderer draws the robot where it
//! really is — and nothing on the robot's side may. A step hands the robot its
//! [`Sensed`](crate::sim::Sensed) readings and the frames that reached it during the
//! step, each tagged with the step it was taken ([`TimedFrame`]); the
//! [`Truth`](crate::sim::Truth) beside them goes to the recorder and the metrics only.

use crate::camera::{Camera, CameraClock, TimedFrame};
use crate::rng;
use crate::scenario::Scenario;
use crate::sim::{ResolvedFault, Sim, SimStep};
use crate::world::World;

/// The simulated robot in its world, with the overhead camera watching it.
pub struct Plant {
    physics: Sim,
    camera: Camera,
    camera_rng: rng::Stream,
    clock: CameraClock,
    steps: usize,
}

/// One step of the world: what the sensors read, what really happened, and the frames
/// that arrived.
pub struct PlantStep {
    pub sim: SimStep,
    /// Frames delivered during this step, oldest exposure first (with the default camera:
    /// this step's own frame, or none when it was dropped).
    pub frames: Vec<TimedFrame>,
}

impl Plant {
    pub fn new(s: &Scenario, world: &World, faults: &[ResolvedFault]) -> Result<Plant, String> {
        Ok(Plant {
            physics: Sim::new(s, world, faults),
            camera: Camera::try_new(s, world).map_err(|e| e.to_string())?,
            camera_rng: rng::stream(s.seed, "camera"),
            clock: CameraClock::new(&s.camera, s.dt, rng::stream(s.seed, "camera-timing")),
            steps: 0,
        })
    }

    /// Drive the wheels at `cmd` (rad/s) for one control period; expose a frame when the
    /// shutter fires and deliver the frames that have arrived.
    pub fn step(&mut self, cmd: [f64; 2]) -> PlantStep {
        let sim = self.physics.step(cmd);
        self.steps += 1;
        let k = self.steps;
        if self.clock.shutter(k) {
            let image = if self.clock.burst_loss() {
                None
            } else {
                self.camera
                    .render_at(sim.truth.pose, sim.sensed.t, &mut self.camera_rng)
            };
            match image {
                Some(image) => self.clock.send(TimedFrame {
                    taken_step: k,
                    taken_t: sim.sensed.t,
                    image,
                }),
                None => self.clock.lose(),
            }
        }
        let frames = self.clock.deliver(sim.sensed.t);
        PlantStep { sim, frames }
    }

    /// The camera: its model (calibration, which the robot knows) and the view renderer.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Frames lost so far (drops and bursts).
    pub fn frames_lost(&self) -> usize {
        self.clock.lost()
    }
}

//! The world side of a control step: the physics and the camera's renderer.
//!
//! Everything here may read ground truth — the renderer draws the robot where it
//! really is — and nothing on the robot's side may. A step hands the robot its
//! [`Sensed`](crate::sim::Sensed) readings and the rendered frame; the [`Truth`](crate::sim::Truth) beside them goes to the
//! recorder and the metrics only.

use crate::camera::Camera;
use crate::rng;
use crate::scenario::Scenario;
use crate::sim::{ResolvedFault, Sim, SimStep};
use crate::world::World;

/// The simulated robot in its world, with the overhead camera watching it.
pub struct Plant {
    physics: Sim,
    camera: Camera,
    camera_rng: rng::Stream,
}

/// One step of the world: what the sensors read, what really happened, and the frame.
pub struct PlantStep {
    pub sim: SimStep,
    /// The camera frame of this step; `None` when it was dropped.
    pub frame: Option<image::RgbImage>,
}

impl Plant {
    pub fn new(s: &Scenario, world: &World, faults: &[ResolvedFault]) -> Result<Plant, String> {
        Ok(Plant {
            physics: Sim::new(s, world, faults),
            camera: Camera::try_new(s, world).map_err(|e| e.to_string())?,
            camera_rng: rng::stream(s.seed, "camera"),
        })
    }

    /// Drive the wheels at `cmd` (rad/s) for one control period; render the frame.
    pub fn step(&mut self, cmd: [f64; 2]) -> PlantStep {
        let sim = self.physics.step(cmd);
        let frame = self
            .camera
            .render_at(sim.truth.pose, sim.sensed.t, &mut self.camera_rng);
        PlantStep { sim, frame }
    }

    /// The camera: its model (calibration, which the robot knows) and the view renderer.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }
}

//! The world side of a control step: the physics and the camera (its renderer and its
//! clock: rate, losses, latency).
//!
//! Everything here may read ground truth — the renderer draws the robot where it
//! really is — and nothing on the robot's side may. A step hands the robot its
//! [`Sensed`] readings and the frames that reached it during the
//! step, each tagged with the step it was taken ([`TimedFrame`]); the
//! [`Truth`] beside them goes to the recorder and the metrics only.
//!
//! A plant may also be a recorded robot ([`Plant::recorded`], `slipwatch replay`): its
//! steps come from a log, with camera poses already measured and only what the log
//! labels (a fault) as truth.

use crate::camera::{Camera, CameraClock, Measurement, TimedFrame};
use crate::model::Pose;
use crate::rng;
use crate::scenario::Scenario;
use crate::sim::{ResolvedFault, Sensed, Sim, SimStep, Truth};
use crate::world::World;

/// The simulated robot in its world, with the overhead camera watching it — or a
/// recorded robot played back.
pub struct Plant {
    source: Source,
    camera: Camera,
    steps: usize,
    /// A frame perception is done with, to render the next window into.
    spare: Option<image::RgbImage>,
}

enum Source {
    Sim {
        physics: Box<Sim>,
        camera_rng: rng::Stream,
        clock: CameraClock,
    },
    Log(std::vec::IntoIter<Recorded>),
}

/// One recorded control step: the robot's readings, the camera pose measured at the
/// step's end (if any), and whether a fault was labelled active.
#[derive(Debug, Clone, Copy)]
pub struct Recorded {
    pub sensed: Sensed,
    /// The wheel speeds commanded for the step [left, right], rad/s.
    pub command: [f64; 2],
    pub camera: Option<Measurement>,
    pub fault: bool,
}

/// A camera pose already measured (from a log), tagged with the step it was taken.
#[derive(Debug, Clone, Copy)]
pub struct TimedPose {
    pub taken_step: usize,
    pub measurement: Measurement,
}

/// One step of the world: what the sensors read, what really happened, and the frames
/// that arrived.
pub struct PlantStep {
    pub sim: SimStep,
    /// Frames delivered during this step, oldest exposure first (with the default camera:
    /// this step's own frame, or none when it was dropped).
    pub frames: Vec<TimedFrame>,
    /// Camera poses delivered already measured (a recorded robot's).
    pub poses: Vec<TimedPose>,
}

impl Plant {
    pub fn new(s: &Scenario, world: &World, faults: &[ResolvedFault]) -> Result<Plant, String> {
        Ok(Plant {
            source: Source::Sim {
                physics: Box::new(Sim::new(s, world, faults)),
                camera_rng: rng::stream(s.seed, "camera"),
                clock: CameraClock::new(&s.camera, s.dt, rng::stream(s.seed, "camera-timing")),
            },
            camera: Camera::try_new(s, world).map_err(|e| e.to_string())?,
            steps: 0,
            spare: None,
        })
    }

    /// A recorded robot: `steps` played back one a control step (the camera model of
    /// `s` is its calibration, for the views).
    pub fn recorded(s: &Scenario, world: &World, steps: Vec<Recorded>) -> Result<Plant, String> {
        Ok(Plant {
            source: Source::Log(steps.into_iter()),
            camera: Camera::try_new(s, world).map_err(|e| e.to_string())?,
            steps: 0,
            spare: None,
        })
    }

    /// Drive the wheels at `cmd` (rad/s) for one control period; expose a frame when the
    /// shutter fires and deliver the frames that have arrived.
    /// A recorded plant ignores `cmd` (its log holds the commands); past the log's end
    /// it gives zero readings without a camera pose.
    pub fn step(&mut self, cmd: [f64; 2]) -> PlantStep {
        self.step_for(cmd, None)
    }

    /// As [`Plant::step`]; with `hint` (the robot's belief at the step's start, which
    /// perception searches around) when nothing but perception reads the frames, each
    /// frame is rendered only where perception reads it ([`Camera::render_window_at`]):
    /// the same measurements, a fraction of the pixels.
    pub fn step_for(&mut self, cmd: [f64; 2], hint: Option<Pose>) -> PlantStep {
        self.steps += 1;
        let k = self.steps;
        match &mut self.source {
            Source::Sim {
                physics,
                camera_rng,
                clock,
            } => {
                let sim = physics.step(cmd);
                if clock.shutter(k) {
                    let image = if clock.burst_loss() {
                        None
                    } else {
                        let (pose, t) = (sim.truth.pose, sim.sensed.t);
                        match hint {
                            Some(h) => {
                                let spare = self.spare.take();
                                self.camera.render_window_at(pose, t, h, camera_rng, spare)
                            }
                            None => self.camera.render_at(pose, t, camera_rng),
                        }
                    };
                    match image {
                        Some(image) => clock.send(TimedFrame {
                            taken_step: k,
                            taken_t: sim.sensed.t,
                            image,
                        }),
                        None => clock.lose(),
                    }
                }
                let frames = clock.deliver(sim.sensed.t);
                PlantStep {
                    sim,
                    frames,
                    poses: Vec::new(),
                }
            }
            Source::Log(steps) => {
                let r = steps.next().unwrap_or(Recorded {
                    sensed: Sensed {
                        t: f64::NAN,
                        encoders: [0.0; 2],
                        effort: [0.0; 2],
                    },
                    command: [0.0; 2],
                    camera: None,
                    fault: false,
                });
                PlantStep {
                    sim: SimStep {
                        sensed: r.sensed,
                        truth: unknown_truth(r.fault),
                    },
                    frames: Vec::new(),
                    poses: r
                        .camera
                        .map(|measurement| TimedPose {
                            taken_step: k,
                            measurement,
                        })
                        .into_iter()
                        .collect(),
                }
            }
        }
    }

    /// Hand back a frame rendered by [`Plant::step_for`] that nothing reads any more: the
    /// next window is drawn into it (no new frame-sized buffer a step).
    pub fn recycle(&mut self, frame: image::RgbImage) {
        self.spare = Some(frame);
    }

    /// The camera: its model (calibration, which the robot knows) and the view renderer.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Frames lost so far (drops and bursts; a log's steps without a camera pose are not
    /// counted).
    pub fn frames_lost(&self) -> usize {
        match &self.source {
            Source::Sim { clock, .. } => clock.lost(),
            Source::Log(_) => 0,
        }
    }
}

/// A log knows no truth but its fault label: the pose and motion are NaN (so no
/// observability is claimed and pose errors are not scored).
fn unknown_truth(fault: bool) -> Truth {
    let nan = f64::NAN;
    Truth {
        pose: Pose::new(nan, nan, nan),
        velocity: [nan; 3],
        wheel_speeds: [nan; 2],
        fault_active: fault,
        on_slippery_floor: false,
        contacts: 0,
        in_contact: false,
        torques: [nan; 2],
        effort_delivered: [nan; 2],
    }
}

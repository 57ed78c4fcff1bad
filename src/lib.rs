//! # slipwatch
//!
//! A simulation harness for *exogenous fault detection* of a differential-drive
//! robot (Jawahar & Pinciroli, "Exogenous Fault Detection of Autonomous Mobile
//! Robots to Assist in Motion Planning"). A robot plans a route with a
//! Probabilistic Roadmap, tracks it, and is simulated by rapier2d on a floor
//! whose friction varies; an external top-down camera renders frames, and a
//! particle filter that knows only the kinematic model (paper Eq. 1), the wheel
//! encoders and those frames estimates the pose and flags the fault.
//!
//! Stages, in the order data flows through a control step:
//!
//! | module | role |
//! |---|---|
//! | [`scenario`] | schema, loading, validation, error messages |
//! | [`world`] | occupancy grid, map_server loader, friction field |
//! | [`model`] | analytic models: kinematics (Eq. 1), Lagrangian dynamics (Eq. 5–8) |
//! | [`sim`] | rapier2d world, wheels, motors, encoders, fault injection |
//! | [`plan`] | PRM / PRM*, roadmap search, smoothing, timed trajectory |
//! | [`control`] | trajectory tracking |
//! | [`camera`] | renderer and perception from pixels |
//! | [`filter`] | particle filter (Algorithm 1) |
//! | [`detect`] | fault detectors |
//! | [`diagnose`] | hypothesis bank: slip / actuator / encoder / external, which wheel |
//! | [`run`] | the step loop, recorder, summary, plots |
//! | [`viewer`] | `run.mcap` logs for Foxglove (camera, poses, particles, map, detector, events) |
//! | [`sweep`] | Monte-Carlo sweeps and scenario regression runner |
//! | [`shared_data`] | where the optional Nav2 test maps live (`../shared`, `$SLIPWATCH_SHARED`) |
//! | [`io`] | atomic file output shared by the stages that write files |

/// The slipwatch version, written into every `summary.json` (runs and sweeps).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

pub mod camera;
pub mod control;
pub mod detect;
pub mod diagnose;
pub mod filter;
pub mod io;
pub mod model;
pub mod plan;
pub mod replay;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod shared_data;
pub mod sim;
pub mod sweep;
pub mod viewer;
pub mod world;

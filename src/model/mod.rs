//! Analytic models of the differential-drive robot.
//!
//! [`kinematics`] is Eq. 1 (what the particle filter propagates with);
//! [`dynamics`] is the Lagrangian model Eq. 5–8 used to validate the
//! rapier2d simulation.

pub mod dynamics;
pub mod kinematics;

pub use dynamics::{DynParams, DynState, Dynamics};
pub use kinematics::{DiffDrive, Pose, arc, wrap_angle};

//! The robot's fixed lag: how it handles camera frames that arrive late and out of order.
//!
//! A frame taken at step j reaches the robot up to `L = ⌈(latency + latency_jitter) / dt⌉`
//! steps later. The robot's stages — perception, the particle filter (Eq. 1 prediction
//! and the camera update), the diagnosis bank and the detector — run *lagged* by L
//! steps: step j's encoders, commands and effort wait here until every frame taken at
//! step j has had time to arrive, and then go through the stages in order, with the
//! frame when it came. So every stage sees a strictly time-ordered stream, exactly the
//! one it would see from an ideal camera, and no stage's state needs to be rewound.
//!
//! Why lagged and not "keep a history and re-propagate" (the other classic answer to
//! out-of-sequence measurements): re-propagating the filter alone would leave the
//! detector, the CUSUMs and the diagnosis bank — and a plug-in or external detector,
//! whose state slipwatch cannot snapshot — having already consumed the wrong
//! innovations; rewinding all of them costs L re-runs of every stage per frame. The lag
//! costs detection time instead: at most L steps beyond the camera's own delay, which is
//! bounded by `latency + latency_jitter + dt`. The controller does not wait: it steers by
//! the lagged estimate propagated through the buffered wheel inputs (Eq. 1 without
//! noise), the robot's best present-time belief.
//!
//! With the default camera (no latency) L = 0 and every step goes straight through.

use super::plant::TimedPose;
use crate::camera::{Measurement, TimedFrame};
use crate::model::{DiffDrive, Pose};
use crate::sim::Sensed;
use std::collections::VecDeque;

/// One control step's readings, waiting for its frame.
pub(super) struct Pending {
    pub step: usize,
    pub command: [f64; 2],
    pub sensed: Sensed,
    /// The robot's belief when the step began (perception's search hint for its frame).
    pub hint: Pose,
    /// The frame taken at this step, once it has arrived.
    pub frame: Option<image::RgbImage>,
    /// The camera pose taken at this step, once it has arrived already measured (a log's).
    pub measured: Option<Measurement>,
}

/// Steps waiting out the camera's delay.
pub(super) struct FixedLag {
    lag: usize,
    pending: VecDeque<Pending>,
}

impl FixedLag {
    pub fn new(lag: usize) -> FixedLag {
        FixedLag {
            lag,
            pending: VecDeque::with_capacity(lag + 1),
        }
    }

    pub fn push(&mut self, p: Pending) {
        self.pending.push_back(p);
    }

    /// File an arrived frame with the step that took it.
    pub fn attach(&mut self, f: TimedFrame) {
        // A frame finds no step only across a re-seed, which drops the buffer: the lag
        // bounds every delay.
        if let Some(p) = self.pending.iter_mut().find(|p| p.step == f.taken_step) {
            p.frame = Some(f.image);
        }
    }

    /// File an arrived, already measured camera pose with the step that took it.
    pub fn attach_pose(&mut self, z: TimedPose) {
        if let Some(p) = self.pending.iter_mut().find(|p| p.step == z.taken_step) {
            p.measured = Some(z.measurement);
        }
    }

    /// The oldest step whose frames can no longer arrive, at step `k`.
    pub fn pop_ready(&mut self, k: usize) -> Option<Pending> {
        match self.pending.front() {
            Some(p) if p.step + self.lag <= k => self.pending.pop_front(),
            _ => None,
        }
    }

    /// `pose` (at the end of the last processed step) carried through the waiting steps'
    /// wheel inputs by Eq. 1: the present-time belief.
    pub fn predict(
        &self,
        robot: &DiffDrive,
        pose: Pose,
        dt: f64,
        u: impl Fn(&Pending) -> [f64; 2],
    ) -> Pose {
        self.pending
            .iter()
            .fold(pose, |p, s| robot.propagate(p, u(s), dt))
    }

    /// Forget the waiting steps (the filter was re-seeded at the present).
    pub fn clear(&mut self) {
        self.pending.clear();
    }
}

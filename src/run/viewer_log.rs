//! The Foxglove log of a run (`run.mcap`): every step, and the events, routes,
//! learned zones and the slip map (`/slip_map`) as they come.

use super::step_loop::{Stages, StepRecord};
use super::summary::EventKind;
use crate::plan::Plan;
use crate::scenario::Scenario;
use crate::viewer;
use crate::world::World;
use std::path::Path;

/// Steps between two `/slip_map` messages (besides one at each replan).
const SLIP_MAP_EVERY: usize = 100;

/// The Foxglove log of a run, written step by step.
pub(super) struct ViewerLog<'w> {
    log: viewer::AnyLog,
    world: &'w World,
    events_logged: usize,
    paths_logged: usize,
}

impl<'w> ViewerLog<'w> {
    pub(super) fn create(
        path: &Path,
        s: &Scenario,
        world: &'w World,
        plan: &Plan,
        stages: &Stages,
    ) -> Result<Self, String> {
        let scene = viewer::Scene {
            name: &s.name,
            seed: s.seed,
            world,
            path: &plan.path,
            camera: stages.plant.camera().model(),
            every: s.output.every.max(1),
            image: match s.output.mcap_image {
                crate::scenario::McapImage::Png => viewer::FrameCodec::Png,
                crate::scenario::McapImage::Jpeg => viewer::FrameCodec::Jpeg {
                    quality: s.output.mcap_jpeg_quality,
                },
            },
        };
        Ok(ViewerLog {
            log: viewer::AnyLog::create(
                path,
                &scene,
                s.output.mcap_profile == crate::scenario::McapProfile::Ros2,
            )
            .map_err(|e| e.to_string())?,
            world,
            events_logged: 0,
            paths_logged: 0,
        })
    }

    pub(super) fn step(&mut self, out: &StepRecord, stages: &Stages) -> Result<(), String> {
        let err = |e: viewer::LogError| e.to_string();
        let k = out.step;
        let particles = if self.log.logs_frame(k) {
            stages.filter.particles()
        } else {
            Vec::new()
        };
        let t = k as f64 * stages.s.dt;
        self.log
            .step(&viewer::StepView {
                step: k,
                t,
                true_pose: out.truth.pose,
                measured: out.measurement.map(|m| m.pose),
                estimate: out.estimate,
                particles: &particles,
                frame: out.frame.as_ref(),
                score: out.detector.score,
                threshold: stages.detector.threshold(),
                nis: out.filter.nis,
                n_eff: out.filter.n_eff,
                alarm: out.detector.alarm,
                fault_active: out.truth.faulty(),
            })
            .map_err(err)?;
        for e in &stages.events[self.events_logged..] {
            let level = match e.kind {
                EventKind::Detected => viewer::Level::Error,
                EventKind::Halted | EventKind::GaveUp => viewer::Level::Warning,
                _ => viewer::Level::Info,
            };
            self.log
                .event(&viewer::Event {
                    t: e.t,
                    kind: e.kind.as_str(),
                    level,
                    message: e.detail.clone(),
                })
                .map_err(err)?;
        }
        self.events_logged = stages.events.len();
        let replanned = stages.replanned.len() > self.paths_logged;
        // The slip map as it grows: at each replan and every SLIP_MAP_EVERY steps.
        if replanned || k.is_multiple_of(SLIP_MAP_EVERY) {
            let grid = stages
                .supervisor
                .slip_map()
                .to_grid(self.world.grid.bounds());
            self.log.slip_map(t, &grid).map_err(err)?;
        }
        if replanned {
            self.paths_logged = stages.replanned.len();
            if let Some(p) = stages.replanned.last() {
                self.log.path(t, p).map_err(err)?;
            }
            let mut w = self.world.clone();
            w.avoid.extend(
                stages
                    .supervisor
                    .zones()
                    .iter()
                    .enumerate()
                    .map(|(i, c)| super::replan::keep_out(i, c)),
            );
            self.log.zones(t, &w).map_err(err)?;
        }
        Ok(())
    }

    pub(super) fn finish(self) -> Result<viewer::LogStats, String> {
        self.log.finish().map_err(|e| e.to_string())
    }
}

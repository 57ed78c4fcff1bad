//! Writing a run's outputs: `summary.json`, `trace.csv`, the plots and the learned zones
//! (also as Nav2 keepout and speed masks).

use super::session::RunData;
use super::trace::TraceRow;
use crate::plan;
use crate::scenario::Scenario;
use crate::world::World;
use std::path::Path;

/// A progress bar counting `len` `unit`s, only when enabled and stderr is a terminal
/// (quiet in CI and pipes).
pub fn progress_bar(enabled: bool, len: u64, unit: &str) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let p = indicatif::ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit} {{per_sec}} ETA {{eta}}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        p.set_style(style);
    }
    Some(p)
}

/// The position of step `k` in the rows (1-based steps).
pub fn pose_at(rows: &[TraceRow], k: usize) -> Option<[f64; 2]> {
    rows.get(k.checked_sub(1)?)
        .map(|r| [r.true_pose[0], r.true_pose[1]])
}

/// Write every output of a run into `dir`.
pub fn write_outputs(
    dir: &Path,
    world: &World,
    s: &Scenario,
    data: &RunData,
) -> std::io::Result<()> {
    use super::{io, plots, trace};
    std::fs::create_dir_all(dir)?;
    let json = serde_json::to_string_pretty(&data.summary).map_err(std::io::Error::other)?;
    io::write_atomic(&dir.join("summary.json"), (json + "\n").as_bytes())?;
    io::write_atomic(&dir.join("trace.csv"), trace::to_csv(&data.rows).as_bytes())?;
    if !data.sensors.is_empty() {
        let csv = crate::replay::csv_log::to_csv(&data.sensors).map_err(std::io::Error::other)?;
        io::write_atomic(&dir.join("sensors.csv"), &csv)?;
    }
    let t: Vec<f64> = data.rows.iter().map(|r| r.t).collect();
    let err: Vec<f64> = data.rows.iter().map(|r| r.error).collect();
    let gap: Vec<Option<f64>> = data
        .rows
        .iter()
        .map(|r| r.meas.map(|m| (m[0] - r.est[0]).hypot(m[1] - r.est[1])))
        .collect();
    let score: Vec<f64> = data.rows.iter().map(|r| r.score).collect();
    let sm = &data.summary;
    let fault = sm.fault_onset_step.map(|o| {
        let end = sm.fault_end_step.unwrap_or(o);
        ((o - 1) as f64 * s.dt, end as f64 * s.dt)
    });
    plots::error_plot(
        &dir.join("error.png"),
        &plots::ErrorSeries {
            t: &t,
            error: &err,
            meas_gap: &gap,
            score: &score,
            threshold: data.threshold,
            detector: &data.detector,
            fault,
            detection_t: sm.detection.as_ref().map(|d| d.time_s),
        },
    )?;
    let truth: Vec<[f64; 2]> = data
        .rows
        .iter()
        .map(|r| [r.true_pose[0], r.true_pose[1]])
        .collect();
    let est: Vec<[f64; 2]> = data.rows.iter().map(|r| [r.est[0], r.est[1]]).collect();
    plots::trajectory_plot(
        &dir.join("trajectory.png"),
        world,
        &plots::TrajectorySeries {
            path: &data.plan.path,
            truth: &truth,
            estimate: &est,
            onset: sm.fault_onset_step.and_then(|k| pose_at(&data.rows, k)),
            detection: sm
                .detection
                .as_ref()
                .and_then(|d| pose_at(&data.rows, d.step)),
            goal: s.task.goal,
            replanned: &data.replanned,
            slip_cells: &data.slip_map.risk_view(),
            cell: data.slip_map.resolution(),
            title: format!(
                "{} (seed {}): planned path, true and estimated tracks",
                s.name, s.seed
            ),
        },
    )?;
    io::write_png(
        &dir.join("roadmap.png"),
        &plan::render_roadmap(world, &data.plan, s),
    )?;
    // The zone file is the slip map's view (one learner): written when it learned a
    // slippery cell.
    let learned = super::learn::learn(&data.slip_map);
    if !learned.is_empty() {
        let text = super::learn::zone_file(&s.name, &world.avoid, &learned);
        io::write_atomic(&dir.join("learned_zones.toml"), text.as_bytes())?;
        crate::world::nav2_mask::write_learned(dir, &world.grid, s.floor.friction, &text)?;
    }
    data.slip_map.write(dir, world.grid.bounds())
}

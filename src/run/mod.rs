//! The step loop, recorder, summary and plots (in progress).

pub mod io;
pub mod plots;
pub mod summary;
pub mod timing;
pub mod trace;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::LoadedScenario;
    use crate::world::World;

    #[test]
    fn plots_render() {
        let dir = tempfile::tempdir().unwrap();
        let keep = std::env::var_os("SLIPWATCH_KEEP_PLOTS").map(std::path::PathBuf::from);
        let dir_path = keep.unwrap_or_else(|| dir.path().to_path_buf());
        let t: Vec<f64> = (1..100).map(|k| k as f64 * 0.1).collect();
        let e: Vec<f64> = t
            .iter()
            .map(|t| 0.01 + if *t > 5.0 { *t - 5.0 } else { 0.0 })
            .collect();
        let g: Vec<Option<f64>> = e.iter().map(|&e| Some(e * 0.9)).collect();
        plots::error_plot(
            &dir_path.join("error.png"),
            &plots::ErrorSeries {
                t: &t,
                error: &e,
                meas_gap: &g,
                score: &e,
                threshold: 2.0,
                detector: "threshold",
                fault: Some((5.0, 7.0)),
                detection_t: Some(7.0),
            },
        )
        .unwrap();
        let w = World::build(&LoadedScenario::embedded_default()).unwrap();
        let path = [[1.0, 1.0], [17.0, 2.0], [18.0, 10.0]];
        plots::trajectory_plot(
            &dir_path.join("trajectory.png"),
            &w,
            &plots::TrajectorySeries {
                path: &path,
                truth: &path,
                estimate: &path,
                onset: Some([17.0, 2.0]),
                detection: None,
                goal: [18.0, 10.0],
                title: "test".into(),
            },
        )
        .unwrap();
        for f in ["error.png", "trajectory.png"] {
            let img = image::open(dir_path.join(f)).unwrap();
            assert!(img.width() > 500, "{f}");
        }
    }
}

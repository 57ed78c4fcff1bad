//! `grid.png`: detection rate, false-alarm rate and latency (median, p95) against
//! each `[sweep.grid]` parameter. With several keys, each panel shows the runs at
//! each value of its key pooled over the other keys (the marginal).

use super::stats::{GroupStats, RunRecord, SweepSummary};
use crate::run::{io, plots::register_font};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

fn err<E: std::fmt::Debug>(e: E) -> std::io::Error {
    std::io::Error::other(format!("plot: {e:?}"))
}

/// Per value of grid key `k` (in grid order): the value and the stats of its runs.
fn marginal(s: &SweepSummary, recs: &[RunRecord], k: usize) -> Vec<(String, GroupStats)> {
    let mut values: Vec<String> = Vec::new();
    for g in &s.grid {
        if let Some(v) = g.values.get(&s.meta.grid[k])
            && !values.contains(v)
        {
            values.push(v.clone());
        }
    }
    values
        .into_iter()
        .map(|v| {
            let at: Vec<&RunRecord> = recs
                .iter()
                .filter(|r| !r.failed() && r.grid.get(k) == Some(&v))
                .collect();
            let st = GroupStats::of(&at);
            (v, st)
        })
        .collect()
}

/// Draw `grid.png` for the grid of `s` from its records.
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One statistic of every grid value as a labelled line with dots (x = value index).
fn series(
    c: &mut Chart,
    m: &[(String, GroupStats)],
    name: &str,
    color: RGBAColor,
    get: fn(&GroupStats) -> Option<f64>,
) -> std::io::Result<()> {
    let pts: Vec<(f64, f64)> = m
        .iter()
        .enumerate()
        .filter_map(|(i, (_, g))| get(g).map(|v| (i as f64, v)))
        .collect();
    c.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
        .map_err(err)?
        .label(name)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color));
    c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
        .map_err(err)?;
    Ok(())
}

fn legend<'a, 'b: 'a>(c: &mut Chart<'a, 'b>) -> std::io::Result<()> {
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

pub fn grid_png(path: &Path, s: &SweepSummary, recs: &[RunRecord]) -> std::io::Result<()> {
    register_font();
    let keys = &s.meta.grid;
    let (w, row_h) = (1100u32, 380u32);
    let h = row_h * keys.len().max(1) as u32;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let rows = root.split_evenly((keys.len().max(1), 2));
        for (k, key) in keys.iter().enumerate() {
            let m = marginal(s, recs, k);
            let labels: Vec<String> = m.iter().map(|(v, _)| v.clone()).collect();
            let xr = -0.5..(m.len() as f64 - 0.5);
            let label = |x: &f64| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    labels.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            };
            // Rates.
            let mut c = ChartBuilder::on(&rows[2 * k])
                .caption(
                    format!("{}: rates vs {key}", s.meta.scenario),
                    ("sans-serif", 18),
                )
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(xr.clone(), 0.0..1.05)
                .map_err(err)?;
            c.configure_mesh()
                .x_labels(m.len().max(1))
                .x_label_formatter(&label)
                .x_desc(key.as_str())
                .y_desc("rate")
                .draw()
                .map_err(err)?;
            for (name, color, get) in [
                (
                    "detection rate",
                    BLUE.to_rgba(),
                    (|g: &GroupStats| g.detection_rate) as fn(&GroupStats) -> Option<f64>,
                ),
                ("false-alarm rate", RED.to_rgba(), |g: &GroupStats| {
                    g.false_alarm_rate
                }),
            ] {
                series(&mut c, &m, name, color, get)?;
            }
            legend(&mut c)?;
            // Latency.
            let ymax = m
                .iter()
                .filter_map(|(_, g)| g.latency_steps.p95)
                .fold(1.0, f64::max)
                * 1.15;
            let mut c = ChartBuilder::on(&rows[2 * k + 1])
                .caption(format!("latency vs {key}"), ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(xr, 0.0..ymax)
                .map_err(err)?;
            c.configure_mesh()
                .x_labels(m.len().max(1))
                .x_label_formatter(&label)
                .x_desc(key.as_str())
                .y_desc("latency [steps after onset]")
                .draw()
                .map_err(err)?;
            for (name, color, get) in [
                (
                    "median",
                    GREEN.mix(0.9),
                    (|g: &GroupStats| g.latency_steps.median) as fn(&GroupStats) -> Option<f64>,
                ),
                ("p95", MAGENTA.mix(0.9), |g: &GroupStats| {
                    g.latency_steps.p95
                }),
            ] {
                series(&mut c, &m, name, color, get)?;
            }
            legend(&mut c)?;
        }
        root.present().map_err(err)?;
    }
    io::write_png(
        path,
        &image::RgbImage::from_raw(w, h, buf).ok_or_else(|| err("buffer"))?,
    )
}

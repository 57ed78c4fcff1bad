//! The run's figures: `error.png` (paper Fig. 4/5) and `trajectory.png` (Fig. 6).
//!
//! Drawn with plotters into an RGB buffer (text with the bundled DejaVu font
//! through `ab_glyph`) and saved atomically with image 0.25.

use super::io::write_png;
use crate::world::World;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// plotters panics on text without a registered font: register ours once.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font is known-good; a failure here would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn plot_err<E: std::fmt::Debug>(e: E) -> std::io::Error {
    std::io::Error::other(format!("plot: {e:?}"))
}

/// Data of the error figure.
pub struct ErrorSeries<'a> {
    pub t: &'a [f64],
    /// |estimate − truth|, m.
    pub error: &'a [f64],
    /// |estimate − camera| where a measurement exists (the paper's detector quantity), m.
    pub meas_gap: &'a [Option<f64>],
    /// The detector's statistic and its threshold.
    pub score: &'a [f64],
    pub threshold: f64,
    pub detector: &'a str,
    /// Fault window \[s\].
    pub fault: Option<(f64, f64)>,
    pub detection_t: Option<f64>,
}

/// `error.png`: absolute state error vs time (top) and the detector statistic (bottom).
pub fn error_plot(path: &Path, d: &ErrorSeries) -> std::io::Result<()> {
    register_font();
    let (w, h) = (1000u32, 700u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, bottom) = root.split_vertically(400);
        let t_max =
            d.t.last()
                .copied()
                .unwrap_or(1.0)
                .max(d.t.first().copied().unwrap_or(0.0) + 0.1);
        let e_max = d
            .error
            .iter()
            .chain(d.meas_gap.iter().flatten())
            .fold(0.0f64, |a, &b| a.max(b))
            .max(0.05)
            * 1.1;
        // Log scales: nominal errors are sub-millimetre, faults reach metres.
        let e_floor = 1e-5;
        let clamp_e = |v: f64| v.max(e_floor);
        let mut c = ChartBuilder::on(&top)
            .caption(
                "Absolute state error vs time (log scale)",
                ("sans-serif", 22),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_max, (e_floor..e_max).log_scale())
            .map_err(plot_err)?;
        c.configure_mesh()
            .light_line_style(RGBColor(238, 238, 238))
            .x_desc("t [s]")
            .y_desc("error [m]")
            .draw()
            .map_err(plot_err)?;
        let shade = RGBColor(255, 200, 160).mix(0.5);
        if let Some((a, b)) = d.fault {
            c.draw_series(std::iter::once(Rectangle::new(
                [(a, e_floor), (b.min(t_max), e_max)],
                shade.filled(),
            )))
            .map_err(plot_err)?
            .label("fault active")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], shade.filled()));
        }
        c.draw_series(LineSeries::new(
            d.t.iter().copied().zip(d.error.iter().map(|&e| clamp_e(e))),
            BLUE.stroke_width(2),
        ))
        .map_err(plot_err)?
        .label("|estimate − truth|")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLUE.stroke_width(2)));
        let gap: Vec<(f64, f64)> =
            d.t.iter()
                .zip(d.meas_gap)
                .filter_map(|(&t, g)| g.map(|g| (t, clamp_e(g))))
                .collect();
        c.draw_series(LineSeries::new(gap, GREEN.mix(0.8)))
            .map_err(plot_err)?
            .label("|estimate − camera|")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], GREEN));
        if let Some(td) = d.detection_t {
            c.draw_series(LineSeries::new(
                vec![(td, e_floor), (td, e_max)],
                RED.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label("fault declared")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], RED.stroke_width(2)));
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;

        let s_max = d.score.iter().fold(d.threshold, |a, &b| a.max(b)).max(1e-6) * 2.0;
        let s_floor = (d.threshold * 1e-3).max(1e-9);
        let clamp_s = |v: f64| v.max(s_floor);
        let mut c = ChartBuilder::on(&bottom)
            .caption(
                format!("Detector statistic, log scale ({})", d.detector),
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(85)
            .build_cartesian_2d(0.0..t_max, (s_floor..s_max).log_scale())
            .map_err(plot_err)?;
        c.configure_mesh()
            .light_line_style(RGBColor(238, 238, 238))
            .x_desc("t [s]")
            .y_desc("score")
            .draw()
            .map_err(plot_err)?;
        if let Some((a, b)) = d.fault {
            c.draw_series(std::iter::once(Rectangle::new(
                [(a, s_floor), (b.min(t_max), s_max)],
                shade.filled(),
            )))
            .map_err(plot_err)?;
        }
        c.draw_series(LineSeries::new(
            d.t.iter().copied().zip(d.score.iter().map(|&v| clamp_s(v))),
            BLACK,
        ))
        .map_err(plot_err)?
        .label("score")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLACK));
        c.draw_series(LineSeries::new(
            vec![(0.0, d.threshold), (t_max, d.threshold)],
            RED.stroke_width(1),
        ))
        .map_err(plot_err)?
        .label("threshold")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], RED));
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| plot_err("buffer size"))?;
    write_png(path, &img)
}

/// Data of the trajectory figure.
pub struct TrajectorySeries<'a> {
    pub path: &'a [[f64; 2]],
    pub truth: &'a [[f64; 2]],
    pub estimate: &'a [[f64; 2]],
    pub onset: Option<[f64; 2]>,
    pub detection: Option<[f64; 2]>,
    pub goal: [f64; 2],
    pub title: String,
    /// Routes replanned during the run, in order.
    pub replanned: &'a [Vec<[f64; 2]>],
    /// The slip map's cells of risk at least [`super::slipmap::SOFT_RISK`] at the end:
    /// (centre, risk, learned slippery), each `cell` m square.
    pub slip_cells: &'a [([f64; 2], f64, bool)],
    pub cell: f64,
}

/// The map as an RGB raster at `px_per_m`, slip zones tinted (row 0 at the top).
pub fn map_raster(world: &World, px_per_m: f64) -> image::RgbImage {
    let b = world.grid.bounds();
    let w = ((b[2] - b[0]) * px_per_m).round().max(1.0) as u32;
    let h = ((b[3] - b[1]) * px_per_m).round().max(1.0) as u32;
    image::RgbImage::from_fn(w, h, |u, v| {
        let x = b[0] + (u as f64 + 0.5) / px_per_m;
        let y = b[3] - (v as f64 + 0.5) / px_per_m;
        match world
            .grid
            .world_to_cell(x, y)
            .map(|(i, j)| world.grid.cell(i, j))
        {
            Some(crate::world::Cell::Occupied) => image::Rgb([40, 40, 40]),
            Some(crate::world::Cell::Unknown) | None => image::Rgb([150, 150, 150]),
            Some(crate::world::Cell::Free) => {
                let mu = world.friction.mu(x, y, 0.0);
                if mu < world.friction.nominal {
                    let k = (1.0 - mu / world.friction.nominal).clamp(0.0, 1.0);
                    image::Rgb([(250.0 - 60.0 * k) as u8, (250.0 - 40.0 * k) as u8, 250])
                } else {
                    image::Rgb([250, 250, 250])
                }
            }
        }
    })
}

/// `trajectory.png`: map, planned path, true and estimated tracks, onset and detection.
pub fn trajectory_plot(path: &Path, world: &World, d: &TrajectorySeries) -> std::io::Result<()> {
    register_font();
    let b = world.grid.bounds();
    let px_per_m = (1200.0 / (b[2] - b[0]))
        .min(900.0 / (b[3] - b[1]))
        .clamp(2.0, 60.0);
    let map = map_raster(world, px_per_m);
    let (mw, mh) = map.dimensions();
    let (left, top, bottom) = (0u32, 40u32, 60u32);
    let (w, h) = (mw + left, mh + top + bottom);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    for v in 0..mh {
        for u in 0..mw {
            let p = map.get_pixel(u, v).0;
            let o = (((v + top) * w + u + left) * 3) as usize;
            buf[o..o + 3].copy_from_slice(&p);
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let to_px = |p: [f64; 2]| -> (i32, i32) {
            (
                (left as f64 + (p[0] - b[0]) * px_per_m).round() as i32,
                (top as f64 + (b[3] - p[1]) * px_per_m).round() as i32,
            )
        };
        root.draw_text(
            &d.title,
            &("sans-serif", 20).into_font().color(&BLACK),
            (8, 10),
        )
        .map_err(plot_err)?;
        let line = |pts: &[[f64; 2]], style: ShapeStyle| {
            PathElement::new(pts.iter().map(|&p| to_px(p)).collect::<Vec<_>>(), style)
        };
        // The slip map: cells kept out shaded by risk, those learned slippery outlined.
        for (c, risk, slippery) in d.slip_cells {
            let h = d.cell / 2.0;
            let (a, z) = (to_px([c[0] - h, c[1] + h]), to_px([c[0] + h, c[1] - h]));
            root.draw(&Rectangle::new(
                [a, z],
                RGBColor(230, 30, 30).mix(0.15 + 0.45 * risk).filled(),
            ))
            .map_err(plot_err)?;
            if *slippery {
                root.draw(&Rectangle::new([a, z], RGBColor(160, 0, 0).stroke_width(1)))
                    .map_err(plot_err)?;
            }
        }
        root.draw(&line(d.path, RGBColor(120, 120, 255).stroke_width(3)))
            .map_err(plot_err)?;
        for p in d.replanned {
            root.draw(&line(p, RGBColor(200, 0, 200).stroke_width(2)))
                .map_err(plot_err)?;
        }
        root.draw(&line(d.truth, BLACK.stroke_width(2)))
            .map_err(plot_err)?;
        root.draw(&line(d.estimate, RGBColor(0, 160, 0).stroke_width(1)))
            .map_err(plot_err)?;
        if let Some(first) = d.path.first() {
            root.draw(&Circle::new(to_px(*first), 6, GREEN.filled()))
                .map_err(plot_err)?;
        }
        root.draw(&Cross::new(to_px(d.goal), 8, BLUE.stroke_width(3)))
            .map_err(plot_err)?;
        if let Some(p) = d.onset {
            root.draw(&Circle::new(to_px(p), 7, RGBColor(255, 140, 0).filled()))
                .map_err(plot_err)?;
        }
        if let Some(p) = d.detection {
            root.draw(&Circle::new(to_px(p), 7, RED.filled()))
                .map_err(plot_err)?;
        }
        let legend = [
            ("planned path", RGBColor(120, 120, 255)),
            ("replanned", RGBColor(200, 0, 200)),
            ("slip map risk", RGBColor(240, 120, 120)),
            ("true track", BLACK),
            ("estimate", RGBColor(0, 160, 0)),
            ("fault onset", RGBColor(255, 140, 0)),
            ("fault declared", RED),
            ("slip zones: tinted blue", RGBColor(190, 210, 250)),
        ];
        let y = (h - bottom + 20) as i32;
        let mut x = 10;
        for (label, color) in legend {
            root.draw(&Rectangle::new([(x, y), (x + 16, y + 12)], color.filled()))
                .map_err(plot_err)?;
            root.draw_text(
                label,
                &("sans-serif", 15).into_font().color(&BLACK),
                (x + 22, y - 1),
            )
            .map_err(plot_err)?;
            x += 30 + 8 * label.len() as i32;
        }
        root.present().map_err(plot_err)?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| plot_err("buffer size"))?;
    write_png(path, &img)
}

/// Write `lines` of text in the top-left corner of `img` (on a pale box), for view frames.
pub fn caption(img: &mut image::RgbImage, lines: &[String]) -> std::io::Result<()> {
    register_font();
    let (w, h) = img.dimensions();
    let size = (h as f64 / 28.0).clamp(12.0, 22.0);
    let root = BitMapBackend::with_buffer(img.as_mut(), (w, h)).into_drawing_area();
    let longest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    let (bw, bh) = (
        (longest * size * 0.58 + 12.0) as i32,
        (lines.len() as f64 * size * 1.25 + 8.0) as i32,
    );
    let top = (h as f64 * 0.04).max(6.0) as i32;
    root.draw(&Rectangle::new(
        [(4, top), (4 + bw, top + bh)],
        WHITE.mix(0.8).filled(),
    ))
    .map_err(plot_err)?;
    for (i, l) in lines.iter().enumerate() {
        let y = top + 4 + (i as f64 * size * 1.25) as i32;
        root.draw_text(l, &("sans-serif", size).into_font().color(&BLACK), (10, y))
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)
}

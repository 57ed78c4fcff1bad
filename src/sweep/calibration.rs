//! Reliability of the diagnosis bank's `confidence`: does a verdict given at p come true a
//! fraction p of the time? Over a sweep's detected faults whose truth is known (injected
//! faults, floor zones, pushes) and whose verdict names a fault (an `unknown` verdict claims
//! nothing and is counted apart), verdicts are binned by confidence; each bin's accuracy is
//! set against its mean confidence (a reliability diagram, `calibration.png`), and the Brier
//! score `mean (p − right)²` sums calibration and sharpness in one number (lower is better,
//! 0 for sure and right). "Right" is the kind, and the wheel where the truth has one.

use super::stats::{SweepMeta, err};
use crate::run::plots::register_font;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Bins over [0.5, 1]: a verdict below 0.5 is `unknown` (the bank's `MIN_CONFIDENCE`).
pub const BINS: usize = 10;
const LO: f64 = 0.5;

/// One confidence bin.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct Bin {
    pub lo: f64,
    pub hi: f64,
    pub verdicts: usize,
    pub right: usize,
    /// Mean confidence and accuracy of its verdicts (`None` when empty).
    pub confidence: Option<f64>,
    pub accuracy: Option<f64>,
}

/// `calibration` in `summary.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct Calibration {
    /// Verdicts naming a fault, with a known truth.
    pub verdicts: usize,
    pub right: usize,
    /// Brier score of those verdicts (`None` without any).
    pub brier: Option<f64>,
    /// Verdicts at p ≥ 0.9, and how many of them were right.
    pub confident: usize,
    pub confident_right: usize,
    pub bins: Vec<Bin>,
}

impl Calibration {
    /// From (confidence, right) pairs.
    pub fn of(verdicts: impl IntoIterator<Item = (f64, bool)>) -> Self {
        let mut c = Calibration {
            bins: (0..BINS)
                .map(|i| Bin {
                    lo: LO + (1.0 - LO) * i as f64 / BINS as f64,
                    hi: LO + (1.0 - LO) * (i + 1) as f64 / BINS as f64,
                    ..Bin::default()
                })
                .collect(),
            ..Calibration::default()
        };
        let (mut sq, mut sum_p) = (0.0, vec![0.0; BINS]);
        for (p, right) in verdicts {
            if !p.is_finite() {
                continue;
            }
            c.verdicts += 1;
            c.right += right as usize;
            sq += (p - f64::from(u8::from(right))).powi(2);
            if p >= 0.9 {
                c.confident += 1;
                c.confident_right += right as usize;
            }
            let i = (((p - LO) / (1.0 - LO) * BINS as f64).floor().max(0.0) as usize).min(BINS - 1);
            c.bins[i].verdicts += 1;
            c.bins[i].right += right as usize;
            sum_p[i] += p;
        }
        for (b, s) in c.bins.iter_mut().zip(sum_p) {
            if b.verdicts > 0 {
                b.confidence = Some(s / b.verdicts as f64);
                b.accuracy = Some(b.right as f64 / b.verdicts as f64);
            }
        }
        c.brier = (c.verdicts > 0).then(|| sq / c.verdicts as f64);
        c
    }

    /// One line of the sweep's text summary (empty without verdicts).
    pub fn text(&self) -> String {
        let Some(brier) = self.brier else {
            return String::new();
        };
        let pct = |a: usize, b: usize| {
            if b == 0 {
                "-".to_string()
            } else {
                format!("{:.1} %", 100.0 * a as f64 / b as f64)
            }
        };
        format!(
            "  confidence Brier score {brier:.4} over {} verdicts; at p >= 0.9: {} of them, right {}\n",
            self.verdicts,
            pct(self.confident, self.verdicts),
            pct(self.confident_right, self.confident)
        )
    }
}

/// The reliability diagram: accuracy against mean confidence per bin (the diagonal is
/// perfect calibration), with each bin's count; the bins' sizes as bars below.
pub fn calibration_png(path: &Path, c: &Calibration, meta: &SweepMeta) -> std::io::Result<()> {
    register_font();
    let (w, h) = (700u32, 640u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (top, bottom) = root.split_vertically(480);
        let brier = c.brier.map_or("-".into(), |b| format!("{b:.4}"));
        let mut ch = ChartBuilder::on(&top)
            .caption(
                format!(
                    "Diagnosis reliability, {} ({} verdicts, Brier {brier})",
                    meta.scenario, c.verdicts
                ),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(LO..1.0, 0.0..1.02)
            .map_err(err)?;
        ch.configure_mesh()
            .x_desc("confidence")
            .y_desc("fraction right")
            .draw()
            .map_err(err)?;
        ch.draw_series(LineSeries::new(vec![(LO, LO), (1.0, 1.0)], BLACK.mix(0.4)))
            .map_err(err)?;
        let pts: Vec<(f64, f64, usize)> = c
            .bins
            .iter()
            .filter_map(|b| Some((b.confidence?, b.accuracy?, b.verdicts)))
            .collect();
        ch.draw_series(LineSeries::new(
            pts.iter().map(|p| (p.0, p.1)),
            RED.stroke_width(2),
        ))
        .map_err(err)?;
        ch.draw_series(pts.iter().map(|p| {
            EmptyElement::at((p.0, p.1))
                + Circle::new((0, 0), 4, RED.filled())
                + Text::new(p.2.to_string(), (6, -14), ("sans-serif", 12).into_font())
        }))
        .map_err(err)?;
        let most = c.bins.iter().map(|b| b.verdicts).max().unwrap_or(0).max(1) as f64;
        let mut hist = ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(LO..1.0, 0.0..most * 1.1)
            .map_err(err)?;
        hist.configure_mesh()
            .y_desc("verdicts")
            .draw()
            .map_err(err)?;
        hist.draw_series(c.bins.iter().map(|b| {
            Rectangle::new(
                [(b.lo + 0.003, 0.0), (b.hi - 0.003, b.verdicts as f64)],
                BLUE.mix(0.6).filled(),
            )
        }))
        .map_err(err)?;
        root.present().map_err(err)?;
    }
    crate::run::io::write_png(
        path,
        &image::RgbImage::from_raw(w, h, buf).ok_or_else(|| err("buffer"))?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_brier_and_the_confident_share() {
        let c = Calibration::of([(0.95, true), (0.95, false), (1.0, true), (0.52, false)]);
        assert_eq!(
            (c.verdicts, c.right, c.confident, c.confident_right),
            (4, 2, 3, 2)
        );
        let brier = (0.05f64.powi(2) + 0.95f64.powi(2) + 0.0 + 0.52f64.powi(2)) / 4.0;
        assert!((c.brier.unwrap() - brier).abs() < 1e-12);
        assert_eq!(c.bins[9].verdicts, 3);
        assert_eq!(c.bins[0].verdicts, 1);
        assert_eq!(c.bins[9].accuracy, Some(2.0 / 3.0));
        assert!(Calibration::of([]).brier.is_none());
    }
}

//! Fault labels of a log: what really went wrong and when, so a replay can be scored.
//!
//! A label file (`--labels FILE`, docs/FORMATS.md) is a CSV of fault intervals, one a
//! row, with the header `start,end,kind,wheel`: `start` and `end` in seconds on the log's
//! clock (the `t` column, the `header.stamp` of the wheel messages), the window
//! `[start, end)`; `kind` one of `slip`, `actuator`, `encoder`, `push`; `wheel` one of
//! `left`, `right`, `both` (empty or absent: `both`). A label file with no rows says the
//! log is fault-free, so every alarm in it is scored as a false alarm.
//!
//! A step is labelled faulty when a window overlaps the time it spans, from the
//! previous row's time to its own `[t_prev, t)` (the first row spans `[t − dt, t)`):
//! the simulator's own rule for a run's `fault_active` (a fault that starts within a
//! step shapes that step's encoder reading), so the labels of a run's own faults mark
//! exactly the steps the run counted as faulty.

use crate::run::plant::Recorded;
use crate::scenario::{FaultKind, FaultSpec, WheelSel};
use crate::sim::ResolvedFault;
use std::path::Path;

/// One labelled fault interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Label {
    pub start: f64,
    pub end: f64,
    pub kind: FaultKind,
    #[serde(default)]
    pub wheel: WheelSel,
}

/// The columns of a label file, in the order they are written.
const COLUMNS: [&str; 4] = ["start", "end", "kind", "wheel"];

/// Read a label file; errors name the file, the line and the column.
pub fn read(path: &Path) -> Result<Vec<Label>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse(path, &bytes)
}

/// Parse a label file's bytes (`path` names it in errors).
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Vec<Label>, String> {
    let file = path.display();
    let mut rd = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let header = rd
        .headers()
        .map_err(|e| format!("{file}: line 1: {e}"))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| {
            format!(
                "{file}: line 1: missing column `{name}` (a label file's header is `{}`)",
                COLUMNS.join(",")
            )
        })
    };
    let (start, end, kind) = (need("start")?, need("end")?, need("kind")?);
    let wheel = col("wheel");
    let mut out = Vec::new();
    for rec in rd.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            format!("{file}: line {line}: {e}")
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let at = |name: &str| format!("{file}: line {line}, column `{name}`");
        let time = |i: usize, name: &str| -> Result<f64, String> {
            let text = rec.get(i).unwrap_or("");
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(format!("{}: {text} is not a finite time", at(name))),
                Err(_) => Err(format!("{}: {text:?} is not a time in seconds", at(name))),
            }
        };
        let (t0, t1) = (time(start, "start")?, time(end, "end")?);
        if t1 <= t0 {
            return Err(format!(
                "{}: {t1} is not after start {t0} (a window is [start, end))",
                at("end")
            ));
        }
        let word = |i: Option<usize>| i.and_then(|i| rec.get(i)).unwrap_or("");
        let kind = match word(Some(kind)) {
            "slip" => FaultKind::Slip,
            "actuator" => FaultKind::Actuator,
            "encoder" => FaultKind::Encoder,
            "push" => FaultKind::Push,
            other => {
                return Err(format!(
                    "{}: {other:?} is not a fault kind (slip, actuator, encoder, push)",
                    at("kind")
                ));
            }
        };
        let wheel = match word(wheel) {
            "" | "both" => WheelSel::Both,
            "left" => WheelSel::Left,
            "right" => WheelSel::Right,
            other => {
                return Err(format!(
                    "{}: {other:?} is not a wheel (left, right, both)",
                    at("wheel")
                ));
            }
        };
        out.push(Label {
            start: t0,
            end: t1,
            kind,
            wheel,
        });
    }
    Ok(out)
}

/// `labels` as a label file's text.
pub fn to_csv(labels: &[Label]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for l in labels {
        w.serialize(l).map_err(|e| e.to_string())?;
    }
    if labels.is_empty() {
        w.write_record(COLUMNS).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// The labels of a run's resolved faults (what a run's `summary.json` lists).
pub fn of_faults(faults: &[crate::run::summary::FaultRecord]) -> Result<Vec<Label>, String> {
    let word = |w: &str| serde_json::Value::String(w.to_string());
    faults
        .iter()
        .map(|f| {
            let bad = |e: serde_json::Error| format!("fault {}/{}: {e}", f.kind, f.wheel);
            Ok(Label {
                start: f.start_s,
                end: f.end_s,
                kind: serde_json::from_value(word(&f.kind)).map_err(bad)?,
                wheel: serde_json::from_value(word(&f.wheel)).map_err(bad)?,
            })
        })
        .collect()
}

/// Mark the steps of `log` that `labels` cover (replacing any `fault` column).
pub fn apply(log: &mut [Recorded], labels: &[Label], dt: f64) {
    let mut t0 = log.first().map_or(0.0, |r| r.sensed.t - dt);
    for r in log.iter_mut() {
        let t1 = r.sensed.t;
        r.fault = labels.iter().any(|l| l.start < t1 && t0 < l.end);
        t0 = t1;
    }
}

/// A label as the scenario's fault table would write it (for the sweep's records).
pub fn spec(l: &Label) -> FaultSpec {
    FaultSpec::fixed(l.kind, l.wheel, l.start, l.end - l.start)
}

/// The labels as the resolved faults a run's summary lists (`faults` of `summary.json`).
pub fn resolved(s: &crate::scenario::Scenario, labels: &[Label]) -> Vec<ResolvedFault> {
    let mut s = s.clone();
    s.faults = labels.iter().map(spec).collect();
    let mut faults = crate::sim::resolve_faults(&s);
    // The window as labelled, bit for bit (start + duration may round).
    for (f, l) in faults.iter_mut().zip(labels) {
        (f.start, f.end) = (l.start, l.end);
    }
    faults
}

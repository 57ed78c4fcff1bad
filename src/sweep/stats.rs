//! Per-run records of a sweep, their CSV form, and the statistics over them.
//!
//! `runs.csv` is [`RunRecord`] written and read by serde through the `csv` crate: its
//! fields are the fixed columns ([`csv_header`]), then one column per `[sweep.grid]` key. A run that could not
//! complete (e.g. no path) has `status = failed`; it is counted in `failed` and
//! left out of every rate, latency and error statistic, so it can never count as
//! detected or as a clean run.

use crate::run::{RunData, io, plots::register_font, timing};
use crate::scenario::FaultSpec;
use crate::scenario::TimeSpec;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One run of a sweep, reduced to what the statistics need; also one line of `runs.csv`.
///
/// The fields in their order are the columns (the header is their names, see
/// [`csv_header`]); the `csv` crate writes and reads them. Flags are written `0`/`1`, absent
/// values as empty fields, and numbers as Rust prints them (shortest text that parses back
/// to the same value).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub index: u64,
    pub seed: u64,
    /// slip | actuator | encoder | none.
    pub fault: String,
    pub wheel: String,
    /// The diagnosis bank's verdict (`detection.diagnosis`); empty when undetected.
    pub diagnosis_kind: String,
    pub diagnosis_wheel: String,
    /// The verdict's `confidence` (its posterior given a fault); empty when undetected.
    #[serde(with = "opt_num")]
    pub diagnosis_confidence: Option<f64>,
    /// What the alarm answered, from ground truth: `fault` (the injected `[[fault]]` had
    /// started), `floor` (no injected fault had acted yet, so a slippery floor zone made the
    /// onset), empty without a detected onset. A fast robot can reach a spill before its
    /// drawn fault starts; its diagnosis is then scored as the floor's, not the fault's.
    pub alarm_cause: String,
    #[serde(with = "opt_num")]
    pub fault_start: Option<f64>,
    #[serde(with = "opt_num")]
    pub fault_duration: Option<f64>,
    pub onset: Option<usize>,
    pub observable: Option<usize>,
    pub detection: Option<usize>,
    pub latency: Option<i64>,
    pub latency_observable: Option<i64>,
    #[serde(with = "bit")]
    pub false_alarm: bool,
    #[serde(with = "bit")]
    pub missed: bool,
    #[serde(with = "num")]
    pub mean_error: f64,
    /// Highest detector score before onset (whole run without onset): for the ROC.
    #[serde(with = "num")]
    pub max_score_nominal: f64,
    /// Highest score from onset to the end of the window plus 2 s.
    #[serde(with = "opt_num")]
    pub max_score_fault: Option<f64>,
    /// The whole loop: goal reached, wall contacts, routes replanned.
    #[serde(with = "bit")]
    pub goal_reached: bool,
    pub collisions: u64,
    pub replans: usize,
    /// With `[sweep] zones`: whether a route around the drawn zones existed.
    #[serde(with = "opt_bit")]
    pub route_around: Option<bool>,
    /// Re-locking (`run::timing::recovery`): over every fault window that ended (or was
    /// cut by a stop), the most steps until the estimate was back within 1 cm of the truth
    /// for good (`None`: no window ended, or none came back) ...
    pub recovery_steps: Option<usize>,
    /// ... how many such windows there were, and how many were not back within 5 steps
    /// (never back included).
    pub recovery_windows: usize,
    pub recovery_late: usize,
    /// Wall contacts by cause (`run::timing::contacts`): starting inside a fault window
    /// (a slide), outside one with the estimate more than 1 cm off (stale estimate), and
    /// the rest.
    pub slide_contacts: usize,
    pub stale_contacts: usize,
    pub other_contacts: usize,
    /// Closest approach of the chassis to a wall over the steps outside every fault window
    /// (see [`min_wall_distance`]), m; `None` when every step was in one.
    #[serde(with = "opt_num")]
    pub min_wall_distance: Option<f64>,
    /// Why the run could not complete; `None` for a run that did. Two columns: `status`
    /// (`ok` | `failed`) and `error` (the message, on one line).
    #[serde(with = "status_error")]
    pub error: Option<String>,
    /// Its `[sweep.grid]` values (TOML text), in the order of the grid keys: the columns
    /// after the fixed ones. A sweep without a grid has no such columns, hence `default`.
    #[serde(default)]
    pub grid: Vec<String>,
}

/// Wall distances beyond this are not resolved (the search radius), m.
pub const WALL_DISTANCE_MAX: f64 = 1.0;

/// The closest the chassis (a disc of `radius`) came to a wall of `world` over the steps
/// of `rows` outside every fault window (`fault_active`: a `[[fault]]` acting or a wheel
/// on a slippery zone, as [`timing::recovery`] counts windows), from the true pose;
/// capped at [`WALL_DISTANCE_MAX`]. Negative: the disc overlapped a wall cell.
pub fn min_wall_distance(
    rows: &[crate::run::trace::TraceRow],
    world: &crate::world::World,
    radius: f64,
) -> Option<f64> {
    rows.iter()
        .filter(|r| !r.fault_active)
        .map(|r| {
            world.clearance(r.true_pose[0], r.true_pose[1], WALL_DISTANCE_MAX + radius) - radius
        })
        .reduce(f64::min)
}

/// `fault` of a replayed log whose labels say when but not what (a `fault` column).
pub const UNKNOWN_FAULT: &str = "unknown";
/// `fault` of a replayed log without labels.
pub const UNLABELLED: &str = "unlabelled";

/// The header of `runs.csv` for a grid over `keys`: [`RunRecord`]'s field names (its
/// `error` field is the two columns `status` and `error`), then the grid keys.
pub fn csv_header(keys: &[String]) -> Vec<String> {
    field_names::<RunRecord>()
        .iter()
        .flat_map(|&f| match f {
            "error" => vec!["status", "error"],
            "grid" => vec![],
            f => vec![f],
        })
        .map(str::to_string)
        .chain(keys.iter().cloned())
        .collect()
}

/// One CSV record (with its line end) of `fields`.
pub fn csv_line<S: AsRef<[u8]>>(fields: &[S]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing into memory cannot fail.
    let _ = w.write_record(fields);
    w.into_inner().unwrap_or_default()
}

/// The field names of a struct, as serde's derive lists them (the order of the columns).
fn field_names<'de, T: Deserialize<'de>>() -> &'static [&'static str] {
    use serde::de::{self, Visitor};
    /// A deserializer that only notes the fields it is asked for, then gives up.
    struct Names<'a>(&'a mut &'static [&'static str]);
    impl<'de> de::Deserializer<'de> for Names<'_> {
        type Error = de::value::Error;
        fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(de::Error::custom("field names only"))
        }
        fn deserialize_struct<V: Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            v: V,
        ) -> Result<V::Value, Self::Error> {
            *self.0 = fields;
            self.deserialize_any(v)
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
            byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map enum
            identifier ignored_any
        }
    }
    let mut names: &'static [&'static str] = &[];
    let _ = T::deserialize(Names(&mut names));
    names
}

/// `0`/`1` for a flag (the columns predate serde's `true`/`false`).
mod bit {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(v: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(u8::from(*v))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        match u8::deserialize(d)? {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(D::Error::custom(format!("bad value `{v}` (0 or 1)"))),
        }
    }
}

/// [`bit`] for an optional flag; absent is an empty field.
mod opt_bit {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(v: &Option<bool>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(b) => s.serialize_some(&u8::from(*b)),
            None => s.serialize_none(),
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
        match Option::<u8>::deserialize(d)? {
            None => Ok(None),
            Some(0) => Ok(Some(false)),
            Some(1) => Ok(Some(true)),
            Some(v) => Err(D::Error::custom(format!("bad value `{v}` (0 or 1)"))),
        }
    }
}

/// A number as Rust prints it (`0`, `0.0123`, `100000`), the text `runs.csv` has always
/// had; the `csv` crate's own float text (`0.0`, `1e5`) would parse to the same values but
/// change the bytes of existing folders a resumed sweep appends to.
mod num {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(v)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        f64::deserialize(d)
    }
}

/// [`num`] for an optional number; absent is an empty field.
mod opt_num {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => s.serialize_some(&x.to_string()),
            None => s.serialize_none(),
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Option::<f64>::deserialize(d)
    }
}

/// A run's outcome as the two columns `status` (`ok` | `failed`) and `error`; the message
/// is kept on one line, so a resumed sweep can cut a torn last line.
mod status_error {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(v: &Option<String>, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(2)?;
        match v {
            Some(e) => {
                t.serialize_element("failed")?;
                t.serialize_element(&e.replace(['\n', '\r'], " "))?;
            }
            None => {
                t.serialize_element("ok")?;
                t.serialize_element("")?;
            }
        }
        t.end()
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<String>, D::Error> {
        let (status, error) = <(String, String)>::deserialize(d)?;
        match status.as_str() {
            "ok" => Ok(None),
            "failed" => Ok(Some(error)),
            _ => Err(D::Error::custom(format!("status: bad value `{status}`"))),
        }
    }
}

impl RunRecord {
    pub fn new(index: u64, seed: u64, fault: Option<&FaultSpec>) -> Self {
        let time = |t: TimeSpec| match t {
            TimeSpec::Fixed(v) => Some(v),
            TimeSpec::Random => None,
        };
        Self {
            index,
            seed,
            fault: fault.map_or("none".into(), |f| f.kind.as_str().into()),
            wheel: fault.map_or(String::new(), |f| f.wheel.as_str().into()),
            diagnosis_kind: String::new(),
            diagnosis_wheel: String::new(),
            diagnosis_confidence: None,
            alarm_cause: String::new(),
            fault_start: fault.and_then(|f| time(f.start)),
            fault_duration: fault.and_then(|f| time(f.duration)),
            onset: None,
            observable: None,
            detection: None,
            latency: None,
            latency_observable: None,
            false_alarm: false,
            missed: false,
            mean_error: 0.0,
            max_score_nominal: 0.0,
            max_score_fault: None,
            error: None,
            grid: Vec::new(),
            goal_reached: false,
            collisions: 0,
            replans: 0,
            route_around: None,
            recovery_steps: None,
            recovery_windows: 0,
            recovery_late: 0,
            slide_contacts: 0,
            stale_contacts: 0,
            other_contacts: 0,
            min_wall_distance: None,
        }
    }

    /// Whether the run could not complete.
    pub fn failed(&self) -> bool {
        self.error.is_some()
    }

    /// Fill in what run `d` of scenario `sc` on `world` (with its drawn zones) gave.
    pub fn fill(
        &mut self,
        d: &RunData,
        sc: &crate::scenario::Scenario,
        world: &crate::world::World,
    ) {
        let dt = sc.dt;
        self.min_wall_distance = min_wall_distance(&d.rows, world, sc.robot.radius);
        let s = &d.summary;
        self.onset = s.fault_onset_step;
        self.observable = s.observable_step;
        self.detection = s.detection.as_ref().map(|x| x.step);
        self.latency = s.detection.as_ref().and_then(|x| x.latency_steps);
        self.latency_observable = s
            .detection
            .as_ref()
            .and_then(|x| x.latency_observable_steps);
        self.false_alarm = s.false_alarm;
        self.missed = s.missed;
        self.alarm_cause = self.cause_of_alarm(dt).into();
        if let Some(g) = s.detection.as_ref().and_then(|x| x.diagnosis.as_ref()) {
            self.diagnosis_kind = g.kind.as_str().into();
            self.diagnosis_wheel = g.wheel.map_or(String::new(), |w| w.as_str().into());
            self.diagnosis_confidence = Some(g.confidence);
        }
        self.goal_reached = s.goal_reached;
        self.collisions = s.collisions;
        self.replans = s.replans;
        let rec = timing::recovery(&d.rows, d.stopped_at);
        self.recovery_steps = rec.worst_steps;
        self.recovery_windows = rec.windows;
        self.recovery_late = rec.late;
        let c = timing::contacts(&d.rows);
        self.slide_contacts = c.slide;
        self.stale_contacts = c.stale;
        self.other_contacts = c.other;
        self.mean_error = s.error.mean_nominal_m;
        let nominal_end = s.fault_onset_step.map_or(d.rows.len(), |k| k - 1);
        self.max_score_nominal = d.rows[..nominal_end.min(d.rows.len())]
            .iter()
            .map(|r| r.score)
            .fold(0.0, f64::max);
        self.max_score_fault = s.fault_onset_step.map(|k| {
            let end = s.fault_end_step.unwrap_or(k) + (timing::GRACE_S / dt).round() as usize;
            d.rows
                .iter()
                .filter(|r| r.step >= k && r.step <= end)
                .map(|r| r.score)
                .fold(0.0, f64::max)
        });
    }

    /// [`RunRecord::alarm_cause`] from the run's timing (ground truth).
    fn cause_of_alarm(&self, dt: f64) -> &'static str {
        match (self.detection, self.onset) {
            (Some(k), Some(_)) if !self.false_alarm => {
                // Step k's decision is made at k·dt; the fault acted in it if it began before.
                let acted =
                    self.fault != "none" && self.fault_start.is_none_or(|t0| t0 < k as f64 * dt);
                if acted { "fault" } else { "floor" }
            }
            _ => "",
        }
    }

    /// A floor zone, not the injected fault (which had not started), raised the alarm.
    pub fn floor_first(&self) -> bool {
        self.fault != "none" && self.alarm_cause == "floor"
    }

    /// Whether the diagnosis named the fault (its kind, and its wheel where known), as the
    /// sweep's diagnosis statistics score it; `None` when undetected or nothing is known
    /// to score it against.
    pub fn diagnosis_right(&self) -> Option<bool> {
        if !self.detected() {
            return None;
        }
        let (kind, wheel) = injected(self)?;
        Some(self.diagnosis_kind == kind && wheel.is_none_or(|w| self.diagnosis_wheel == w))
    }

    pub fn detected(&self) -> bool {
        !self.failed()
            && self.detection.is_some()
            && !self.false_alarm
            && self.onset.is_some()
            && !self.missed
    }

    /// Its `runs.csv` line (with its line end), in the order of [`csv_header`].
    pub fn csv_row(&self) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        // Into memory, and every field is a scalar: this cannot fail.
        let _ = w.serialize(self);
        w.into_inner().unwrap_or_default()
    }

    /// Its `runs.csv` fields, in the order of [`csv_header`].
    pub fn csv_fields(&self) -> Vec<String> {
        let row = self.csv_row();
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(row.as_slice());
        r.records()
            .next()
            .and_then(Result::ok)
            .map_or_else(Vec::new, |rec| rec.iter().map(str::to_string).collect())
    }
}

/// Parse `runs.csv` text: the grid keys of its header and the records.
pub fn parse_csv(text: &str) -> Result<(Vec<String>, Vec<RunRecord>), String> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(text.as_bytes());
    let header: Vec<String> = r
        .headers()
        .map_err(|e| format!("line 1: {e}"))?
        .iter()
        .map(str::to_string)
        .collect();
    let fixed = csv_header(&[]);
    if header.len() < fixed.len() || header[..fixed.len()] != *fixed {
        return Err("not a slipwatch runs.csv (header differs)".into());
    }
    let keys = header[fixed.len()..].to_vec();
    let mut out = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| e.to_string())?;
        let n = rec.position().map_or(0, |p| p.line());
        if rec.len() != header.len() {
            return Err(format!(
                "line {n}: expected {} fields, got {}",
                header.len(),
                rec.len()
            ));
        }
        // By position: the header was checked above, and the grid values are the rest.
        let run: RunRecord = rec.deserialize(None).map_err(|e| match e.kind() {
            csv::ErrorKind::Deserialize { err, .. } => {
                let col = err.field().and_then(|i| header.get(i as usize));
                match col {
                    Some(c) => format!("line {n}: {c}: {}", err.kind()),
                    None => format!("line {n}: {}", err.kind()),
                }
            }
            _ => format!("line {n}: {e}"),
        })?;
        out.push(run);
    }
    Ok((keys, out))
}

/// Mean, median and 95th percentile.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct Dist {
    pub n: usize,
    pub mean: Option<f64>,
    pub median: Option<f64>,
    pub p95: Option<f64>,
}

impl Dist {
    pub fn of(values: &[f64]) -> Dist {
        if values.is_empty() {
            return Dist::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            // Linear interpolation between closest ranks.
            let x = p * (v.len() - 1) as f64;
            let (i, f) = (x.floor() as usize, x - x.floor());
            if i + 1 < v.len() {
                v[i] + f * (v[i + 1] - v[i])
            } else {
                v[i]
            }
        };
        Dist {
            n: v.len(),
            mean: Some(v.iter().sum::<f64>() / v.len() as f64),
            median: Some(q(0.5)),
            p95: Some(q(0.95)),
        }
    }
}

/// Rates and latencies over a group of runs.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct GroupStats {
    pub runs: usize,
    /// Runs in which a fault (or slippery floor) actually started.
    pub with_onset: usize,
    pub observable: usize,
    pub detected: usize,
    pub false_alarms: usize,
    pub missed: usize,
    /// Observable faults that were not detected.
    pub missed_observable: usize,
    pub detection_rate: Option<f64>,
    pub false_alarm_rate: Option<f64>,
    pub missed_rate: Option<f64>,
    pub latency_steps: Dist,
    pub latency_observable_steps: Dist,
    pub mean_nominal_error_m: Option<f64>,
    /// The whole loop: runs that reached the goal, over all runs and over the runs
    /// where a route around the drawn `[sweep] zones` existed.
    #[serde(default)]
    pub goal_reached: usize,
    #[serde(default)]
    pub goal_reached_rate: Option<f64>,
    #[serde(default)]
    pub route_around: usize,
    #[serde(default)]
    pub goal_reached_rate_route_around: Option<f64>,
    /// Runs with any wall contact, and routes replanned in all.
    #[serde(default)]
    pub runs_with_collisions: usize,
    #[serde(default)]
    pub replans: usize,
    /// Re-locking: runs with a fault window that ended, and of those the runs where the
    /// estimate was back within 1 cm within 5 steps after every one; runs with a
    /// stale-estimate wall contact, and with a slide into a wall.
    #[serde(default)]
    pub runs_with_windows: usize,
    #[serde(default)]
    pub relocked_in_time: usize,
    #[serde(default)]
    pub runs_with_stale_contacts: usize,
    #[serde(default)]
    pub runs_with_slides: usize,
    /// The least `min_wall_distance` of the runs, m (`null` without one), and the runs
    /// whose chassis came within [`WALL_GAP_BOUND`] of a wall outside a fault window.
    #[serde(default)]
    pub min_wall_distance: Option<f64>,
    #[serde(default)]
    pub runs_below_wall_gap: usize,
}

/// The least gap to a wall a route driven with its clearance keeps outside a slide, m
/// (of the default 5 cm clearance; the rest is the tracking bound).
pub const WALL_GAP_BOUND: f64 = 0.02;

fn ratio(a: usize, b: usize) -> Option<f64> {
    (b > 0).then(|| a as f64 / b as f64)
}

impl GroupStats {
    pub(crate) fn of(recs: &[&RunRecord]) -> GroupStats {
        let with_onset = recs.iter().filter(|r| r.onset.is_some()).count();
        let detected = recs.iter().filter(|r| r.detected()).count();
        let false_alarms = recs.iter().filter(|r| r.false_alarm).count();
        let missed = recs.iter().filter(|r| r.missed).count();
        let lat: Vec<f64> = recs
            .iter()
            .filter(|r| r.detected())
            .filter_map(|r| r.latency)
            .map(|l| l as f64)
            .collect();
        let lat_o: Vec<f64> = recs
            .iter()
            .filter(|r| r.detected())
            .filter_map(|r| r.latency_observable)
            .map(|l| l as f64)
            .collect();
        let around: Vec<&&RunRecord> = recs
            .iter()
            .filter(|r| r.route_around == Some(true))
            .collect();
        GroupStats {
            runs: recs.len(),
            with_onset,
            observable: recs.iter().filter(|r| r.observable.is_some()).count(),
            detected,
            false_alarms,
            missed,
            missed_observable: recs
                .iter()
                .filter(|r| r.observable.is_some() && !r.detected() && !r.false_alarm)
                .count(),
            detection_rate: ratio(detected, with_onset),
            false_alarm_rate: ratio(false_alarms, recs.len()),
            missed_rate: ratio(missed, with_onset),
            latency_steps: Dist::of(&lat),
            latency_observable_steps: Dist::of(&lat_o),
            mean_nominal_error_m: (!recs.is_empty())
                .then(|| recs.iter().map(|r| r.mean_error).sum::<f64>() / recs.len() as f64),
            goal_reached: recs.iter().filter(|r| r.goal_reached).count(),
            goal_reached_rate: ratio(recs.iter().filter(|r| r.goal_reached).count(), recs.len()),
            route_around: around.len(),
            goal_reached_rate_route_around: ratio(
                around.iter().filter(|r| r.goal_reached).count(),
                around.len(),
            ),
            runs_with_collisions: recs.iter().filter(|r| r.collisions > 0).count(),
            replans: recs.iter().map(|r| r.replans).sum(),
            runs_with_windows: recs.iter().filter(|r| r.recovery_windows > 0).count(),
            relocked_in_time: recs
                .iter()
                .filter(|r| r.recovery_windows > 0 && r.recovery_late == 0)
                .count(),
            runs_with_stale_contacts: recs.iter().filter(|r| r.stale_contacts > 0).count(),
            runs_with_slides: recs.iter().filter(|r| r.slide_contacts > 0).count(),
            min_wall_distance: recs
                .iter()
                .filter_map(|r| r.min_wall_distance)
                .reduce(f64::min),
            runs_below_wall_gap: recs
                .iter()
                .filter(|r| r.min_wall_distance.is_some_and(|g| g < WALL_GAP_BOUND))
                .count(),
        }
    }
}

/// What sweep a result belongs to.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepMeta {
    pub scenario: String,
    /// The slipwatch version that ran it.
    #[serde(default)]
    pub version: String,
    pub seed: u64,
    pub detector: String,
    pub dt: f64,
    /// Runs of the whole sweep (all shards).
    pub runs: usize,
    /// Which shard this is: "I/N".
    pub shard: String,
    /// FNV-1a hash of the normalised scenario (every key, defaults filled in);
    /// `scenario.json` beside it holds the scenario itself.
    #[serde(default)]
    pub scenario_hash: String,
    /// `[sweep.grid]` keys; empty without a grid.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grid: Vec<String>,
    /// Grid points (1 without a grid); `runs` = points × runs per point.
    #[serde(default = "one")]
    pub points: usize,
    /// Every input file the scenario reads (map YAML and image, zone, mask and avoid
    /// files; named relative to the scenario's folder where they lie under it) → the
    /// FNV-1a hash of its bytes: shards or a resume with an edited input differ here.
    #[serde(default)]
    pub inputs: std::collections::BTreeMap<String, String>,
}

fn one() -> usize {
    1
}

impl SweepMeta {
    /// Runs at each grid point.
    pub fn runs_per_point(&self) -> usize {
        self.runs / self.points.max(1)
    }
}

/// The statistics of one grid point.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct GridPointStats {
    pub point: usize,
    /// Grid key → value (TOML text).
    pub values: BTreeMap<String, String>,
    pub failed: usize,
    pub stats: GroupStats,
}

/// `summary.json` of a sweep.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SweepSummary {
    pub meta: SweepMeta,
    /// Runs in this result, failed ones included.
    pub runs: usize,
    /// Runs that could not complete; left out of every statistic below.
    pub failed: usize,
    pub all: GroupStats,
    pub per_fault_kind: BTreeMap<String, GroupStats>,
    /// Detection per injected `kind/wheel` (e.g. `slip/left`; `none` = no injected fault).
    #[serde(default)]
    pub per_fault_wheel: BTreeMap<String, GroupStats>,
    /// Injected `kind/wheel` → diagnosed `kind/wheel` (`undetected` when not detected) → runs.
    #[serde(default)]
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
    /// Diagnosis accuracy over detected faults, per injected kind and over all.
    #[serde(default)]
    pub diagnosis: BTreeMap<String, DiagnosisStats>,
    /// Reliability of the diagnosis `confidence` ([`super::calibration`]).
    #[serde(default)]
    pub calibration: super::calibration::Calibration,
    /// One entry per `[sweep.grid]` point (empty without a grid).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grid: Vec<GridPointStats>,
}

/// How often the diagnosis of detected faults was right.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct DiagnosisStats {
    /// Detected runs with a known injected fault.
    pub detected: usize,
    pub kind_right: usize,
    /// Kind and wheel right (runs whose wheel is known: injected faults).
    pub kind_and_wheel_right: usize,
    pub wheel_scored: usize,
    /// Exogenous (slip, floor zone) vs endogenous (actuator, encoder) right.
    pub exogenous_right: usize,
    pub kind_rate: Option<f64>,
    pub kind_and_wheel_rate: Option<f64>,
    pub exogenous_rate: Option<f64>,
}

/// Row and diagnosis group of runs whose alarm a floor zone raised before the injected fault
/// started (see [`RunRecord::alarm_cause`]).
pub const FLOOR_FIRST: &str = "floor zone before the fault";

/// The truth a run's diagnosis is scored against: (kind, wheel) — a run without an injected
/// fault whose onset came from a slip zone on the floor is slip, wheel not scored.
fn injected(r: &RunRecord) -> Option<(String, Option<String>)> {
    if r.floor_first() {
        return Some(("slip".to_string(), None));
    }
    match r.fault.as_str() {
        "none" => r.onset.map(|_| ("slip".to_string(), None)),
        // A replayed log labelled without a kind, or not at all: nothing to score against.
        UNKNOWN_FAULT | UNLABELLED => None,
        // A push is what the *external* hypothesis stands for; it has no wheel.
        "push" => Some(("external".to_string(), None)),
        k => Some((k.to_string(), Some(r.wheel.clone()))),
    }
}

/// Rows of the confusion matrix and the per-wheel table; a run whose alarm came from the floor
/// before its injected fault started has its own row.
fn row_label(r: &RunRecord) -> String {
    if r.floor_first() {
        FLOOR_FIRST.into()
    } else if r.fault == "none" {
        if r.onset.is_some() {
            "none (floor zone)".into()
        } else {
            "none".into()
        }
    } else {
        format!("{}/{}", r.fault, r.wheel)
    }
}

fn diagnosed_label(r: &RunRecord) -> String {
    if r.false_alarm {
        "false alarm".into()
    } else if r.onset.is_none() {
        "no alarm".into()
    } else if !r.detected() {
        "undetected".into()
    } else if r.diagnosis_wheel.is_empty() {
        r.diagnosis_kind.clone()
    } else {
        format!("{}/{}", r.diagnosis_kind, r.diagnosis_wheel)
    }
}

impl DiagnosisStats {
    fn of(recs: &[&RunRecord]) -> DiagnosisStats {
        let mut d = DiagnosisStats::default();
        let exo = |k: &str| matches!(k, "slip" | "external");
        for r in recs.iter().filter(|r| r.detected()) {
            let Some((kind, wheel)) = injected(r) else {
                continue;
            };
            d.detected += 1;
            let kind_ok = r.diagnosis_kind == kind;
            d.kind_right += kind_ok as usize;
            d.exogenous_right += (exo(&r.diagnosis_kind) == exo(&kind)) as usize;
            if let Some(w) = wheel {
                d.wheel_scored += 1;
                d.kind_and_wheel_right += (kind_ok && r.diagnosis_wheel == w) as usize;
            }
        }
        d.kind_rate = ratio(d.kind_right, d.detected);
        d.kind_and_wheel_rate = ratio(d.kind_and_wheel_right, d.wheel_scored);
        d.exogenous_rate = ratio(d.exogenous_right, d.detected);
        d
    }
}

impl SweepSummary {
    pub fn text(&self) -> String {
        let pct = |v: Option<f64>| v.map_or("-".into(), |v| format!("{:.1} %", 100.0 * v));
        let num = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
        let mut s = format!(
            "sweep of {} (seed {}, detector {}, shard {}): {} runs\n",
            self.meta.scenario, self.meta.seed, self.meta.detector, self.meta.shard, self.runs
        );
        let mut line = |name: &str, g: &GroupStats| {
            if g.route_around > 0 || g.replans > 0 {
                s += &format!(
                    "  {name:<9} goal reached {:>8} (where a route around existed: {:>8} of {}), runs with collisions {}, replans {}, closest to a wall outside fault windows {} (runs under {:.0} cm: {})\n",
                    pct(g.goal_reached_rate),
                    pct(g.goal_reached_rate_route_around),
                    g.route_around,
                    g.runs_with_collisions,
                    g.replans,
                    g.min_wall_distance
                        .map_or("-".into(), |v| format!("{:.1} cm", 100.0 * v)),
                    100.0 * WALL_GAP_BOUND,
                    g.runs_below_wall_gap
                );
            }
            s += &format!(
                "  {name:<9} runs {:>5}  onset {:>5}  detected {:>8}  false alarms {:>8}  missed {:>8}  latency median {:>5} (p95 {:>5}) steps, after observable {:>5}\n",
                g.runs,
                g.with_onset,
                pct(g.detection_rate),
                pct(g.false_alarm_rate),
                pct(g.missed_rate),
                num(g.latency_steps.median),
                num(g.latency_steps.p95),
                num(g.latency_observable_steps.median)
            );
        };
        line("all", &self.all);
        for (k, g) in &self.per_fault_kind {
            line(k, g);
        }
        for (k, g) in &self.per_fault_wheel {
            line(k, g);
        }
        for g in &self.grid {
            let name = g
                .values
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(" ");
            line(&name, &g.stats);
        }
        let a = &self.all;
        if a.runs_with_windows > 0 {
            s += &format!(
                "  re-lock   back within 1 cm within 5 steps after every fault window in {} of {} runs; runs with a stale-estimate wall contact {}, with a slide into a wall {}\n",
                a.relocked_in_time,
                a.runs_with_windows,
                a.runs_with_stale_contacts,
                a.runs_with_slides
            );
        }
        for (k, d) in &self.diagnosis {
            s += &format!(
                "  diagnosis {k:<9} detected {:>5}  kind right {:>8}  kind and wheel right {:>8}  exogenous right {:>8}\n",
                d.detected,
                pct(d.kind_rate),
                pct(d.kind_and_wheel_rate),
                pct(d.exogenous_rate)
            );
        }
        s += &self.calibration.text();
        if self.failed > 0 {
            s += &format!(
                "  {} runs FAILED to complete and are not counted above (status and error columns of runs.csv)\n",
                self.failed
            );
        }
        s
    }
}

/// Collects records as they stream by.
#[derive(Debug, Default)]
pub struct Accumulator {
    records: Vec<RunRecord>,
}

impl Accumulator {
    pub fn add(&mut self, r: &RunRecord) {
        // Keep what statistics need; the error text is only in runs.csv.
        self.records.push(RunRecord {
            error: r.error.as_ref().map(|_| String::new()),
            ..r.clone()
        });
    }

    pub fn summary(&self, meta: SweepMeta) -> SweepSummary {
        // Failed runs count apart and nowhere else.
        let ok: Vec<&RunRecord> = self.records.iter().filter(|r| !r.failed()).collect();
        let mut kinds: BTreeMap<String, Vec<&RunRecord>> = BTreeMap::new();
        for r in &ok {
            kinds.entry(r.fault.clone()).or_default().push(r);
        }
        let mut wheels: BTreeMap<String, Vec<&RunRecord>> = BTreeMap::new();
        let mut confusion: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
        for r in &ok {
            wheels.entry(row_label(r)).or_default().push(r);
            *confusion
                .entry(row_label(r))
                .or_default()
                .entry(diagnosed_label(r))
                .or_default() += 1;
        }
        // Diagnoses are grouped by what raised the alarm.
        let mut causes: BTreeMap<String, Vec<&RunRecord>> = BTreeMap::new();
        for r in &ok {
            let group = if r.floor_first() {
                FLOOR_FIRST.to_string()
            } else {
                r.fault.clone()
            };
            causes.entry(group).or_default().push(r);
        }
        let mut diagnosis: BTreeMap<String, DiagnosisStats> = causes
            .iter()
            .map(|(k, v)| (k.clone(), DiagnosisStats::of(v)))
            .collect();
        diagnosis.insert("all".into(), DiagnosisStats::of(&ok));
        let mut points: BTreeMap<usize, Vec<&RunRecord>> = BTreeMap::new();
        if !meta.grid.is_empty() {
            let per = meta.runs_per_point().max(1) as u64;
            for r in &self.records {
                points.entry((r.index / per) as usize).or_default().push(r);
            }
        }
        let grid = points
            .into_iter()
            .map(|(point, recs)| {
                let done: Vec<&RunRecord> = recs.iter().copied().filter(|r| !r.failed()).collect();
                GridPointStats {
                    point,
                    values: meta
                        .grid
                        .iter()
                        .cloned()
                        .zip(recs[0].grid.iter().cloned())
                        .collect(),
                    failed: recs.len() - done.len(),
                    stats: GroupStats::of(&done),
                }
            })
            .collect();
        SweepSummary {
            runs: self.records.len(),
            failed: self.records.len() - ok.len(),
            all: GroupStats::of(&ok),
            per_fault_kind: kinds
                .iter()
                .map(|(k, v)| (k.clone(), GroupStats::of(v)))
                .collect(),
            per_fault_wheel: wheels
                .iter()
                .map(|(k, v)| (k.clone(), GroupStats::of(v)))
                .collect(),
            calibration: super::calibration::Calibration::of(ok.iter().filter_map(|r| {
                let (kind, wheel) = injected(r)?;
                let p = r.diagnosis_confidence?;
                let right =
                    r.diagnosis_kind == kind && wheel.is_none_or(|w| r.diagnosis_wheel == w);
                (r.detected() && r.diagnosis_kind != "unknown").then_some((p, right))
            })),
            confusion,
            diagnosis,
            grid,
            meta,
        }
    }

    /// ROC points (false-alarm probability, detection probability) as the threshold `h`
    /// varies: a run false-alarms at `h` if its highest score before onset exceeds `h`;
    /// a faulty run is detected if its highest score in the fault window (plus 2 s)
    /// does. Scores after a real alarm come from a halted robot, so this is the ROC of
    /// the statistic, read off the recorded runs rather than re-simulated per `h`.
    pub fn roc(&self) -> Vec<(f64, f64)> {
        let done: Vec<&RunRecord> = self.records.iter().filter(|r| !r.failed()).collect();
        let mut th: Vec<f64> = done
            .iter()
            .flat_map(|r| std::iter::once(r.max_score_nominal).chain(r.max_score_fault))
            .filter(|v| v.is_finite())
            .collect();
        th.sort_by(f64::total_cmp);
        th.dedup();
        let n = done.len().max(1) as f64;
        let faulty: Vec<&RunRecord> = done
            .iter()
            .copied()
            .filter(|r| r.max_score_fault.is_some())
            .collect();
        let nf = faulty.len().max(1) as f64;
        let mut pts = vec![(1.0, 1.0)];
        for &h in &th {
            let fa = done.iter().filter(|r| r.max_score_nominal > h).count() as f64 / n;
            let pd = faulty
                .iter()
                .filter(|r| r.max_score_fault.is_some_and(|m| m > h))
                .count() as f64
                / nf;
            pts.push((fa, pd));
        }
        pts.push((0.0, 0.0));
        pts
    }

    /// The records added so far.
    pub fn records(&self) -> &[RunRecord] {
        &self.records
    }

    fn latencies(&self) -> Vec<i64> {
        self.records
            .iter()
            .filter(|r| r.detected() && !r.failed())
            .filter_map(|r| r.latency)
            .collect()
    }
}

/// Files [`write_reports`] writes.
pub const REPORTS: &[&str] = &[
    "summary.json",
    "latency.png",
    "roc.png",
    "grid.csv",
    "grid.png",
];

/// Write `summary.json`, `latency.png` and `roc.png` (and for a grid `grid.csv`,
/// `grid.png`); `summary.json` last, so its presence means the reports are whole.
pub fn write_reports(dir: &Path, s: &SweepSummary, acc: &Accumulator) -> std::io::Result<()> {
    latency_png(&dir.join("latency.png"), &acc.latencies(), &s.meta)?;
    roc_png(&dir.join("roc.png"), &acc.roc(), &s.meta)?;
    confusion_png(&dir.join("confusion.png"), &s.confusion, &s.meta)?;
    super::calibration::calibration_png(&dir.join("calibration.png"), &s.calibration, &s.meta)?;
    if !s.grid.is_empty() {
        io::write_atomic(&dir.join("grid.csv"), &grid_csv(s))?;
        super::grid_plot::grid_png(&dir.join("grid.png"), s, acc.records())?;
    }
    let json = serde_json::to_string_pretty(s).map_err(std::io::Error::other)?;
    io::write_atomic(&dir.join("summary.json"), (json + "\n").as_bytes())
}

/// The columns of `grid.csv` after the point number and the grid keys.
pub const GRID_COLUMNS: &[&str] = &[
    "runs",
    "failed",
    "detected_rate",
    "false_alarm_rate",
    "latency_median",
    "latency_p95",
    "latency_observable_median",
    "mean_nominal_error",
];

/// `grid.csv`: one row per grid point (rates over runs that completed; latencies in steps).
pub fn grid_csv(s: &SweepSummary) -> Vec<u8> {
    let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    let mut out = csv_line(
        &std::iter::once("point".to_string())
            .chain(s.meta.grid.iter().cloned())
            .chain(GRID_COLUMNS.iter().map(|c| c.to_string()))
            .collect::<Vec<_>>(),
    );
    for g in &s.grid {
        let st = &g.stats;
        let mut row = vec![g.point.to_string()];
        row.extend(
            s.meta
                .grid
                .iter()
                .map(|k| g.values.get(k).cloned().unwrap_or_default()),
        );
        row.extend([
            (st.runs + g.failed).to_string(),
            g.failed.to_string(),
            o(st.detection_rate),
            o(st.false_alarm_rate),
            o(st.latency_steps.median),
            o(st.latency_steps.p95),
            o(st.latency_observable_steps.median),
            o(st.mean_nominal_error_m),
        ]);
        out.extend(csv_line(&row));
    }
    out
}

/// The confusion matrix as a table: rows injected, columns diagnosed, counts in the cells
/// (shaded by the fraction of the row).
fn confusion_png(
    path: &Path,
    m: &BTreeMap<String, BTreeMap<String, usize>>,
    meta: &SweepMeta,
) -> std::io::Result<()> {
    register_font();
    let rows: Vec<&String> = m.keys().collect();
    let mut cols: Vec<&String> = m.values().flat_map(|r| r.keys()).collect();
    cols.sort();
    cols.dedup();
    let (cell_w, cell_h, left, top) = (96i32, 30i32, 170i32, 110i32);
    let w = (left + cell_w * cols.len().max(1) as i32 + 20) as u32;
    let h = (top + cell_h * rows.len().max(1) as i32 + 20) as u32;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let font = ("sans-serif", 14).into_font();
        let title = format!(
            "Diagnosis confusion, {} (rows injected, columns diagnosed)",
            meta.scenario
        );
        root.draw(&Text::new(title, (10, 10), ("sans-serif", 18).into_font()))
            .map_err(err)?;
        for (j, c) in cols.iter().enumerate() {
            let x = left + cell_w * j as i32 + 4;
            // Two lines: kind, then wheel.
            let (a, b) = c.split_once('/').unwrap_or((c.as_str(), ""));
            root.draw(&Text::new(a.to_string(), (x, top - 44), font.clone()))
                .map_err(err)?;
            root.draw(&Text::new(b.to_string(), (x, top - 24), font.clone()))
                .map_err(err)?;
        }
        for (i, r) in rows.iter().enumerate() {
            let y = top + cell_h * i as i32;
            root.draw(&Text::new(r.to_string(), (8, y + 8), font.clone()))
                .map_err(err)?;
            let row = &m[*r];
            let total = row.values().sum::<usize>().max(1) as f64;
            for (j, c) in cols.iter().enumerate() {
                let x = left + cell_w * j as i32;
                let n = row.get(*c).copied().unwrap_or(0);
                let shade = BLUE.mix(0.75 * n as f64 / total);
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell_w, y + cell_h)],
                    shade.filled(),
                ))
                .map_err(err)?;
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell_w, y + cell_h)],
                    BLACK.mix(0.3),
                ))
                .map_err(err)?;
                if n > 0 {
                    root.draw(&Text::new(n.to_string(), (x + 8, y + 8), font.clone()))
                        .map_err(err)?;
                }
            }
        }
        root.present().map_err(err)?;
    }
    io::write_png(
        path,
        &image::RgbImage::from_raw(w, h, buf).ok_or_else(|| err("buffer"))?,
    )
}

pub(super) fn err<E: std::fmt::Debug>(e: E) -> std::io::Error {
    std::io::Error::other(format!("plot: {e:?}"))
}

fn latency_png(path: &Path, lat: &[i64], meta: &SweepMeta) -> std::io::Result<()> {
    register_font();
    let (w, h) = (900u32, 500u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let lo = lat.iter().copied().min().unwrap_or(0).min(0);
        let hi = lat.iter().copied().max().unwrap_or(10).max(lo + 5);
        let mut counts = BTreeMap::new();
        for &l in lat {
            *counts.entry(l).or_insert(0usize) += 1;
        }
        let ymax = counts.values().copied().max().unwrap_or(1) as f64 * 1.1;
        let mut c = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Detection latency, {} ({} detections)",
                    meta.scenario,
                    lat.len()
                ),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((lo as f64 - 0.5)..(hi as f64 + 0.5), 0.0..ymax)
            .map_err(err)?;
        c.configure_mesh()
            .x_desc("latency [steps after onset]")
            .y_desc("runs")
            .draw()
            .map_err(err)?;
        c.draw_series(counts.iter().map(|(&l, &n)| {
            Rectangle::new(
                [(l as f64 - 0.4, 0.0), (l as f64 + 0.4, n as f64)],
                BLUE.mix(0.7).filled(),
            )
        }))
        .map_err(err)?;
        root.present().map_err(err)?;
    }
    io::write_png(
        path,
        &image::RgbImage::from_raw(w, h, buf).ok_or_else(|| err("buffer"))?,
    )
}

fn roc_png(path: &Path, pts: &[(f64, f64)], meta: &SweepMeta) -> std::io::Result<()> {
    register_font();
    let (w, h) = (700u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut c = ChartBuilder::on(&root)
            .caption(
                format!("ROC of the {} detector, {}", meta.detector, meta.scenario),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..1.0, 0.0..1.02)
            .map_err(err)?;
        c.configure_mesh()
            .x_desc("false-alarm probability (per run)")
            .y_desc("detection probability")
            .draw()
            .map_err(err)?;
        c.draw_series(LineSeries::new(
            vec![(0.0, 0.0), (1.0, 1.0)],
            BLACK.mix(0.3),
        ))
        .map_err(err)?;
        let mut p = pts.to_vec();
        p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        c.draw_series(LineSeries::new(p.clone(), RED.stroke_width(2)))
            .map_err(err)?;
        c.draw_series(p.iter().map(|&q| Circle::new(q, 3, RED.filled())))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    io::write_png(
        path,
        &image::RgbImage::from_raw(w, h, buf).ok_or_else(|| err("buffer"))?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(i: u64, latency: Option<i64>) -> RunRecord {
        RunRecord {
            index: i,
            seed: i * 7,
            fault: "slip".into(),
            wheel: "both".into(),
            diagnosis_kind: latency.map_or(String::new(), |_| "slip".into()),
            diagnosis_wheel: latency.map_or(String::new(), |_| "both".into()),
            diagnosis_confidence: latency.map(|_| 0.97),
            alarm_cause: latency.map_or(String::new(), |_| "fault".into()),
            fault_start: Some(12.5),
            fault_duration: Some(2.0),
            onset: Some(126),
            observable: Some(127),
            detection: latency.map(|l| (126 + l) as usize),
            latency,
            latency_observable: latency.map(|l| l - 1),
            false_alarm: false,
            missed: latency.is_none(),
            mean_error: 0.0123456789,
            max_score_nominal: 1.5,
            max_score_fault: Some(40.0),
            error: None,
            grid: Vec::new(),
            goal_reached: i.is_multiple_of(2),
            collisions: i,
            replans: 1,
            route_around: (i > 0).then_some(i == 1),
            recovery_steps: (i > 0).then_some(3),
            recovery_windows: i as usize,
            recovery_late: (i == 2) as usize,
            slide_contacts: 1,
            stale_contacts: i as usize,
            other_contacts: 0,
            min_wall_distance: (i != 1).then_some(0.0412345 + i as f64),
        }
    }

    #[test]
    fn csv_round_trips_exactly() {
        let rs = vec![
            rec(0, Some(2)),
            rec(1, None),
            RunRecord {
                fault: "none".into(),
                onset: None,
                max_score_fault: None,
                ..rec(2, None)
            },
            RunRecord {
                error: Some("planning failed: no path, \"quoted\"".into()),
                ..rec(3, None)
            },
        ];
        let keys = vec!["filter.particles".to_string()];
        let rs: Vec<RunRecord> = rs
            .into_iter()
            .map(|r| RunRecord {
                grid: vec!["100".into()],
                ..r
            })
            .collect();
        let mut text = csv_line(&csv_header(&keys));
        for r in &rs {
            text.extend(csv_line(&r.csv_fields()));
        }
        let text = String::from_utf8(text).unwrap();
        assert_eq!(parse_csv(&text).unwrap(), (keys, rs));
        assert!(parse_csv("x\n").is_err());
        assert!(text.lines().nth(4).unwrap().contains(",failed,"), "{text}");
        // Without a grid there are no columns after the fixed ones.
        let plain: Vec<RunRecord> = (0..2).map(|i| rec(i, Some(2))).collect();
        let mut text = csv_line(&csv_header(&[]));
        for r in &plain {
            text.extend(r.csv_row());
        }
        let text = String::from_utf8(text).unwrap();
        assert_eq!(parse_csv(&text).unwrap(), (vec![], plain));
    }

    #[test]
    fn failed_runs_count_apart_and_never_as_detected() {
        let mut acc = Accumulator::default();
        acc.add(&rec(0, Some(2)));
        // A failed run that somehow carries a detection still does not count.
        acc.add(&RunRecord {
            error: Some("planning failed".into()),
            ..rec(1, Some(1))
        });
        let s = acc.summary(meta(2));
        assert_eq!((s.runs, s.failed), (2, 1));
        assert_eq!((s.all.runs, s.all.detected), (1, 1));
        assert_eq!(s.all.detection_rate, Some(1.0));
        assert_eq!(s.per_fault_kind["slip"].runs, 1);
    }

    fn meta(runs: usize) -> SweepMeta {
        SweepMeta {
            scenario: "x".into(),
            version: crate::VERSION.into(),
            seed: 1,
            detector: "nis".into(),
            dt: 0.1,
            runs,
            shard: "1/1".into(),
            scenario_hash: String::new(),
            grid: Vec::new(),
            points: 1,
            inputs: Default::default(),
        }
    }

    #[test]
    fn grid_points_get_their_own_rows() {
        let mut acc = Accumulator::default();
        for i in 0..4u64 {
            acc.add(&RunRecord {
                grid: vec![if i < 2 { "10" } else { "1000" }.into()],
                ..rec(i, (i != 1).then_some(i as i64))
            });
        }
        let s = acc.summary(SweepMeta {
            grid: vec!["filter.particles".into()],
            points: 2,
            ..meta(4)
        });
        assert_eq!(s.grid.len(), 2);
        assert_eq!(s.grid[0].stats.detection_rate, Some(0.5));
        assert_eq!(s.grid[1].values["filter.particles"], "1000");
        let csv = String::from_utf8(grid_csv(&s)).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "point,filter.particles,runs,failed,detected_rate,false_alarm_rate,latency_median,latency_p95,latency_observable_median,mean_nominal_error"
        );
        assert!(lines[1].starts_with("0,10,2,0,0.5,0,"), "{csv}");
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn distribution_and_rates() {
        let d = Dist::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((d.mean, d.median), (Some(2.5), Some(2.5)));
        let mut acc = Accumulator::default();
        for (i, l) in [Some(1), Some(2), None, Some(3)].into_iter().enumerate() {
            acc.add(&rec(i as u64, l));
        }
        let s = acc.summary(meta(4));
        assert_eq!(s.all.detected, 3);
        assert_eq!(s.all.detection_rate, Some(0.75));
        assert_eq!(s.all.latency_steps.median, Some(2.0));
        // Rows injected, columns diagnosed; the undetected run has its own column.
        assert_eq!(s.confusion["slip/both"]["slip/both"], 3);
        assert_eq!(s.confusion["slip/both"]["undetected"], 1);
        assert_eq!(s.diagnosis["all"].kind_and_wheel_rate, Some(1.0));
        let mut wrong = rec(9, Some(1));
        wrong.diagnosis_kind = "actuator".into();
        acc.add(&wrong);
        let s = acc.summary(s.meta.clone());
        assert_eq!(s.diagnosis["slip"].kind_and_wheel_right, 3);
        assert_eq!(s.diagnosis["slip"].exogenous_rate, Some(0.75));
        let roc = acc.roc();
        assert!(
            roc.iter()
                .all(|&(a, b)| (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b))
        );
    }

    #[test]
    fn an_alarm_before_the_fault_started_is_scored_as_the_floor() {
        // Fault drawn at 12.5 s; detection at step 120 (12.0 s) came from a spill.
        let mut early = rec(0, Some(2));
        early.onset = Some(118);
        early.detection = Some(120);
        assert_eq!(early.cause_of_alarm(0.1), "floor");
        early.alarm_cause = "floor".into();
        assert!(early.floor_first());
        // At step 126 (12.6 s) the fault had acted.
        let on_time = rec(1, Some(0));
        assert_eq!(on_time.cause_of_alarm(0.1), "fault");
        // A fault-free run's alarm on a spill is the floor's; no alarm, no cause.
        let mut spill = rec(2, Some(1));
        spill.fault = "none".into();
        assert_eq!(spill.cause_of_alarm(0.1), "floor");
        assert!(!spill.floor_first());
        assert_eq!(rec(3, None).cause_of_alarm(0.1), "");

        // The early run's slip verdict is right, and it leaves the fault's own row.
        let mut acc = Accumulator::default();
        acc.add(&on_time);
        acc.add(&early);
        let s = acc.summary(meta(2));
        assert_eq!(s.confusion[FLOOR_FIRST]["slip/both"], 1);
        assert_eq!(s.confusion["slip/both"]["slip/both"], 1);
        assert_eq!(s.diagnosis[FLOOR_FIRST].kind_rate, Some(1.0));
        assert_eq!(s.diagnosis[FLOOR_FIRST].wheel_scored, 0);
        assert_eq!(s.diagnosis["slip"].detected, 1);
        let mut wrong = early.clone();
        wrong.index = 2;
        wrong.diagnosis_kind = "encoder".into();
        acc.add(&wrong);
        let s = acc.summary(meta(3));
        assert_eq!(s.diagnosis[FLOOR_FIRST].exogenous_rate, Some(0.5));
    }
}

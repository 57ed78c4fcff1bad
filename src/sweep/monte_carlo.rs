//! `slipwatch sweep`: Monte-Carlo runs over seeds and random faults.
//!
//! Run `i` gets seed `rng::run_seed(scenario.seed, i)` and draws its fault
//! (kind, wheel, onset, duration, μ or gains) from its own stream, so a run's
//! result depends only on the scenario and `i` — not on `--jobs` or on the
//! shard it lands in. Shard `I/N` runs the indices `i ≡ I−1 (mod N)`;
//! `sweep merge` concatenates shards, sorts by index and recomputes the
//! summary with the same code, so merged shards equal the unsharded sweep.
//!
//! With a `[sweep.grid]` of P points and `--runs R`, run `i` (0 ≤ i < P·R) is run
//! `i mod R` of point `i div R`: its seed and fault depend on `i mod R` only, so
//! every point sees the same seeds and faults (paired comparisons).
//!
//! A sweep owns its folder while it works (see [`crate::io`]): lock, `INCOMPLETE`
//! marker (holding the sweep's metadata), earlier outputs cleared. Workers take run
//! indices in order from a counter; each finished row is written and flushed in
//! index order as soon as the rows before it are, so an interrupted sweep leaves a
//! prefix of its rows and `--resume` continues after it, giving the same bytes as an
//! uninterrupted sweep. `summary.json` and the plots come last. SIGINT stops taking
//! new runs, writes the ones under way, keeps the marker and releases the lock.
//!
//! A *chained* sweep (`--chain`, [`chain`]) is the one exception to "a run is a pure
//! function of scenario and index": run k starts from the slip map runs 0…k−1 learned
//! (fleet learning), so its runs go one at a time, in index order, in one process.
//!
//! `scenario.json` holds the normalised scenario (every key, defaults filled in)
//! and `summary.json` its hash, so `sweep merge` refuses shards of different
//! scenarios and names the keys that differ.

use super::grid::{self, GridPoint};
use super::stats::{self, RunRecord, SweepMeta};
use crate::plan::MapPrep;
use crate::rng;
use crate::run::slipmap::SlipMap;
use crate::run::{LoopOptions, io, simulate};
use crate::scenario::validate::{Budget, MAX_MEMORY, bytes};
use crate::scenario::{
    FaultKind, FaultSpec, LoadedScenario, Scenario, TimeSpec, WheelSel, validate,
};
use crate::world::{OccupancyGrid, World};
use rand::RngExt;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Files a sweep (or merge) writes into its folder: what it claims there.
pub const SWEEP_OUTPUTS: &[&str] = &[
    "runs.csv",
    "scenario.json",
    "summary.json",
    "latency.png",
    "roc.png",
    "grid.csv",
    "grid.png",
    "confusion.png",
    "calibration.png",
    "maps/",
    "maps/slip_map_#.yaml",
    "maps/slip_map_#.pgm",
    io::INCOMPLETE,
];

/// Take `out` afresh for `command` (`sweep` or `merge`; see [`io::folder`]).
fn own_sweep_folder(out: &Path, command: &str) -> Result<io::OutputDir, String> {
    let keep: Vec<PathBuf> = crate::scenario::inputs_read().into_keys().collect();
    io::folder::take(
        out,
        &io::Claim {
            kind: io::Kind::Sweep,
            command,
            outputs: SWEEP_OUTPUTS,
            keep: &keep,
        },
    )
}

/// Which runs of a sweep this process does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once('/')
            .ok_or_else(|| format!("shard `{s}` must look like I/N, e.g. 1/4"))?;
        let index: usize = a
            .trim()
            .parse()
            .map_err(|_| format!("shard `{s}`: `{a}` is not a number"))?;
        let count: usize = b
            .trim()
            .parse()
            .map_err(|_| format!("shard `{s}`: `{b}` is not a number"))?;
        if count == 0 || index == 0 || index > count {
            return Err(format!("shard `{s}`: need 1 ≤ I ≤ N"));
        }
        Ok(Shard { index, count })
    }
}

/// The fault run `index` of a sweep injects (`None`: a fault-free run).
pub fn draw_fault(s: &Scenario, seed: u64) -> Option<FaultSpec> {
    let p = &s.sweep;
    let mut r = rng::stream(seed, "sweep");
    let faulty = r.random::<f64>() >= p.fault_free_fraction;
    let kind_index = r.random_range(0..p.kinds.len().max(1));
    let wheel = [WheelSel::Left, WheelSel::Right, WheelSel::Both][r.random_range(0..3usize)];
    let [o0, o1] = p.onset_range(s.duration);
    let start = o0 + (o1 - o0) * r.random::<f64>();
    let [d0, d1] = p.fault_duration;
    let duration = d0 + (d1 - d0) * r.random::<f64>();
    let u = r.random::<f64>();
    // Drawn last so the earlier draws (and older sweeps' faults) keep their values.
    let side = [WheelSel::Left, WheelSel::Right][r.random_range(0..2usize)];
    let heading = std::f64::consts::TAU * r.random::<f64>();
    let kind = *p.kinds.get(kind_index)?;
    if !faulty {
        return None;
    }
    let mut f = FaultSpec::fixed(kind, wheel, start, duration);
    match kind {
        // Slip under the left, the right or both wheels.
        FaultKind::Slip => f.friction = Some(p.friction[0] + (p.friction[1] - p.friction[0]) * u),
        // A weak motor on one wheel: 0–30 % of the commanded torque.
        FaultKind::Actuator => {
            f.wheel = side;
            f.torque_gain = Some(0.3 * u);
        }
        // A miscalibrated encoder on one wheel: reads 30–60 % high.
        FaultKind::Encoder => {
            f.wheel = side;
            f.speed_gain = Some(1.3 + 0.3 * u);
        }
        // A shove: 60–120 N in any direction of the robot's frame for 0.2–0.5 s (a push
        // is short; `fault_duration` is for floor and hardware faults).
        FaultKind::Push => {
            f.wheel = WheelSel::Both;
            f.force = Some(60.0 + 60.0 * u);
            f.direction = Some(heading);
            let frac = if d1 > d0 {
                (duration - d0) / (d1 - d0)
            } else {
                0.5
            };
            f.duration = TimeSpec::Fixed(0.2 + 0.3 * frac);
        }
    }
    Some(f)
}

/// A grid point's map preprocessing, made once by whichever of its runs comes first.
type Prep = std::sync::OnceLock<Option<Arc<MapPrep>>>;

/// The scenario of run `index`.
pub fn run_scenario(base: &Scenario, index: u64) -> Scenario {
    let mut s = base.clone();
    s.seed = rng::run_seed(base.seed, index);
    s.faults = draw_fault(&s, s.seed).into_iter().collect();
    s
}

/// Simulate run `index` and reduce it to a record.
pub fn one_run(base: &Scenario, world: &World, index: u64) -> RunRecord {
    record_run(base, world, None, index, index, None, None).0
}

/// Run `index` as [`one_run`] runs it (the same seed, fault and zones), with `detector` in
/// place of the one `[detector]` names: a user's detector scored over a sweep's draws.
pub fn one_run_with(
    base: &Scenario,
    world: &World,
    index: u64,
    detector: Box<dyn crate::detect::FaultDetector + '_>,
) -> RunRecord {
    record_run(base, world, None, index, index, Some(detector), None).0
}

/// The world run scenario `s` drives in: `world` with the slip zones `[sweep] zones`
/// draws on the route the robot will plan (unknown to its planner), or `None` without
/// them; and whether a route around the drawn zones exists.
pub fn run_world(s: &Scenario, world: &World) -> Result<Option<(World, bool)>, String> {
    draw_world(s, world, None)
}

/// As [`run_world`], planning the route with the map's shared preprocessing when given.
fn draw_world(
    s: &Scenario,
    world: &World,
    prep: Option<&Arc<MapPrep>>,
) -> Result<Option<(World, bool)>, String> {
    let Some(d) = &s.sweep.zones else {
        return Ok(None);
    };
    let path = match prep {
        Some(prep) => crate::plan::plan_with(s, world, prep),
        None => crate::plan::plan(s, world),
    }
    .map(|p| p.path)
    .unwrap_or_default();
    let zones = super::zones::draw(s, world, d, &path, s.seed)?;
    let around = super::zones::route_around(s, world, &zones);
    Ok(Some((super::zones::with_zones(world, &zones), around)))
}

/// Run `r` of a point's scenario `base`, recorded as sweep run `index`; `prep` is the
/// point's map preprocessing, shared by its runs (it depends on the map and the
/// footprint only, never on a run's draws). `start` (a chained sweep's map of the runs
/// before) replaces the slip map the scenario names. Also the slip map it ends with.
fn record_run<'a>(
    base: &Scenario,
    world: &World,
    prep: Option<&Arc<MapPrep>>,
    index: u64,
    r: u64,
    detector: Option<Box<dyn crate::detect::FaultDetector + 'a>>,
    start: Option<&OccupancyGrid>,
) -> (RunRecord, Option<SlipMap>) {
    let started;
    let world = match start {
        Some(g) => {
            let mut w = world.clone();
            w.slip_map = Some(g.clone());
            started = w;
            &started
        }
        None => world,
    };
    let s = run_scenario(base, r);
    let fault = s.faults.first();
    let mut rec = RunRecord::new(index, s.seed, fault);
    let drawn = match draw_world(&s, world, prep) {
        Ok(d) => d,
        Err(e) => {
            rec.error = Some(e);
            return (rec, None);
        }
    };
    let world = match &drawn {
        None => world,
        Some((w, around)) => {
            rec.route_around = Some(*around);
            w
        }
    };
    let opts = LoopOptions {
        prep: prep.cloned(),
        ..LoopOptions::default()
    };
    let data = match detector {
        None => simulate(&s, world, &opts),
        Some(d) => crate::run::simulate_with(&s, world, &opts, d),
    };
    match data {
        Ok(data) => {
            rec.fill(&data, &s, world);
            (rec, Some(data.slip_map))
        }
        Err(e) => {
            rec.error = Some(e);
            (rec, None)
        }
    }
}

/// Sweep run `index` over grid `points` with `per` runs per point; `preps` holds each
/// point's map preprocessing, made by its first run.
fn grid_run(points: &[GridPoint], preps: &[Prep], per: u64, index: u64) -> RunRecord {
    let i = (index / per) as usize;
    let p = &points[i];
    let s = &p.scenario.scenario;
    let prep = preps[i].get_or_init(|| crate::plan::prep_for(s, &p.world));
    let mut rec = record_run(s, &p.world, prep.as_ref(), index, index % per, None, None).0;
    rec.grid = p.labels();
    rec
}

/// Options of a sweep.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// Runs (per grid point).
    pub runs: usize,
    pub jobs: Option<usize>,
    pub shard: Option<Shard>,
    /// Output folder; `None` in [`sweep_command`] means `out/<name>-sweep/`.
    pub out: Option<PathBuf>,
    pub progress: bool,
    /// Continue an interrupted sweep in `out` from its finished rows.
    pub resume: bool,
    /// `--chain`: run k starts from the slip map of runs < k (see [`chain`]).
    pub chain: bool,
}

/// The scenario with every key and default, as JSON: what two sweeps must share.
pub fn normalised(s: &Scenario) -> serde_json::Value {
    serde_json::to_value(s).unwrap_or(serde_json::Value::Null)
}

/// FNV-1a (64 bit) of `bytes`, as hex.
pub fn fnv_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// FNV-1a (64 bit) of the normalised scenario's JSON text, as hex.
pub fn scenario_hash(v: &serde_json::Value) -> String {
    fnv_hex(v.to_string().as_bytes())
}

fn flatten(v: &serde_json::Value, prefix: &str, out: &mut BTreeMap<String, String>) {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                flatten(x, &key(k), out);
            }
        }
        serde_json::Value::Array(a) if a.iter().any(|x| x.is_object()) => {
            for (i, x) in a.iter().enumerate() {
                flatten(x, &format!("{prefix}[{i}]"), out);
            }
            out.insert(format!("{prefix}.len"), a.len().to_string());
        }
        _ => {
            out.insert(prefix.to_string(), v.to_string());
        }
    }
}

/// The keys in which two normalised scenarios differ, with both values.
pub fn scenario_differences(a: &serde_json::Value, b: &serde_json::Value) -> Vec<String> {
    let (mut fa, mut fb) = (BTreeMap::new(), BTreeMap::new());
    flatten(a, "", &mut fa);
    flatten(b, "", &mut fb);
    let none = "(absent)".to_string();
    let mut keys: Vec<&String> = fa.keys().chain(fb.keys()).collect();
    keys.sort();
    keys.dedup();
    keys.into_iter()
        .filter(|k| fa.get(*k) != fb.get(*k))
        .map(|k| {
            format!(
                "{k} ({} vs {})",
                fa.get(k).unwrap_or(&none),
                fb.get(k).unwrap_or(&none)
            )
        })
        .collect()
}

fn meta_differences(a: &SweepMeta, b: &SweepMeta) -> Vec<String> {
    let (ja, jb) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    scenario_differences(&ja, &jb)
}

fn io_err(p: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", p.display())
}

/// Start a fresh sweep in `out` (taken by [`own_sweep_folder`]): mark, write the
/// scenario and header.
fn start_fresh(out: &Path, meta: &SweepMeta, scenario: &serde_json::Value) -> Result<(), String> {
    let m = serde_json::to_string_pretty(meta).map_err(|e| e.to_string())? + "\n";
    io::mark_incomplete(out, &m).map_err(io_err(out))?;
    let sj = serde_json::to_string_pretty(scenario).map_err(|e| e.to_string())? + "\n";
    let p = out.join("scenario.json");
    io::write_atomic(&p, sj.as_bytes()).map_err(io_err(&p))?;
    let p = out.join("runs.csv");
    io::write_atomic(&p, &stats::csv_line(&stats::csv_header(&meta.grid))).map_err(io_err(&p))
}

/// How the sweep in `out` (`theirs`) differs from this one: the metadata, with the
/// scenario keys that changed (from its `scenario.json`) in place of their hash.
fn changes(
    out: &Path,
    theirs: &SweepMeta,
    meta: &SweepMeta,
    scenario: &serde_json::Value,
) -> Vec<String> {
    let mut d = meta_differences(theirs, meta);
    if theirs.scenario_hash != meta.scenario_hash
        && let Ok(text) = std::fs::read_to_string(out.join("scenario.json"))
        && let Ok(old) = serde_json::from_str::<serde_json::Value>(&text)
    {
        let keys = scenario_differences(&old, scenario);
        if !keys.is_empty() {
            d.retain(|x| !x.starts_with("scenario_hash "));
            d.extend(keys);
        }
    }
    d
}

/// What a resumed sweep finds in `out`.
enum Resumed {
    /// The finished rows (a prefix of this shard's runs).
    Partial(Vec<RunRecord>),
    /// The sweep there already finished.
    Complete(Box<stats::SweepSummary>),
}

/// Read an interrupted sweep in `out`: check it is this sweep, keep its whole rows
/// (a torn last line is cut off), and return them.
fn resume_state(
    out: &Path,
    meta: &SweepMeta,
    scenario: &serde_json::Value,
    indices: &[u64],
) -> Result<Resumed, String> {
    let dir = out.display();
    let marker = out.join(io::INCOMPLETE);
    if !marker.exists() {
        let p = out.join("summary.json");
        let text = std::fs::read_to_string(&p).map_err(|e| {
            format!(
                "{dir}: no interrupted sweep to resume ({}: {e})",
                p.display()
            )
        })?;
        let s: stats::SweepSummary =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?;
        if s.meta != *meta {
            return Err(format!(
                "{dir}: holds a finished sweep of other settings, not this one: {}",
                changes(out, &s.meta, meta, scenario).join(", ")
            ));
        }
        return Ok(Resumed::Complete(Box::new(s)));
    }
    let text = std::fs::read_to_string(&marker).map_err(io_err(&marker))?;
    let theirs: SweepMeta = serde_json::from_str(&text).map_err(|e| {
        format!(
            "{}: not a sweep's marker ({e}); it may be a run's folder",
            marker.display()
        )
    })?;
    if theirs != *meta {
        return Err(format!(
            "{dir}: the interrupted sweep there has other settings, so it cannot be resumed with these: {}",
            changes(out, &theirs, meta, scenario).join(", ")
        ));
    }
    let p = out.join("runs.csv");
    // Killed before even the header was written: no rows yet.
    let bytes = match std::fs::read(&p) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        r => r.map_err(io_err(&p))?,
    };
    let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let text =
        std::str::from_utf8(&bytes[..keep]).map_err(|_| format!("{}: not UTF-8", p.display()))?;
    let (keys, recs) = if text.is_empty() {
        (meta.grid.clone(), Vec::new())
    } else {
        stats::parse_csv(text).map_err(|e| format!("{}: {e}", p.display()))?
    };
    if keys != meta.grid {
        return Err(format!(
            "{}: its grid columns differ from this sweep's",
            p.display()
        ));
    }
    let got: Vec<u64> = recs.iter().map(|r| r.index).collect();
    if got.len() > indices.len() || got[..] != indices[..got.len()] {
        return Err(format!(
            "{}: its rows are not the first runs of this shard in order, so it cannot be resumed",
            p.display()
        ));
    }
    // Cut a torn last line; rewrite the header if even that was lost.
    if text.is_empty() {
        io::write_atomic(&p, &stats::csv_line(&stats::csv_header(&meta.grid)))
            .map_err(io_err(&p))?;
    } else {
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&p)
            .map_err(io_err(&p))?;
        f.set_len(keep as u64).map_err(io_err(&p))?;
    }
    Ok(Resumed::Partial(recs))
}

/// `jobs`, lowered (with a warning) so that the runs under way together stay within the
/// one-run memory limit of `check`: a sweep of 3 GiB runs must not run four at once.
fn jobs_within_memory(points: &[GridPoint], jobs: usize) -> usize {
    let per_run = points
        .iter()
        .map(|p| {
            let cells = (p.world.grid.width * p.world.grid.height) as f64;
            Budget::of(&p.scenario.scenario, cells).memory_bytes
        })
        .fold(0.0, f64::max);
    let fit = ((MAX_MEMORY / per_run).floor() as usize).max(1);
    if jobs > fit {
        eprintln!(
            "warning: --jobs {jobs} lowered to {fit}: each run needs about {} and the runs under way together may use at most {}",
            bytes(per_run),
            bytes(MAX_MEMORY)
        );
        return fit;
    }
    jobs
}

/// The bytes' hash of every input file the scenario (and each grid point) reads, keyed
/// by its path relative to the scenario's folder where it lies under it.
fn input_hashes(ls: &LoadedScenario, points: &[GridPoint]) -> BTreeMap<String, String> {
    let ((), read) = crate::scenario::record_inputs(|| {
        let _ = validate::validate(ls);
        for p in points.iter().filter(|p| !p.values.is_empty()) {
            let _ = validate::validate(&p.scenario);
        }
    });
    let root = match &ls.source {
        crate::scenario::Source::Dir(d) => Some(d.clone()),
        crate::scenario::Source::Embedded => None,
    };
    read.into_iter()
        .map(|(p, h)| {
            let rel = root
                .as_deref()
                .and_then(|r| p.strip_prefix(r).ok())
                .unwrap_or(&p);
            (rel.to_string_lossy().into_owned(), h)
        })
        .collect()
}

/// Run a sweep and write `runs.csv`, `summary.json`, `latency.png`, `roc.png`
/// (and `grid.csv`, `grid.png` for a grid).
pub fn sweep(
    ls: &LoadedScenario,
    world: &World,
    o: &SweepOptions,
) -> Result<stats::SweepSummary, String> {
    if o.runs == 0 {
        return Err("a sweep needs at least one run (--runs ≥ 1)".into());
    }
    if o.chain {
        chain::check_options(o)?;
    }
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-sweep", ls.scenario.name)));
    let out_dir = out.as_path();
    let points = grid::points(ls, world).map_err(|errors| {
        errors
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("\n")
    })?;
    let per = o.runs as u64;
    let total = o.runs * points.len();
    let shard = o.shard.unwrap_or(Shard { index: 1, count: 1 });
    let indices: Vec<u64> = (0..total as u64)
        .filter(|i| *i as usize % shard.count == shard.index - 1)
        .collect();
    let scenario = normalised(&ls.scenario);
    let inputs = input_hashes(ls, &points);
    let meta = SweepMeta {
        scenario: ls.scenario.name.clone(),
        version: crate::VERSION.into(),
        seed: ls.scenario.seed,
        detector: ls.scenario.detector.kind.as_str().into(),
        dt: ls.scenario.dt,
        runs: total,
        shard: format!("{}/{}", shard.index, shard.count),
        scenario_hash: scenario_hash(&scenario),
        grid: grid::keys(ls),
        points: points.len(),
        inputs,
    };
    let owned = if o.resume {
        io::folder::reopen(out_dir, io::Kind::Sweep, "sweep")?
    } else {
        own_sweep_folder(out_dir, "sweep")?
    };
    let mut acc = stats::Accumulator::default();
    let mut done = 0;
    if o.resume {
        match resume_state(out_dir, &meta, &scenario, &indices)? {
            Resumed::Complete(s) => return Ok(*s),
            Resumed::Partial(recs) => {
                done = recs.len();
                for r in &recs {
                    acc.add(r);
                }
            }
        }
    } else {
        start_fresh(out_dir, &meta, &scenario)?;
    }
    if o.resume {
        chain::check_resume_mode(out_dir, o.chain, done)?;
    }
    let runs_path = out_dir.join("runs.csv");
    // Unbuffered: each row is one write, flushed as it is made.
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&runs_path)
        .map_err(io_err(&runs_path))?;
    let todo = &indices[done..];
    let bar = crate::run::progress_bar(o.progress, todo.len() as u64, "runs");
    let mut written = 0usize;
    let mut write_error = None;
    if o.chain {
        match chain::run_chain(
            out_dir,
            &points,
            per,
            todo,
            done,
            &mut file,
            &mut acc,
            bar.as_ref(),
        ) {
            Ok(n) => written = n,
            Err(e) => write_error = Some(e),
        }
    } else {
        let jobs = o
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1);
        let jobs = jobs_within_memory(&points, jobs);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build()
            .map_err(|e| e.to_string())?;
        let preps: Vec<Prep> = points.iter().map(|_| Prep::new()).collect();
        let next = AtomicUsize::new(0);
        let stop = AtomicBool::new(false);
        std::thread::scope(|sc| {
            let (tx, rx) = std::sync::mpsc::channel::<(usize, RunRecord)>();
            for _ in 0..jobs.min(todo.len()) {
                let (tx, next, stop, pool, points, preps) =
                    (tx.clone(), &next, &stop, &pool, &points, &preps);
                sc.spawn(move || {
                    while !stop.load(Ordering::SeqCst) && !io::interrupted() {
                        let k = next.fetch_add(1, Ordering::SeqCst);
                        let Some(&g) = todo.get(k) else { break };
                        let rec = pool.install(|| grid_run(points, preps, per, g));
                        if tx.send((k, rec)).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(tx);
            // Rows in index order: hold early finishers until the rows before them are in.
            let mut pending = BTreeMap::new();
            for (k, rec) in rx {
                pending.insert(k, rec);
                while let Some(rec) = pending.remove(&written) {
                    if write_error.is_none()
                        && let Err(e) = file.write_all(&rec.csv_row())
                    {
                        write_error = Some(format!("{}: {e}", runs_path.display()));
                        stop.store(true, Ordering::SeqCst);
                    }
                    acc.add(&rec);
                    written += 1;
                    if let Some(b) = &bar {
                        b.inc(1);
                    }
                }
            }
        });
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    drop(file);
    if let Some(e) = write_error {
        return Err(e);
    }
    finish_sweep(
        out_dir,
        owned,
        meta,
        &acc,
        done,
        written,
        indices.len(),
        todo.len(),
    )
}

/// After the runs: refuse an interrupted sweep (its folder stays marked), else write the
/// summary and plots, mark the folder complete and release it.
#[allow(clippy::too_many_arguments)]
fn finish_sweep(
    out_dir: &Path,
    owned: io::OutputDir,
    meta: SweepMeta,
    acc: &stats::Accumulator,
    done: usize,
    written: usize,
    shard_runs: usize,
    todo: usize,
) -> Result<stats::SweepSummary, String> {
    if written < todo {
        return Err(format!(
            "interrupted after {} of this shard's {} runs; {} is marked INCOMPLETE; \
             continue with the same command and --resume",
            done + written,
            shard_runs,
            out_dir.display()
        ));
    }
    let summary = acc.summary(meta);
    stats::write_reports(out_dir, &summary, acc)
        .map_err(|e| format!("{}: {e}", out_dir.display()))?;
    io::mark_complete(out_dir).map_err(io_err(out_dir))?;
    owned.settle()?;
    Ok(summary)
}

/// Chained sweeps (`sweep --chain`): fleet learning over a sweep's runs.
///
/// Run k starts from the slip map runs 0…k−1 learned: the map run k−1 ended with,
/// which started from run k−2's, and so on (run 0 from the scenario's own
/// `[planner] slip_map`, else an empty map). After each run its map is written to
/// `maps/slip_map_<k>.yaml` + `.pgm` (atomically, before its row in `runs.csv`), and
/// run k+1 starts from exactly what that file holds (the map's cells as saved, so a
/// resumed chain gives the same bytes). Rules:
/// - `--jobs`: the runs go one at a time (run k needs run k−1's map); `--jobs 1` is
///   accepted, any other count refused.
/// - `--shard`: refused (a shard would need the maps of runs in other shards).
/// - `--resume`: continues after the last complete row from that run's saved map; a
///   chained sweep resumes only with `--chain`, and an unchained one never with it.
/// - `[sweep.grid]`: the points chain in index order (point by point, `--runs` each).
pub mod chain {
    use super::*;

    /// The saved map of run `k` in the sweep folder `out` (yaml, pgm).
    pub fn map_files(out: &Path, k: u64) -> (PathBuf, PathBuf) {
        let d = out.join("maps");
        (
            d.join(format!("slip_map_{k:05}.yaml")),
            d.join(format!("slip_map_{k:05}.pgm")),
        )
    }

    pub(super) fn check_options(o: &SweepOptions) -> Result<(), String> {
        if let Some(j) = o.jobs.filter(|&j| j != 1) {
            return Err(format!(
                "--chain runs one run at a time (run k starts from the slip map of the runs before it), so --jobs {j} is refused; leave --jobs out or give --jobs 1"
            ));
        }
        if let Some(sh) = o.shard.filter(|sh| sh.count > 1) {
            return Err(format!(
                "--chain cannot be split into shards (--shard {}/{}): run k starts from the slip map of every run before it, so one process runs them all, in order",
                sh.index, sh.count
            ));
        }
        Ok(())
    }

    /// A resumed sweep must be of the same mode as the one in `out`.
    pub(super) fn check_resume_mode(out: &Path, chain: bool, done: usize) -> Result<(), String> {
        let maps = out.join("maps");
        if !chain && maps.is_dir() {
            return Err(format!(
                "{}: holds a chained sweep (maps/); resume it with --chain",
                out.display()
            ));
        }
        if chain && done > 0 && !maps.is_dir() {
            return Err(format!(
                "{}: holds a sweep that was not chained (no maps/); resume it without --chain",
                out.display()
            ));
        }
        Ok(())
    }

    /// The grid run `k`'s map was saved as, read back.
    fn read_map(out: &Path, k: u64) -> Result<OccupancyGrid, String> {
        let (yaml, _) = map_files(out, k);
        let src = crate::scenario::Source::Dir(out.join("maps"));
        let rel = yaml.file_name().map(PathBuf::from).unwrap_or_default();
        let p = crate::world::map::read_yaml(&src, &rel).map_err(|e| {
            format!("{e} (the slip map of run {k}, which the next run of the chain starts from)")
        })?;
        crate::world::map::load_grid(&src, &p).map_err(|e| e.to_string())
    }

    /// Run `todo` (the indices after the `done` rows already written) one by one,
    /// each from the map of the one before; rows written in order. Rows written.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_chain(
        out: &Path,
        points: &[GridPoint],
        per: u64,
        todo: &[u64],
        done: usize,
        file: &mut std::fs::File,
        acc: &mut stats::Accumulator,
        bar: Option<&indicatif::ProgressBar>,
    ) -> Result<usize, String> {
        let maps = out.join("maps");
        std::fs::create_dir_all(&maps).map_err(io_err(&maps))?;
        let mut start: Option<OccupancyGrid> = match todo.first() {
            Some(&k) if done > 0 && k > 0 => Some(read_map(out, k - 1)?),
            _ => None,
        };
        let runs_path = out.join("runs.csv");
        let mut written = 0;
        for &g in todo {
            if io::interrupted() {
                break;
            }
            let i = (g / per) as usize;
            let p = &points[i];
            let s = &p.scenario.scenario;
            let (mut rec, map) = record_run(s, &p.world, None, g, g % per, None, start.as_ref());
            rec.grid = p.labels();
            // A run that failed passes its starting map on unchanged.
            let bounds = p.world.grid.bounds();
            let map = map.unwrap_or_else(|| match &start {
                Some(g0) => SlipMap::from_grid(g0, s.task.max_accel),
                None => SlipMap::for_run(s, &p.world),
            });
            let (yaml, pgm) = map_files(out, g);
            let name = pgm
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let (text, image) = map.to_files(bounds, &name)?;
            io::write_atomic(&pgm, &image).map_err(io_err(&pgm))?;
            io::write_atomic(&yaml, text.as_bytes()).map_err(io_err(&yaml))?;
            // The next run starts from what the file holds.
            start = Some(map.to_grid(bounds));
            file.write_all(&rec.csv_row())
                .map_err(|e| format!("{}: {e}", runs_path.display()))?;
            acc.add(&rec);
            written += 1;
            if let Some(b) = bar {
                b.inc(1);
            }
        }
        Ok(written)
    }
}

/// One shard folder as `sweep merge` reads it.
struct ShardDir {
    dir: PathBuf,
    meta: SweepMeta,
    scenario: serde_json::Value,
    records: Vec<RunRecord>,
}

fn read_shard(d: &Path) -> Result<ShardDir, String> {
    if io::is_incomplete(d) {
        return Err(format!(
            "{}: the sweep there is incomplete (interrupted, or still running); \
             finish it with the same command and --resume before merging",
            d.display()
        ));
    }
    let read = |name: &str| {
        let p = d.join(name);
        std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))
    };
    let (keys, records) = stats::parse_csv(&read("runs.csv")?)
        .map_err(|e| format!("{}: {e}", d.join("runs.csv").display()))?;
    let s: stats::SweepSummary = serde_json::from_str(&read("summary.json")?)
        .map_err(|e| format!("{}: {e}", d.join("summary.json").display()))?;
    let scenario: serde_json::Value = serde_json::from_str(&read("scenario.json")?)
        .map_err(|e| format!("{}: {e}", d.join("scenario.json").display()))?;
    if scenario_hash(&scenario) != s.meta.scenario_hash {
        return Err(format!(
            "{}: scenario.json does not match the hash in summary.json",
            d.display()
        ));
    }
    if keys != s.meta.grid {
        return Err(format!(
            "{}: the grid columns of runs.csv differ from summary.json",
            d.display()
        ));
    }
    check_indices(d, &s.meta, &records)?;
    Ok(ShardDir {
        dir: d.to_path_buf(),
        meta: s.meta,
        scenario,
        records,
    })
}

/// The rows of shard `meta.shard` ("I/N") must be exactly its runs: the indices
/// `i < runs` with `i mod N = I−1`, in order (not merely as many rows).
fn check_indices(d: &Path, meta: &SweepMeta, records: &[RunRecord]) -> Result<(), String> {
    let p = d.join("runs.csv");
    let shard: Shard = meta
        .shard
        .parse()
        .map_err(|e| format!("{}: summary.json: meta.shard: {e}", d.display()))?;
    let want = (0..meta.runs as u64).filter(|i| *i as usize % shard.count == shard.index - 1);
    let mut got = records.iter().map(|r| r.index);
    for (k, w) in want.enumerate() {
        match got.next() {
            Some(g) if g == w => {}
            Some(g) => {
                return Err(format!(
                    "{}: row {} holds run {g}, where shard {} of this sweep has run {w}",
                    p.display(),
                    k + 1,
                    meta.shard
                ));
            }
            None => {
                return Err(format!(
                    "{}: ends after {k} rows; shard {} of this sweep has run {w} next",
                    p.display(),
                    meta.shard
                ));
            }
        }
    }
    if let Some(g) = got.next() {
        return Err(format!(
            "{}: holds run {g} beyond the runs of shard {}",
            p.display(),
            meta.shard
        ));
    }
    Ok(())
}

/// `sweep merge DIR…`: combine shard folders into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<stats::SweepSummary, String> {
    let shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, _>>()?;
    let first = shards.first().ok_or("no shard folders given")?;
    for s in &shards[1..] {
        if s.meta.scenario_hash != first.meta.scenario_hash {
            let diff = scenario_differences(&first.scenario, &s.scenario);
            return Err(format!(
                "{}: belongs to another sweep than {}: their scenarios differ in {}",
                s.dir.display(),
                first.dir.display(),
                if diff.is_empty() {
                    "their hash only".to_string()
                } else {
                    diff.join(", ")
                }
            ));
        }
        let (mut a, mut b) = (first.meta.clone(), s.meta.clone());
        a.shard.clear();
        b.shard.clear();
        if a != b {
            return Err(format!(
                "{}: belongs to another sweep than {}: {}",
                s.dir.display(),
                first.dir.display(),
                meta_differences(&a, &b).join(", ")
            ));
        }
    }
    let mut meta = first.meta.clone();
    let scenario = first.scenario.clone();
    let mut owner: BTreeMap<u64, &Path> = BTreeMap::new();
    for s in &shards {
        for r in &s.records {
            if let Some(prev) = owner.insert(r.index, &s.dir) {
                return Err(format!(
                    "run {} appears in both {} and {}",
                    r.index,
                    prev.display(),
                    s.dir.display()
                ));
            }
        }
    }
    if owner.len() != meta.runs {
        let missing: Vec<String> = (0..meta.runs as u64)
            .filter(|i| !owner.contains_key(i))
            .take(5)
            .map(|i| i.to_string())
            .collect();
        return Err(format!(
            "the shards hold {} of the sweep's {} runs (missing runs {}…); is a shard folder left out?",
            owner.len(),
            meta.runs,
            missing.join(", ")
        ));
    }
    let mut records: Vec<RunRecord> = shards.into_iter().flat_map(|s| s.records).collect();
    records.sort_by_key(|r| r.index);
    meta.shard = "1/1".into();
    if let Ok(o) = std::fs::canonicalize(out) {
        for s in dirs {
            if std::fs::canonicalize(s).is_ok_and(|c| c == o) {
                return Err(format!(
                    "{}: is one of the shards being merged; merge into another folder",
                    out.display()
                ));
            }
        }
    }
    let owned = own_sweep_folder(out, "merge")?;
    start_fresh(out, &meta, &scenario)?;
    let mut csv = stats::csv_line(&stats::csv_header(&meta.grid));
    let mut acc = stats::Accumulator::default();
    for r in &records {
        csv.extend(r.csv_row());
        acc.add(r);
    }
    let p = out.join("runs.csv");
    io::write_atomic(&p, &csv).map_err(io_err(&p))?;
    let summary = acc.summary(meta);
    stats::write_reports(out, &summary, &acc).map_err(|e| format!("{}: {e}", out.display()))?;
    io::mark_complete(out).map_err(io_err(out))?;
    owned.settle()?;
    Ok(summary)
}

/// Print a finished sweep (or folder replay); exit code 1 when runs failed.
pub fn report(s: &stats::SweepSummary, what: &str) -> u8 {
    print!("{}", s.text());
    println!("  {what}");
    if s.failed > 0 {
        eprintln!(
            "error: {} of {} runs failed to complete (see the status and error columns of runs.csv)",
            s.failed, s.runs
        );
        1
    } else {
        0
    }
}

/// `slipwatch sweep`: returns the process exit code.
pub fn sweep_command(scenario: &Path, o: SweepOptions) -> u8 {
    let Some(ls) = crate::run::load_or_report(Some(scenario)) else {
        return 1;
    };
    let Some(world) = crate::run::validate_or_report(&ls) else {
        return 1;
    };
    io::handle_interrupts(true);
    let t0 = std::time::Instant::now();
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-sweep", ls.scenario.name)));
    match sweep(&ls, &world, &o) {
        Ok(s) => {
            let secs = t0.elapsed().as_secs_f64();
            report(
                &s,
                &format!(
                    "{} runs in {secs:.1} s ({:.2} runs/s); outputs in {}",
                    s.runs,
                    s.runs as f64 / secs,
                    out.display()
                ),
            )
        }
        Err(e) => {
            eprintln!("error: {e}");
            if io::interrupted() { 130 } else { 1 }
        }
    }
}

/// `slipwatch sweep merge`: returns the process exit code.
pub fn merge_command(dirs: &[PathBuf], out: &Path) -> u8 {
    match merge(dirs, out) {
        Ok(s) => report(&s, &format!("merged into {}", out.display())),
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points_with(particles: usize, duration: f64) -> Vec<GridPoint> {
        let mut ls = LoadedScenario::embedded_default();
        ls.scenario.filter.particles = particles;
        ls.scenario.duration = duration;
        let world = World::build(&ls).unwrap();
        grid::points(&ls, &world).unwrap()
    }

    #[test]
    fn parallel_runs_share_the_one_run_memory_limit() {
        // The default run needs a few MB: every requested job runs.
        assert_eq!(jobs_within_memory(&points_with(1000, 60.0), 8), 8);
        // 10⁶ particles over 10⁶ steps: ~0.7 GB a run, so at most 6 at once in 4 GiB.
        let big = points_with(1_000_000, 100_000.0);
        let per_run = Budget::of(&big[0].scenario.scenario, 0.0).memory_bytes;
        let fit = jobs_within_memory(&big, 8);
        assert!((1..8).contains(&fit), "{fit}");
        assert!(
            fit as f64 * per_run <= MAX_MEMORY,
            "{fit} × {}",
            bytes(per_run)
        );
        assert!((fit + 1) as f64 * per_run > MAX_MEMORY * 0.95);
        assert_eq!(jobs_within_memory(&big, 1), 1);
    }
}

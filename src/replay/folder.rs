//! `slipwatch replay DIR`: every log of a folder replayed and scored like a sweep.
//!
//! The logs are the folder's `*.csv` and `*.mcap` files (not `*.labels.csv`), in
//! byte order of their names, so the row order never depends on the file system.
//! Log `NAME.csv` (or `NAME.mcap`) takes its fault labels from `NAME.labels.csv` beside
//! it when there is one (else from its `fault` column, else it is unlabelled). Each is
//! replayed into its own run folder `OUT/NAME/` (the outputs of a single replay), and
//! becomes row `index` of the sweep's `runs.csv` ([`stats::RunRecord`], with one column
//! after the sweep's fixed ones, `log`, where a grid sweep has its keys); the sweep's
//! `summary.json` and plots ([`stats::write_reports`]) cover them. A log that cannot be
//! read or replayed is a failed row with its error, as a failed run of a sweep is, and
//! the others go on.

use super::{ReplayOptions, labels, read_log, replay_scored, run_options};
use crate::run::{io, own_run_folder, write_outputs};
use crate::scenario::Scenario;
use crate::sweep::monte_carlo::{self, SWEEP_OUTPUTS};
use crate::sweep::stats::{self, Accumulator, RunRecord, SweepMeta, SweepSummary};
use crate::world::World;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The extra `runs.csv` column of a folder replay: the log's file name.
pub const LOG_COLUMN: &str = "log";

/// The label file of log `path`: `NAME.labels.csv` beside `NAME.csv` / `NAME.mcap`.
pub fn labels_of(path: &Path) -> PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!("{stem}.labels.csv"))
}

/// The logs of `dir`, sorted by name; an error when it holds none or two share a name.
pub fn logs(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let p = e.map_err(|e| format!("{}: {e}", dir.display()))?.path();
        let name = p.file_name().unwrap_or_default().to_string_lossy();
        let log = matches!(p.extension().and_then(|e| e.to_str()), Some("csv" | "mcap"))
            && !name.ends_with(".labels.csv");
        if log && p.is_file() {
            found.push(p);
        }
    }
    found.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    if found.is_empty() {
        return Err(format!(
            "{}: no logs (*.csv or *.mcap) in the folder",
            dir.display()
        ));
    }
    let mut stems: BTreeMap<String, &Path> = BTreeMap::new();
    for p in &found {
        let stem = p
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        if let Some(q) = stems.insert(stem.clone(), p) {
            return Err(format!(
                "{} and {} would both write {stem}/: rename one",
                q.display(),
                p.display()
            ));
        }
    }
    Ok(found)
}

/// Replay log `path` into `out/NAME/` as row `index`; its record (a failed one with
/// the error when it could not be read or replayed).
fn one(
    path: &Path,
    out: &Path,
    s: &Scenario,
    world: &World,
    o: &ReplayOptions,
    index: u64,
) -> RunRecord {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let result = (|| {
        let log = read_log(path, &o.topics, s.dt)?;
        let lp = labels_of(path);
        let file = lp.is_file().then(|| labels::read(&lp)).transpose()?;
        let dir = out.join(path.file_stem().unwrap_or_default());
        let owned = own_run_folder(&dir)?;
        let r = replay_scored(
            s,
            world,
            log,
            file.as_deref(),
            &run_options(s, &dir, false),
            index,
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
        write_outputs(&dir, world, s, &r.data)
            .and_then(|()| io::mark_complete(&dir))
            .map_err(|e| format!("writing outputs to {}: {e}", dir.display()))?;
        owned.settle()?;
        Ok::<_, String>(r.record)
    })();
    let mut rec = result.unwrap_or_else(|e| {
        let mut r = RunRecord::new(index, s.seed, None);
        r.fault = stats::UNLABELLED.into();
        r.error = Some(e);
        r
    });
    rec.grid = vec![name.into_owned()];
    rec
}

/// Replay every log of `dir` into `out` (see the module doc): the sweep's summary.
pub fn replay_folder(
    dir: &Path,
    out: &Path,
    s: &Scenario,
    world: &World,
    o: &ReplayOptions,
) -> Result<SweepSummary, String> {
    if o.labels.is_some() {
        return Err(format!(
            "--labels names one log's labels; for the folder {}, put NAME.labels.csv beside each log NAME.csv or NAME.mcap",
            dir.display()
        ));
    }
    let logs = logs(dir)?;
    let mut claim: Vec<String> = SWEEP_OUTPUTS.iter().map(|s| s.to_string()).collect();
    for p in &logs {
        claim.push(format!(
            "{}/",
            p.file_stem().unwrap_or_default().to_string_lossy()
        ));
    }
    let claim: Vec<&str> = claim.iter().map(String::as_str).collect();
    let keep: Vec<PathBuf> = crate::scenario::inputs_read().into_keys().collect();
    let owned = io::folder::take(
        out,
        &io::Claim {
            kind: io::Kind::Sweep,
            command: "replay",
            outputs: &claim,
            keep: &keep,
        },
    )?;
    let io_err = |p: &Path, e: std::io::Error| format!("{}: {e}", p.display());
    let mut inputs = BTreeMap::new();
    for p in &logs {
        for f in [p.clone(), labels_of(p)] {
            if let Ok(bytes) = std::fs::read(&f) {
                let name = f
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                inputs.insert(name, monte_carlo::fnv_hex(&bytes));
            }
        }
    }
    let scenario = monte_carlo::normalised(s);
    let meta = SweepMeta {
        scenario: s.name.clone(),
        version: crate::VERSION.into(),
        seed: s.seed,
        detector: s.detector.kind.as_str().into(),
        dt: s.dt,
        runs: logs.len(),
        shard: "1/1".into(),
        scenario_hash: monte_carlo::scenario_hash(&scenario),
        grid: Vec::new(),
        points: 1,
        inputs,
    };
    let note = serde_json::to_string_pretty(&meta).map_err(|e| e.to_string())? + "\n";
    io::mark_incomplete(out, &note).map_err(|e| io_err(out, e))?;
    let sj = serde_json::to_string_pretty(&scenario).map_err(|e| e.to_string())? + "\n";
    let p = out.join("scenario.json");
    io::write_atomic(&p, sj.as_bytes()).map_err(|e| io_err(&p, e))?;
    let bar = crate::run::progress_bar(true, logs.len() as u64, "logs");
    let mut csv = stats::csv_line(&stats::csv_header(&[LOG_COLUMN.to_string()]));
    let mut acc = Accumulator::default();
    for (i, p) in logs.iter().enumerate() {
        let rec = one(p, out, s, world, o, i as u64);
        csv.extend(rec.csv_row());
        acc.add(&rec);
        if let Some(b) = &bar {
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let p = out.join("runs.csv");
    io::write_atomic(&p, &csv).map_err(|e| io_err(&p, e))?;
    let summary = acc.summary(meta);
    stats::write_reports(out, &summary, &acc).map_err(|e| io_err(out, e))?;
    io::mark_complete(out).map_err(|e| io_err(out, e))?;
    owned.settle()?;
    Ok(summary)
}

/// `slipwatch replay DIR --scenario FILE [-o OUT]`: the exit code (1 when a log failed).
pub fn command(dir: &Path, s: &Scenario, world: &World, o: &ReplayOptions) -> u8 {
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-replays", s.name)));
    io::handle_interrupts(false);
    match replay_folder(dir, &out, s, world, o) {
        Ok(summary) => monte_carlo::report(
            &summary,
            &format!(
                "{} logs of {}; outputs in {}",
                summary.runs,
                dir.display(),
                out.display()
            ),
        ),
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

//! `slipwatch sweep`: Monte-Carlo runs over seeds and random faults.
//!
//! Run `i` gets seed `rng::run_seed(scenario.seed, i)` and draws its fault
//! (kind, wheel, onset, duration, μ or gains) from its own stream, so a run's
//! result depends only on the scenario and `i` — not on `--jobs` or on the
//! shard it lands in. Shard `I/N` runs the indices `i ≡ I−1 (mod N)`;
//! `sweep merge` concatenates shards, sorts by index and recomputes the
//! summary with the same code, so merged shards equal the unsharded sweep.
//! Results stream to `runs.csv` chunk by chunk: memory stays flat in N.

use super::stats::{self, RunRecord};
use crate::rng;
use crate::run::{LoopOptions, io, simulate};
use crate::scenario::{
    FaultKind, FaultSpec, LoadedScenario, Scenario, TimeSpec, WheelSel, validate,
};
use crate::world::World;
use rand::RngExt;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Runs simulated in parallel before their rows are written.
const CHUNK: usize = 32;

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
    let kind = *p.kinds.get(kind_index)?;
    if !faulty {
        return None;
    }
    let mut f = FaultSpec {
        kind,
        wheel,
        start: TimeSpec::Fixed(start),
        duration: TimeSpec::Fixed(duration),
        friction: None,
        torque_gain: None,
        torque_bias: None,
        speed_gain: None,
        speed_bias: None,
        stuck: None,
    };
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
    }
    Some(f)
}

/// The scenario of run `index`.
pub fn run_scenario(base: &Scenario, index: u64) -> Scenario {
    let mut s = base.clone();
    s.seed = rng::run_seed(base.seed, index);
    s.faults = draw_fault(&s, s.seed).into_iter().collect();
    s
}

/// Simulate run `index` and reduce it to a record.
pub fn one_run(base: &Scenario, world: &World, index: u64) -> RunRecord {
    let s = run_scenario(base, index);
    let fault = s.faults.first();
    let mut rec = RunRecord::new(index, s.seed, fault);
    match simulate(&s, world, &LoopOptions::default()) {
        Ok(data) => rec.fill(&data, s.dt),
        Err(e) => rec.error = Some(e),
    }
    rec
}

/// Options of a sweep.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    pub runs: usize,
    pub jobs: Option<usize>,
    pub shard: Option<Shard>,
    /// Output folder; `None` in [`sweep_command`] means `out/<name>-sweep/`.
    pub out: Option<PathBuf>,
    pub progress: bool,
}

/// Run a sweep and write `runs.csv`, `summary.json`, `latency.png`, `roc.png`.
pub fn sweep(
    ls: &LoadedScenario,
    world: &World,
    o: &SweepOptions,
) -> Result<stats::SweepSummary, String> {
    let out = o
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(format!("{}-sweep", ls.scenario.name)));
    let o = &SweepOptions {
        out: Some(out.clone()),
        ..o.clone()
    };
    let out_dir = out.as_path();
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let shard = o.shard.unwrap_or(Shard { index: 1, count: 1 });
    let indices: Vec<u64> = (0..o.runs as u64)
        .filter(|i| *i as usize % shard.count == shard.index - 1)
        .collect();
    let runs_path = out_dir.join("runs.csv");
    let tmp = out_dir.join(".runs.csv.partial");
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?,
    );
    writeln!(file, "{}", stats::CSV_HEADER).map_err(|e| e.to_string())?;
    let bar = crate::run::step_loop::progress_bar(o.progress, indices.len() as u64, "runs");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.jobs.unwrap_or(0))
        .build()
        .map_err(|e| e.to_string())?;
    let mut acc = stats::Accumulator::default();
    for chunk in indices.chunks(CHUNK) {
        let recs: Vec<RunRecord> = pool.install(|| {
            chunk
                .par_iter()
                .map(|&i| {
                    let r = one_run(&ls.scenario, world, i);
                    if let Some(b) = &bar {
                        b.inc(1);
                    }
                    r
                })
                .collect()
        });
        for r in &recs {
            writeln!(file, "{}", r.csv_row()).map_err(|e| e.to_string())?;
            acc.add(r);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    file.flush().map_err(|e| e.to_string())?;
    drop(file);
    std::fs::rename(&tmp, &runs_path).map_err(|e| format!("{}: {e}", runs_path.display()))?;
    let meta = stats::SweepMeta {
        scenario: ls.scenario.name.clone(),
        seed: ls.scenario.seed,
        detector: ls.scenario.detector.kind.as_str().into(),
        dt: ls.scenario.dt,
        runs: o.runs,
        shard: format!("{}/{}", shard.index, shard.count),
    };
    let summary = acc.summary(meta);
    stats::write_reports(out_dir, &summary, &acc)
        .map_err(|e| format!("{}: {e}", out_dir.display()))?;
    Ok(summary)
}

/// `sweep merge DIR…`: combine shard folders into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<stats::SweepSummary, String> {
    let mut records = Vec::new();
    let mut meta: Option<stats::SweepMeta> = None;
    for d in dirs {
        let text = std::fs::read_to_string(d.join("runs.csv"))
            .map_err(|e| format!("{}: {e}", d.join("runs.csv").display()))?;
        records.extend(
            stats::parse_csv(&text)
                .map_err(|e| format!("{}: {e}", d.join("runs.csv").display()))?,
        );
        let m: stats::SweepSummary = serde_json::from_str(
            &std::fs::read_to_string(d.join("summary.json"))
                .map_err(|e| format!("{}: {e}", d.join("summary.json").display()))?,
        )
        .map_err(|e| format!("{}: {e}", d.join("summary.json").display()))?;
        if let Some(prev) = &meta
            && (prev.scenario != m.meta.scenario
                || prev.seed != m.meta.seed
                || prev.runs != m.meta.runs)
        {
            return Err(format!(
                "{}: belongs to another sweep ({} seed {})",
                d.display(),
                m.meta.scenario,
                m.meta.seed
            ));
        }
        meta = Some(m.meta);
    }
    let mut meta = meta.ok_or("no shard folders given")?;
    records.sort_by_key(|r| r.index);
    let n = records.len();
    records.dedup_by_key(|r| r.index);
    if records.len() != n {
        return Err("the same run appears in two shards".into());
    }
    if records.len() != meta.runs {
        return Err(format!(
            "shards hold {} of the sweep's {} runs",
            records.len(),
            meta.runs
        ));
    }
    meta.shard = "1/1".into();
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut csv = String::from(stats::CSV_HEADER);
    csv.push('\n');
    let mut acc = stats::Accumulator::default();
    for r in &records {
        csv += &r.csv_row();
        csv.push('\n');
        acc.add(r);
    }
    io::write_atomic(&out.join("runs.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    let summary = acc.summary(meta);
    stats::write_reports(out, &summary, &acc).map_err(|e| e.to_string())?;
    Ok(summary)
}

/// `slipwatch sweep`: returns the process exit code.
pub fn sweep_command(scenario: &Path, o: SweepOptions) -> u8 {
    let Some(ls) = crate::run::load_or_report(Some(scenario)) else {
        return 1;
    };
    let world = match validate::validate(&ls) {
        Ok((w, _)) => w,
        Err(errors) => {
            for e in errors {
                eprintln!("error: {e}");
            }
            return 1;
        }
    };
    let t0 = std::time::Instant::now();
    match sweep(&ls, &world, &o) {
        Ok(s) => {
            print!("{}", s.text());
            let secs = t0.elapsed().as_secs_f64();
            let out = o
                .out
                .clone()
                .unwrap_or_else(|| Path::new("out").join(format!("{}-sweep", ls.scenario.name)));
            println!(
                "  {} runs in {secs:.1} s ({:.2} runs/s); outputs in {}",
                s.runs,
                s.runs as f64 / secs,
                out.display()
            );
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

/// `slipwatch sweep merge`: returns the process exit code.
pub fn merge_command(dirs: &[PathBuf], out: &Path) -> u8 {
    match merge(dirs, out) {
        Ok(s) => {
            print!("{}", s.text());
            println!("  merged into {}", out.display());
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

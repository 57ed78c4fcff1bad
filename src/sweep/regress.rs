//! `slipwatch test PATH…`: scenario regression tests.
//!
//! Every `*.toml` under the given files or folders is parsed as TOML; one with
//! an `expect` table (in any TOML spelling: `[expect]`, `[ expect ]`,
//! `expect = { … }`, dotted `expect.x = …`) is run (in parallel, with rayon)
//! and its expectations checked; one without is reported as skipped, never
//! dropped silently;
//! results print in a fixed order whatever the scheduling. `--junit FILE`
//! writes a JUnit XML report.

use super::expect::{self, Failure};
use crate::run::{LoopOptions, simulate};
use crate::scenario::{ConfigError, LoadedScenario, validate};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The outcome of one scenario file.
#[derive(Debug, Clone)]
pub enum Outcome {
    Pass,
    /// Expectations that failed.
    Fail(Vec<Failure>),
    /// The file is invalid or the run could not complete.
    Error(String),
    /// Needs files that are not here (e.g. `../shared` maps).
    Skipped(String),
}

#[derive(Debug, Clone)]
pub struct CaseResult {
    pub file: PathBuf,
    pub name: String,
    pub outcome: Outcome,
    pub seconds: f64,
    /// One-line summary of the run (latency, errors) when it ran.
    pub detail: String,
}

/// Scenario files under `paths`: files as given, folders searched recursively for
/// `*.toml`; sorted for a stable order. Whether a file has expectations is decided by
/// [`has_expect`] when it runs.
pub fn collect(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            walk(p, &mut out).map_err(|e| format!("{}: {e}", p.display()))?;
        } else if p.exists() {
            out.push(p.clone());
        } else {
            return Err(format!("{}: no such file or folder", p.display()));
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let p = entry?.path();
        if p.is_dir() {
            walk(&p, out)?;
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
    Ok(())
}

/// Whether `file` parses as TOML with a top-level `expect` key (a wrong type is
/// then a load error); `None` when it
/// cannot be read or parsed (then loading it reports the error with its line).
pub fn has_expect(file: &Path) -> Option<bool> {
    let text = std::fs::read_to_string(file).ok()?;
    let table = text.parse::<toml::Table>().ok()?;
    Some(table.contains_key("expect"))
}

/// Missing inputs that mean "skip" rather than "fail": files under a `shared` folder
/// (the optional Nav2 maps) that is itself absent.
fn missing_shared(errors: &[ConfigError]) -> Option<String> {
    errors.iter().find_map(|e| {
        let missing = e.missing.as_deref()?;
        let root = crate::shared_data::absent_shared_root(missing)?;
        Some(format!(
            "needs the shared data folder {} (for {}), which is absent",
            root.display(),
            missing.display()
        ))
    })
}

/// Run one scenario file and check its expectations.
pub fn run_case(file: &Path) -> CaseResult {
    let t0 = Instant::now();
    let mut name = file.display().to_string();
    if has_expect(file) == Some(false) {
        return CaseResult {
            file: file.to_path_buf(),
            name,
            outcome: Outcome::Skipped("no [expect] table, so nothing to check".into()),
            seconds: t0.elapsed().as_secs_f64(),
            detail: String::new(),
        };
    }
    let (outcome, detail) = match validate::load(file) {
        Err(errors) => match missing_shared(&errors) {
            Some(why) => (Outcome::Skipped(why), String::new()),
            None => (Outcome::Error(join(&errors)), String::new()),
        },
        Ok(ls) => {
            name = ls.scenario.name.clone();
            run_loaded(&ls)
        }
    };
    CaseResult {
        file: file.to_path_buf(),
        name,
        outcome,
        seconds: t0.elapsed().as_secs_f64(),
        detail,
    }
}

fn join(errors: &[ConfigError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

fn run_loaded(ls: &LoadedScenario) -> (Outcome, String) {
    let world = match validate::validate(ls) {
        Ok((w, report)) => {
            validate::print_warnings(&report.warnings);
            w
        }
        Err(errors) => {
            return match missing_shared(&errors) {
                Some(why) => (Outcome::Skipped(why), String::new()),
                None => (Outcome::Error(join(&errors)), String::new()),
            };
        }
    };
    let Some(expect) = &ls.scenario.expect else {
        return (
            Outcome::Error("has no [expect] table".into()),
            String::new(),
        );
    };
    match simulate(&ls.scenario, &world, &LoopOptions::default()) {
        Err(e) => (Outcome::Error(e), String::new()),
        Ok(data) => {
            let s = &data.summary;
            let detail = format!(
                "onset {}, detection {}, latency {}, nominal error {:.4} m",
                s.fault_onset_step.map_or("-".into(), |k| k.to_string()),
                s.detection
                    .as_ref()
                    .map_or("-".into(), |d| d.step.to_string()),
                s.detection
                    .as_ref()
                    .and_then(|d| d.latency_steps)
                    .map_or("-".into(), |l| l.to_string()),
                s.error.mean_nominal_m
            );
            let failures = expect::check(expect, s);
            (
                if failures.is_empty() {
                    Outcome::Pass
                } else {
                    Outcome::Fail(failures)
                },
                detail,
            )
        }
    }
}

/// Run all cases, in parallel, results in input order.
pub fn run_all(files: &[PathBuf], jobs: Option<usize>) -> Vec<CaseResult> {
    let work = || files.par_iter().map(|f| run_case(f)).collect::<Vec<_>>();
    match jobs.and_then(|j| rayon::ThreadPoolBuilder::new().num_threads(j).build().ok()) {
        Some(pool) => pool.install(work),
        None => work(),
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JUnit XML for CI systems.
pub fn junit(results: &[CaseResult]) -> String {
    let failures = results
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Fail(_)))
        .count();
    let errors = results
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Error(_)))
        .count();
    let skipped = results
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Skipped(_)))
        .count();
    let total: f64 = results.iter().map(|r| r.seconds).sum();
    let mut x = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"slipwatch\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{total:.3}\">\n",
        results.len()
    );
    for r in results {
        x += &format!(
            "  <testcase classname=\"slipwatch.scenario\" name=\"{}\" file=\"{}\" time=\"{:.3}\"",
            xml_escape(&r.name),
            xml_escape(&r.file.display().to_string()),
            r.seconds
        );
        match &r.outcome {
            Outcome::Pass => x += "/>\n",
            Outcome::Fail(f) => {
                let msg = f
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ");
                x += &format!(
                    ">\n    <failure message=\"{}\"/>\n  </testcase>\n",
                    xml_escape(&msg)
                );
            }
            Outcome::Error(e) => {
                x += &format!(
                    ">\n    <error message=\"{}\"/>\n  </testcase>\n",
                    xml_escape(e)
                )
            }
            Outcome::Skipped(w) => {
                x += &format!(
                    ">\n    <skipped message=\"{}\"/>\n  </testcase>\n",
                    xml_escape(w)
                )
            }
        }
    }
    x + "</testsuite>\n"
}

/// `slipwatch test`: returns the process exit code.
pub fn test_command(paths: &[PathBuf], junit_path: Option<&Path>, jobs: Option<usize>) -> u8 {
    let files = match collect(paths) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return 1;
        }
    };
    if !files.iter().any(|f| has_expect(f) != Some(false)) {
        for f in &files {
            println!(
                "SKIP {}: no [expect] table, so nothing to check",
                f.display()
            );
        }
        eprintln!("error: no scenario with an [expect] table under the given paths");
        return 1;
    }
    let results = run_all(&files, jobs);
    let (mut pass, mut fail, mut skip) = (0, 0, 0);
    for r in &results {
        let ran = |tag: &str| {
            let (file, name, secs, detail) = (r.file.display(), &r.name, r.seconds, &r.detail);
            println!("{tag} {file} ({name}) {secs:.1} s: {detail}");
        };
        match &r.outcome {
            Outcome::Pass => {
                pass += 1;
                ran("PASS");
            }
            Outcome::Fail(f) => {
                fail += 1;
                ran("FAIL");
                for x in f {
                    println!("     {x}");
                }
            }
            Outcome::Error(e) => {
                fail += 1;
                println!("FAIL {}: {e}", r.file.display());
            }
            Outcome::Skipped(w) => {
                skip += 1;
                println!("SKIP {}: {w}", r.file.display());
            }
        }
    }
    println!("scenarios: {pass} passed, {fail} failed, {skip} skipped");
    if let Some(p) = junit_path
        && let Err(e) = crate::io::write_atomic(p, junit(&results).as_bytes())
    {
        eprintln!("error: writing {}: {e}", p.display());
        return 1;
    }
    u8::from(fail > 0)
}

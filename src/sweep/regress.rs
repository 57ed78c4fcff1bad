//! `slipwatch test PATH…`: scenario regression tests.
//!
//! Every `*.toml` under the given files or folders is parsed as TOML; one with
//! an `expect` table (in any TOML spelling: `[expect]`, `[ expect ]`,
//! `expect = { … }`, dotted `expect.x = …`) is run (in parallel, with rayon)
//! and its expectations checked. A file either runs, or is skipped for having no
//! expectations at all (and only if `check` accepts it), or fails: a file `check`
//! refuses fails whether or not it has an `expect` table, and an empty `[expect]`,
//! which would check nothing, fails too. Folders are searched for `*.toml` in any
//! letter case; links to folders are not followed (a link loop cannot repeat or hang
//! the suite), links to files are, and a file reached twice runs once. Results print
//! in a fixed order whatever the scheduling. `--junit FILE`
//! writes a JUnit XML report.

use super::expect::{self, Failure};
use crate::run::{LoopOptions, simulate};
use crate::scenario::{ConfigError, LoadedScenario, validate};
use quick_xml::Writer;
use quick_xml::events::{BytesDecl, Event};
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
    // One file reached by two paths (a link, `a/../a`) runs once.
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|p| seen.insert(std::fs::canonicalize(p).unwrap_or_else(|_| p.clone())));
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let p = entry.path();
        let is_link = entry.file_type()?.is_symlink();
        if p.is_dir() {
            if !is_link {
                walk(&p, out)?;
            }
        } else if p
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
        {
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
    let no_expect = has_expect(file) == Some(false);
    // A scenario's zone file beside it is checked as `check` would, not run.
    if validate::is_zone_file(file) {
        let outcome = match validate::check_zone_file(file) {
            Ok(_) => Outcome::Skipped("a slip-zone file (checked), not a scenario".into()),
            Err(errors) => Outcome::Error(join(&errors)),
        };
        return CaseResult {
            file: file.to_path_buf(),
            name,
            outcome,
            seconds: t0.elapsed().as_secs_f64(),
            detail: String::new(),
        };
    }
    let (outcome, detail) = match validate::load(file) {
        // Skipped only if `check` accepts it: a misspelt `[expects]` fails here.
        Ok(ls) if no_expect => match validate::validate(&ls) {
            Ok(_) => (
                Outcome::Skipped("no [expect] table, so nothing to check".into()),
                String::new(),
            ),
            Err(errors) => match missing_shared(&errors) {
                Some(why) => (Outcome::Skipped(why), String::new()),
                None => (Outcome::Error(join(&errors)), String::new()),
            },
        },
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
    if serde_json::to_value(expect).is_ok_and(|v| {
        v.as_object()
            .is_some_and(|m| m.values().all(|x| x.is_null()))
    }) {
        return (
            Outcome::Error(format!(
                "{}: expect: the table is empty, so it would check nothing; give an expectation \
                 (e.g. `detected = true`) or remove the table",
                ls.file.display()
            )),
            String::new(),
        );
    }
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

/// XML 1.0 cannot carry most control characters, even escaped: replace them.
fn xml_text(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '\t' | '\n' | '\r' => c,
            c if c.is_control() => '\u{fffd}',
            c => c,
        })
        .collect()
}

/// JUnit XML for CI systems, written by quick-xml (which escapes the attributes).
pub fn junit(results: &[CaseResult]) -> String {
    let count = |f: fn(&Outcome) -> bool| results.iter().filter(|r| f(&r.outcome)).count();
    let failures = count(|o| matches!(o, Outcome::Fail(_)));
    let errors = count(|o| matches!(o, Outcome::Error(_)));
    let skipped = count(|o| matches!(o, Outcome::Skipped(_)));
    let total: f64 = results.iter().map(|r| r.seconds).sum();
    let counts = [
        results.len().to_string(),
        failures.to_string(),
        errors.to_string(),
        skipped.to_string(),
        format!("{total:.3}"),
    ];
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    let written = w
        .write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .and_then(|()| {
            w.create_element("testsuite")
                .with_attributes([
                    ("name", "slipwatch"),
                    ("tests", counts[0].as_str()),
                    ("failures", counts[1].as_str()),
                    ("errors", counts[2].as_str()),
                    ("skipped", counts[3].as_str()),
                    ("time", counts[4].as_str()),
                ])
                .write_inner_content(|w| results.iter().try_for_each(|r| testcase(w, r)))
                .map(|_| ())
        });
    // Writing into a Vec cannot fail.
    written.expect("in-memory XML write");
    let mut xml = String::from_utf8(w.into_inner()).expect("quick-xml writes UTF-8");
    xml.push('\n');
    xml
}

fn testcase(w: &mut Writer<Vec<u8>>, r: &CaseResult) -> std::io::Result<()> {
    let name = xml_text(&r.name);
    let file = xml_text(&r.file.display().to_string());
    let time = format!("{:.3}", r.seconds);
    let case = w.create_element("testcase").with_attributes([
        ("classname", "slipwatch.scenario"),
        ("name", name.as_str()),
        ("file", file.as_str()),
        ("time", time.as_str()),
    ]);
    let (tag, message) = match &r.outcome {
        Outcome::Pass => return case.write_empty().map(|_| ()),
        Outcome::Fail(f) => (
            "failure",
            f.iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; "),
        ),
        Outcome::Error(e) => ("error", e.clone()),
        Outcome::Skipped(why) => ("skipped", why.clone()),
    };
    let message = xml_text(&message);
    case.write_inner_content(|w| {
        w.create_element(tag)
            .with_attribute(("message", message.as_str()))
            .write_empty()
            .map(|_| ())
    })
    .map(|_| ())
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
    if pass + fail == 0 {
        eprintln!("error: no scenario with an [expect] table under the given paths");
        return 1;
    }
    if let Some(p) = junit_path
        && let Err(e) = crate::io::write_atomic(p, junit(&results).as_bytes())
    {
        eprintln!("error: writing {}: {e}", p.display());
        return 1;
    }
    u8::from(fail > 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use quick_xml::Reader;
    use quick_xml::events::attributes::Attribute;

    fn case(name: &str, outcome: Outcome) -> CaseResult {
        CaseResult {
            file: PathBuf::from(format!("maps/{name}.toml")),
            name: name.into(),
            outcome,
            seconds: 0.25,
            detail: String::new(),
        }
    }

    /// Every element and its attributes, as an XML parser reads them back.
    fn parse(xml: &str) -> Vec<(String, Vec<(String, String)>)> {
        let mut reader = Reader::from_str(xml);
        let mut out = Vec::new();
        loop {
            match reader.read_event().expect("well-formed XML") {
                Event::Eof => return out,
                Event::Start(e) | Event::Empty(e) => {
                    let attrs = e
                        .attributes()
                        .map(|a| {
                            let a: Attribute = a.expect("attribute");
                            let value = a.unescape_value().expect("escaped value").into_owned();
                            (String::from_utf8_lossy(a.key.as_ref()).into_owned(), value)
                        })
                        .collect();
                    out.push((
                        String::from_utf8_lossy(e.name().as_ref()).into_owned(),
                        attrs,
                    ));
                }
                _ => {}
            }
        }
    }

    #[test]
    fn junit_is_well_formed_and_keeps_hostile_messages_intact() {
        let hostile = "expected <1> & \"2\" 'q'\u{7}";
        let results = [
            case("ok", Outcome::Pass),
            case("bad & <name>", Outcome::Error(hostile.into())),
            case("skip", Outcome::Skipped("no [expect] table".into())),
        ];
        let elements = parse(&junit(&results));
        let names: Vec<&str> = elements.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "testsuite",
                "testcase",
                "testcase",
                "error",
                "testcase",
                "skipped"
            ]
        );
        let attr = |i: usize, key: &str| {
            elements[i]
                .1
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| v.clone())
                .unwrap_or_else(|| panic!("{key} missing on {}", elements[i].0))
        };
        assert_eq!(attr(0, "tests"), "3");
        assert_eq!(attr(0, "errors"), "1");
        assert_eq!(attr(0, "skipped"), "1");
        assert_eq!(attr(0, "failures"), "0");
        assert_eq!(attr(2, "name"), "bad & <name>");
        // The control character cannot be carried by XML 1.0; the rest survives.
        assert_eq!(attr(3, "message"), "expected <1> & \"2\" 'q'\u{fffd}");
    }
}

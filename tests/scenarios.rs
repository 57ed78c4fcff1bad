//! The scenario regression suite in tests/scenarios/, run through the library.

use slipwatch::sweep::regress::{Outcome, collect, run_all};
use std::path::{Path, PathBuf};
use std::process::Command;

fn suite() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenarios")
}

#[test]
fn regression_suite_passes() {
    let files = collect(&[suite()]).unwrap();
    assert!(files.len() >= 12, "{} scenarios", files.len());
    let results = run_all(&files, None);
    let mut failed = Vec::new();
    for r in &results {
        match &r.outcome {
            Outcome::Pass => println!("PASS {} ({:.1} s): {}", r.name, r.seconds, r.detail),
            Outcome::Skipped(why) => {
                // Past the harness's capture: a passing run still names what it skipped.
                use std::io::Write;
                let _ = writeln!(std::io::stderr(), "SKIP {}: {why}", r.file.display());
            }
            Outcome::Fail(f) => failed.push(format!(
                "{}: {}",
                r.file.display(),
                f.iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join("; ")
            )),
            Outcome::Error(e) => failed.push(format!("{}: {e}", r.file.display())),
        }
    }
    assert!(
        failed.is_empty(),
        "failing scenarios:\n{}",
        failed.join("\n")
    );
}

#[test]
fn a_broken_expectation_fails_readably() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(suite().join("clean.toml")).unwrap();
    let broken = text.replace("detected = false", "detected = true");
    assert_ne!(text, broken);
    let path = dir.path().join("broken.toml");
    // Paths in the scenario are relative to its folder: keep it beside the suite's maps.
    std::fs::write(
        &path,
        broken.replace(
            "../../maps/",
            &format!("{}/maps/", env!("CARGO_MANIFEST_DIR")),
        ),
    )
    .unwrap();
    let junit = dir.path().join("report.xml");
    let out = Command::new(env!("CARGO_BIN_EXE_slipwatch"))
        .arg("test")
        .arg(&path)
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("FAIL") && stdout.contains("expect.detected: expected true, got false"),
        "{stdout}"
    );
    assert!(stdout.contains("0 passed, 1 failed"), "{stdout}");
    let xml = std::fs::read_to_string(junit).unwrap();
    assert!(
        xml.contains("<failure message=\"expect.detected: expected true, got false\""),
        "{xml}"
    );
}

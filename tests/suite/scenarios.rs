//! The scenario regression suite in tests/scenarios/, run through the library.

use crate::common::{bin, clean_text, root, with_absolute_map_dir};
use slipwatch::sweep::regress::{Outcome, collect, run_all};
use std::path::PathBuf;

fn suite() -> PathBuf {
    root().join("tests/scenarios")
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
    std::fs::write(&path, with_absolute_map_dir(&broken)).unwrap();
    let junit = dir.path().join("report.xml");
    let out = bin()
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

#[test]
fn every_spelling_of_expect_is_run_and_files_without_one_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let clean = clean_text();
    let (body, _) = clean.split_once("[expect]").unwrap();
    // Each expects a detection on a clean route, so each must FAIL.
    let spellings = [
        ("a_comment.toml", "[expect]  # comment\ndetected = true\n"),
        ("b_spaces.toml", "[ expect ]\ndetected = true\n"),
        ("c_inline.toml", "expect = { detected = true }\n"),
        ("d_dotted.toml", "expect.detected = true\n"),
        ("e_quoted.toml", "[\"expect\"]\ndetected = true\n"),
    ];
    for (name, table) in spellings {
        // A key-value spelling belongs before the first table, or it lands in that table.
        let text = if table.starts_with('[') {
            format!("{body}{table}")
        } else {
            format!("{table}{body}")
        };
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    std::fs::write(dir.path().join("f_none.toml"), body).unwrap();
    let out = bin().arg("test").arg(dir.path()).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    for (name, _) in spellings {
        assert!(
            stdout
                .lines()
                .any(|l| l.starts_with("FAIL") && l.contains(name)),
            "{name}: {stdout}"
        );
    }
    assert!(
        stdout.lines().any(|l| l.starts_with("SKIP")
            && l.contains("f_none.toml")
            && l.contains("no [expect]")),
        "{stdout}"
    );
    assert!(stdout.contains("0 passed, 5 failed, 1 skipped"), "{stdout}");
}

#[test]
fn a_folder_without_any_expectation_is_an_error() {
    // A valid scenario with no [expect] table: skipped, and nothing left to test.
    let dir = tempfile::tempdir().unwrap();
    let text = clean_text();
    let text = &text[..text.find("[expect]").unwrap()];
    std::fs::write(dir.path().join("x.toml"), text).unwrap();
    let out = bin().arg("test").arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("SKIP"));
    // One that `check` refuses is not skipped: it fails.
    std::fs::write(dir.path().join("x.toml"), "name = \"x\"\n").unwrap();
    let out = bin().arg("test").arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAIL"));
}

//! `sweep --shard auto` under each cluster convention: the shards a Slurm job array and a
//! Kubernetes Indexed Job would run merge to the same bytes as the unsharded sweep.

use crate::common::{bin, root, with_absolute_maps};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The default scenario cut to 20 s, with absolute map paths.
fn scenario(dir: &Path) -> PathBuf {
    let text =
        with_absolute_maps(&std::fs::read_to_string(root().join("maps/default.toml")).unwrap())
            .replace("duration = 60.0", "duration = 20.0")
            .replace("onset = [5.0, 25.0]", "onset = [5.0, 12.0]");
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn sweep(scenario: &Path, out: &Path, extra: &[&str], env: &[(&str, String)]) -> Output {
    let mut c = bin();
    c.args([
        "sweep",
        scenario.to_str().unwrap(),
        "--runs",
        "6",
        "--jobs",
        "1",
    ])
    .args(extra)
    .args(["-o", out.to_str().unwrap()]);
    for k in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_MAX",
        "SLURM_ARRAY_TASK_COUNT",
        "SLURM_ARRAY_TASK_STEP",
        "JOB_COMPLETION_INDEX",
        "SLIPWATCH_SHARDS",
    ] {
        c.env_remove(k);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn merge_equals_whole(dir: &Path, shards: &[PathBuf], whole: &Path) {
    let merged = dir.join("merged");
    let mut c = bin();
    c.args(["sweep", "merge"])
        .args(shards)
        .arg("-o")
        .arg(&merged);
    ok(&c.output().unwrap());
    for f in ["runs.csv", "summary.json", "scenario.json"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn slurm_and_kubernetes_shards_merge_to_the_unsharded_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path());
    let whole = dir.path().join("whole");
    ok(&sweep(&s, &whole, &[], &[]));

    // Slurm: --array=10-30:10 gives tasks 10, 20, 30.
    let mut slurm = Vec::new();
    for id in [10, 20, 30] {
        let out = dir.path().join(format!("slurm-{id}"));
        let env = [
            ("SLURM_ARRAY_TASK_ID", id.to_string()),
            ("SLURM_ARRAY_TASK_MIN", "10".into()),
            ("SLURM_ARRAY_TASK_MAX", "30".into()),
            ("SLURM_ARRAY_TASK_STEP", "10".into()),
            ("SLURM_ARRAY_TASK_COUNT", "3".into()),
        ];
        let said = ok(&sweep(&s, &out, &["--shard", "auto"], &env));
        assert!(
            said.contains(&format!("shard {}/3 from Slurm array task {id}", id / 10)),
            "{said}"
        );
        slurm.push(out);
    }
    merge_equals_whole(&dir.path().join("s"), &slurm, &whole);

    // Kubernetes: completion indices 0 and 1 of 2, the count from --shards.
    let mut k8s = Vec::new();
    for i in 0..2 {
        let out = dir.path().join(format!("k8s-{i}"));
        let env = [("JOB_COMPLETION_INDEX", i.to_string())];
        let said = ok(&sweep(
            &s,
            &out,
            &["--shard", "auto", "--shards", "2"],
            &env,
        ));
        assert!(said.contains("from Kubernetes completion index"), "{said}");
        k8s.push(out);
    }
    merge_equals_whole(&dir.path().join("k"), &k8s, &whole);
}

#[test]
fn auto_without_an_array_index_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let s = scenario(dir.path());
    let o = sweep(&s, &dir.path().join("x"), &["--shard", "auto"], &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no array index"));
    assert!(!dir.path().join("x").exists(), "nothing written");
    let o = sweep(
        &s,
        &dir.path().join("y"),
        &["--shard", "auto"],
        &[("JOB_COMPLETION_INDEX", "0".into())],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shards N"));
}

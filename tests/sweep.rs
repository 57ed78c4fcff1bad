//! Sweeps: shards merge to the unsharded result, and results do not depend on --jobs.

use slipwatch::scenario::{LoadedScenario, validate};
use slipwatch::sweep::{Shard, SweepOptions, monte_carlo};
use std::path::Path;

fn short_default() -> LoadedScenario {
    let mut ls = LoadedScenario::embedded_default();
    ls.scenario.duration = 20.0;
    ls.scenario.sweep.onset = Some([5.0, 12.0]);
    ls.scenario.sweep.fault_free_fraction = 0.25;
    ls
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn shards_merge_to_the_unsharded_sweep_and_jobs_do_not_matter() {
    let ls = short_default();
    let (world, _) = validate::validate(&ls).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = |out: &str, jobs, shard| SweepOptions {
        runs: 8,
        jobs: Some(jobs),
        shard,
        out: Some(dir.path().join(out)),
        progress: false,
    };
    let whole = monte_carlo::sweep(&ls, &world, &opts("whole", 2, None)).unwrap();
    monte_carlo::sweep(&ls, &world, &opts("one-job", 1, None)).unwrap();
    monte_carlo::sweep(
        &ls,
        &world,
        &opts("s1", 2, Some(Shard { index: 1, count: 2 })),
    )
    .unwrap();
    monte_carlo::sweep(
        &ls,
        &world,
        &opts("s2", 1, Some(Shard { index: 2, count: 2 })),
    )
    .unwrap();
    let merged = monte_carlo::merge(
        &[dir.path().join("s2"), dir.path().join("s1")],
        &dir.path().join("merged"),
    )
    .unwrap();
    assert_eq!(whole, merged);
    for f in ["runs.csv", "summary.json"] {
        assert_eq!(
            read(&dir.path().join("whole").join(f)),
            read(&dir.path().join("merged").join(f)),
            "{f}"
        );
        assert_eq!(
            read(&dir.path().join("whole").join(f)),
            read(&dir.path().join("one-job").join(f)),
            "{f}"
        );
    }
    for f in ["latency.png", "roc.png"] {
        assert!(dir.path().join("whole").join(f).exists(), "{f}");
    }
    assert_eq!(whole.runs, 8);
    // Half-merged sweeps are refused.
    assert!(monte_carlo::merge(&[dir.path().join("s1")], &dir.path().join("bad")).is_err());
}

#[test]
fn shard_syntax() {
    assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
    for bad in ["0/4", "5/4", "x/2", "3"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

//! `sweep --shard auto`: the shard from a cluster's array index, so a Slurm job array
//! or a Kubernetes Indexed Job runs one sweep command on every task unchanged.
//!
//! - **Slurm** (`sbatch --array=A-B[:S]`) sets `SLURM_ARRAY_TASK_ID` with
//!   `SLURM_ARRAY_TASK_MIN`, `_MAX`, `_COUNT` and `_STEP`; the shard is the task's rank
//!   among `MIN, MIN+S, …`, 1-based, of `COUNT` (or of the range's length when COUNT is
//!   missing). Arrays of arbitrary lists (`--array=1,4,9`) have no rank Slurm tells a task,
//!   so they are refused rather than guessed.
//! - **Kubernetes Indexed Jobs** set `JOB_COMPLETION_INDEX` (0-based) and export no count:
//!   it comes from `--shards N` or `SLIPWATCH_SHARDS` (the Job's `completions`).
//!
//! Finding neither, or both, is an error: a sweep that silently ran every run on every
//! task would multiply the work and merge to nothing.

use super::Shard;

/// The environment variable that gives the shard count beside `JOB_COMPLETION_INDEX`.
pub const SHARDS_ENV: &str = "SLIPWATCH_SHARDS";

/// Where a shard came from, for the line the sweep prints.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AutoShard {
    pub shard: Shard,
    /// e.g. `Slurm array task 7 (SLURM_ARRAY_TASK_ID, MIN 0, COUNT 16)`.
    pub source: String,
}

/// The shard from the process environment; `shards` is `--shards N`.
pub fn from_env(shards: Option<usize>) -> Result<AutoShard, String> {
    resolve(|k| std::env::var(k).ok(), shards)
}

/// [`from_env`] over any lookup (the tests give their own).
pub fn resolve(
    get: impl Fn(&str) -> Option<String>,
    shards: Option<usize>,
) -> Result<AutoShard, String> {
    let slurm = get("SLURM_ARRAY_TASK_ID");
    let k8s = get("JOB_COMPLETION_INDEX");
    match (slurm, k8s) {
        (Some(_), Some(_)) => Err(
            "--shard auto: both SLURM_ARRAY_TASK_ID and JOB_COMPLETION_INDEX are set; \
             give --shard I/N"
                .into(),
        ),
        (Some(id), None) => slurm_shard(&get, &id),
        (None, Some(index)) => k8s_shard(&get, &index, shards),
        (None, None) => Err(
            "--shard auto: no array index in the environment (SLURM_ARRAY_TASK_ID for a \
             Slurm job array, JOB_COMPLETION_INDEX for a Kubernetes Indexed Job); give \
             --shard I/N"
                .into(),
        ),
    }
}

fn number(name: &str, v: &str) -> Result<i64, String> {
    v.trim()
        .parse()
        .map_err(|_| format!("--shard auto: {name} = {v:?} is not a whole number"))
}

fn shard(index: i64, count: i64, source: String) -> Result<AutoShard, String> {
    if count < 1 || index < 1 || index > count {
        return Err(format!(
            "--shard auto: {source} gives shard {index} of {count}; need 1 ≤ I ≤ N"
        ));
    }
    Ok(AutoShard {
        shard: Shard {
            index: index as usize,
            count: count as usize,
        },
        source,
    })
}

fn slurm_shard(get: &impl Fn(&str) -> Option<String>, id: &str) -> Result<AutoShard, String> {
    let var = |k: &str| -> Result<Option<i64>, String> {
        let name = format!("SLURM_ARRAY_TASK_{k}");
        get(&name).map(|v| number(&name, &v)).transpose()
    };
    let id = number("SLURM_ARRAY_TASK_ID", id)?;
    let min = var("MIN")?.ok_or(
        "--shard auto: SLURM_ARRAY_TASK_ID is set without SLURM_ARRAY_TASK_MIN, so the task's \
         rank is unknown; give --shard I/N",
    )?;
    let step = var("STEP")?.unwrap_or(1);
    if step < 1 {
        return Err(format!(
            "--shard auto: SLURM_ARRAY_TASK_STEP = {step} must be ≥ 1"
        ));
    }
    let count = match (var("COUNT")?, var("MAX")?) {
        (Some(c), _) => c,
        (None, Some(max)) => (max - min) / step + 1,
        (None, None) => {
            return Err(
                "--shard auto: Slurm sets neither SLURM_ARRAY_TASK_COUNT nor \
                        SLURM_ARRAY_TASK_MAX; give --shard I/N"
                    .into(),
            );
        }
    };
    if (id - min) % step != 0 || var("MAX")?.is_some_and(|max| min + (count - 1) * step != max) {
        return Err(format!(
            "--shard auto: the Slurm array is not an even range (task {id}, MIN {min}, STEP \
             {step}, COUNT {count}); arrays of arbitrary lists have no rank a task can know: \
             give --shard I/N"
        ));
    }
    let index = (id - min) / step + 1;
    shard(
        index,
        count,
        format!("Slurm array task {id} (MIN {min}, STEP {step}, COUNT {count})"),
    )
}

fn k8s_shard(
    get: &impl Fn(&str) -> Option<String>,
    index: &str,
    shards: Option<usize>,
) -> Result<AutoShard, String> {
    let index = number("JOB_COMPLETION_INDEX", index)?;
    let env_count = get(SHARDS_ENV)
        .map(|v| number(SHARDS_ENV, &v))
        .transpose()?;
    let count = match (shards, env_count) {
        (Some(a), Some(b)) if a as i64 != b => {
            return Err(format!(
                "--shard auto: --shards {a} and {SHARDS_ENV} = {b} disagree"
            ));
        }
        (Some(a), _) => a as i64,
        (None, Some(b)) => b,
        (None, None) => {
            return Err(format!(
                "--shard auto: JOB_COMPLETION_INDEX = {index} is set, but Kubernetes exports \
                 no shard count: give --shards N (the Job's completions) or set {SHARDS_ENV}"
            ));
        }
    };
    shard(
        index + 1,
        count,
        format!("Kubernetes completion index {index} (0-based) of {count}"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn with(vars: &[(&str, &str)], shards: Option<usize>) -> Result<AutoShard, String> {
        let m: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        resolve(|k| m.get(k).cloned(), shards)
    }

    fn s(index: usize, count: usize) -> Shard {
        Shard { index, count }
    }

    #[test]
    fn slurm_ranges_from_zero_one_and_with_a_step() {
        let slurm = |id: &str, min: &str, max: &str, step: &str, count: &str| {
            with(
                &[
                    ("SLURM_ARRAY_TASK_ID", id),
                    ("SLURM_ARRAY_TASK_MIN", min),
                    ("SLURM_ARRAY_TASK_MAX", max),
                    ("SLURM_ARRAY_TASK_STEP", step),
                    ("SLURM_ARRAY_TASK_COUNT", count),
                ],
                None,
            )
            .map(|a| a.shard)
        };
        assert_eq!(slurm("0", "0", "15", "1", "16"), Ok(s(1, 16)));
        assert_eq!(slurm("15", "0", "15", "1", "16"), Ok(s(16, 16)));
        assert_eq!(slurm("3", "1", "4", "1", "4"), Ok(s(3, 4)));
        assert_eq!(slurm("8", "0", "12", "4", "4"), Ok(s(3, 4)));
        // Without COUNT, from MIN, MAX and STEP.
        let no_count = with(
            &[
                ("SLURM_ARRAY_TASK_ID", "5"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_MAX", "8"),
            ],
            None,
        );
        assert_eq!(no_count.unwrap().shard, s(5, 8));
        // A list array (1,4,9: COUNT 3, MAX 9) has no rank to compute.
        let list = slurm("4", "1", "9", "1", "3").unwrap_err();
        assert!(list.contains("not an even range"), "{list}");
    }

    #[test]
    fn kubernetes_index_needs_a_count_from_the_flag_or_the_environment() {
        let i = [("JOB_COMPLETION_INDEX", "0")];
        assert_eq!(with(&i, Some(4)).unwrap().shard, s(1, 4));
        let e = with(&[("JOB_COMPLETION_INDEX", "3"), (SHARDS_ENV, "4")], None);
        assert_eq!(e.unwrap().shard, s(4, 4));
        let none = with(&i, None).unwrap_err();
        assert!(none.contains("--shards N"), "{none}");
        let over = with(&[("JOB_COMPLETION_INDEX", "4")], Some(4)).unwrap_err();
        assert!(over.contains("shard 5 of 4"), "{over}");
        let clash = with(&[("JOB_COMPLETION_INDEX", "1"), (SHARDS_ENV, "3")], Some(4));
        assert!(clash.unwrap_err().contains("disagree"));
    }

    #[test]
    fn nothing_or_both_or_garbage_is_refused() {
        assert!(with(&[], None).unwrap_err().contains("no array index"));
        let both = with(
            &[("SLURM_ARRAY_TASK_ID", "1"), ("JOB_COMPLETION_INDEX", "1")],
            Some(2),
        );
        assert!(both.unwrap_err().contains("both"));
        let junk = with(&[("JOB_COMPLETION_INDEX", "x1")], Some(2)).unwrap_err();
        assert!(junk.contains("\"x1\" is not a whole number"), "{junk}");
        let bare = with(&[("SLURM_ARRAY_TASK_ID", "1")], None).unwrap_err();
        assert!(bare.contains("SLURM_ARRAY_TASK_MIN"), "{bare}");
    }
}

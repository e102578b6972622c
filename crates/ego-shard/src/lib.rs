//! Work split over machines: [`Shard`] `I` of `N` takes the items (benchmark episode
//! runs, dataset shard files) whose index is `I` modulo `N`, so the shards are balanced
//! and deterministic, and `N` of them together take every item exactly once. A shard
//! comes from the command line (`I/N`) or from the environment of a cluster job array
//! (`auto`: Slurm's `SLURM_ARRAY_TASK_ID` of `SLURM_ARRAY_TASK_COUNT`, a Kubernetes
//! Indexed Job's `JOB_COMPLETION_INDEX` of `EGO_SHARDS`).

use std::str::FromStr;

/// A shard that cannot be used: what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ShardError(pub String);

type Result<T> = std::result::Result<T, ShardError>;

fn shard_err(message: String) -> ShardError {
    ShardError(message)
}

/// The most shards work may be split into.
pub const MAX_SHARDS: usize = 10_000;

/// Shard `index` of `count` (from 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which one, `0..count`.
    pub index: usize,
    /// How many.
    pub count: usize,
}

impl Shard {
    /// The whole benchmark in one job.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`, checked.
    pub fn new(index: usize, count: usize) -> Result<Shard> {
        if count == 0 || count > MAX_SHARDS {
            return Err(shard_err(format!(
                "a shard count of {count} (expected 1 to {MAX_SHARDS})"
            )));
        }
        if index >= count {
            return Err(shard_err(format!(
                "shard {index} of {count} (shards count from 0 to {})",
                count - 1
            )));
        }
        Ok(Shard { index, count })
    }

    /// Whether job `job` (its index in the runner's order) is this shard's.
    pub fn takes(&self, job: usize) -> bool {
        job % self.count == self.index
    }

    /// The shard a cluster job array names in `env`: Slurm's `SLURM_ARRAY_TASK_ID` of
    /// `SLURM_ARRAY_TASK_COUNT`, or a Kubernetes Indexed Job's `JOB_COMPLETION_INDEX` of
    /// `EGO_SHARDS` (which the manifest sets to its `completions`).
    pub fn from_env(env: impl Fn(&str) -> Option<String>) -> Result<Shard> {
        let number = |name: &str| -> Result<Option<usize>> {
            env(name)
                .map(|v| {
                    v.trim().parse::<usize>().map_err(|_| {
                        shard_err(format!("{name}={v:?} is not a non-negative integer"))
                    })
                })
                .transpose()
        };
        if let Some(id) = number("SLURM_ARRAY_TASK_ID")? {
            return slurm_shard(id, &number);
        }
        let pairs = [("JOB_COMPLETION_INDEX", "EGO_SHARDS")];
        for (index, count) in pairs {
            match (number(index)?, number(count)?) {
                (Some(i), Some(n)) => return Shard::new(i, n),
                (Some(_), None) => {
                    return Err(shard_err(format!("{index} is set but {count} is not")));
                }
                _ => {}
            }
        }
        Err(shard_err(
            "--shard auto found neither SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT (a Slurm job \
             array) nor JOB_COMPLETION_INDEX/EGO_SHARDS (a Kubernetes Indexed Job)"
                .into(),
        ))
    }
}

/// A Slurm array task's shard. Task ids run from `SLURM_ARRAY_TASK_MIN` in steps of
/// `SLURM_ARRAY_TASK_STEP` (`--array=1-4`, `--array=0-12:4`), so the shard is the
/// task's place in that range, not its id.
fn slurm_shard(id: usize, number: &dyn Fn(&str) -> Result<Option<usize>>) -> Result<Shard> {
    let count = number("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
        shard_err("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not".into())
    })?;
    let min = number("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
    let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
    let offset = id.checked_sub(min).filter(|o| o % step == 0);
    match offset.map(|o| o / step) {
        Some(index) if index < count => Shard::new(index, count),
        _ => Err(shard_err(format!(
            "Slurm array task {id} is not one of {count} tasks from {min} in steps of {step}: \
             submit a range (--array=0-{}) or give --shard I/N",
            count.saturating_sub(1)
        ))),
    }
}

/// `I/N`, or `auto` for [`Shard::from_env`] on the process environment.
impl FromStr for Shard {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Shard> {
        if s == "auto" {
            return Shard::from_env(|k| std::env::var(k).ok());
        }
        let parsed = s
            .split_once('/')
            .and_then(|(i, n)| Some((i.parse().ok()?, n.parse().ok()?)));
        match parsed {
            Some((i, n)) => Shard::new(i, n),
            None => Err(shard_err(format!(
                "`{s}` is not a shard (expected I/N, e.g. 0/4, or auto)"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_split_the_jobs_evenly() {
        let s: Shard = "1/3".parse().unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        let taken: Vec<usize> = (0..10).filter(|&j| s.takes(j)).collect();
        assert_eq!(taken, [1, 4, 7]);
        let all: usize = (0..3)
            .map(|i| {
                (0..10)
                    .filter(|&j| Shard::new(i, 3).unwrap().takes(j))
                    .count()
            })
            .sum();
        assert_eq!(all, 10, "every job in exactly one shard");
        for bad in ["3/3", "0/0", "x/2", "1", "-1/2", "1/20000"] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains("shard"), "{bad}: {e}");
        }
    }

    #[test]
    fn cluster_job_arrays_name_their_shard() {
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                pairs
                    .iter()
                    .find(|(name, _)| *name == k)
                    .map(|(_, v)| (*v).to_string())
            }
        };
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(
            Shard::from_env(slurm).unwrap(),
            Shard { index: 2, count: 4 }
        );
        let k8s = env(&[("JOB_COMPLETION_INDEX", "0"), ("EGO_SHARDS", "5")]);
        assert_eq!(Shard::from_env(k8s).unwrap(), Shard { index: 0, count: 5 });
        let half = env(&[("JOB_COMPLETION_INDEX", "0")]);
        let e = Shard::from_env(half).unwrap_err().to_string();
        assert!(e.contains("EGO_SHARDS is not"), "{e}");
        let e = Shard::from_env(env(&[])).unwrap_err().to_string();
        assert!(e.contains("neither"), "{e}");
        let bad = env(&[
            ("SLURM_ARRAY_TASK_ID", "x"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert!(Shard::from_env(bad).is_err());
    }

    #[test]
    fn regression_a_slurm_array_not_starting_at_0_maps_onto_every_shard() {
        // `--array=1-4` gave tasks 1..=4 of 4: task 4 failed and shard 0 never ran.
        let shards = |ids: &[usize], extra: &[(&str, String)]| -> Vec<Result<Shard>> {
            ids.iter()
                .map(|&id| {
                    let mut vars = vec![
                        ("SLURM_ARRAY_TASK_ID", id.to_string()),
                        ("SLURM_ARRAY_TASK_COUNT", ids.len().to_string()),
                    ];
                    vars.extend(extra.iter().map(|(k, v)| (*k, v.clone())));
                    Shard::from_env(|k| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.clone()))
                })
                .collect()
        };
        let indices = |got: Vec<Result<Shard>>| -> Vec<usize> {
            got.into_iter().map(|s| s.unwrap().index).collect()
        };
        let from_1 = [("SLURM_ARRAY_TASK_MIN", "1".to_string())];
        assert_eq!(indices(shards(&[1, 2, 3, 4], &from_1)), [0, 1, 2, 3]);
        let stepped = [
            ("SLURM_ARRAY_TASK_MIN", "0".to_string()),
            ("SLURM_ARRAY_TASK_STEP", "4".to_string()),
        ];
        assert_eq!(indices(shards(&[0, 4, 8, 12], &stepped)), [0, 1, 2, 3]);
        // Ids off the range (a list such as --array=1,3,7) are refused by name.
        let listed = shards(&[1, 3, 7], &from_1);
        let e = listed[2].as_ref().unwrap_err().to_string();
        assert!(e.contains("task 7") && e.contains("--shard I/N"), "{e}");
        let off_step = shards(&[0, 5], &stepped);
        assert!(off_step[1].is_err());
        let below = shards(&[0], &from_1);
        assert!(below[0].is_err(), "an id below the minimum");
    }
}

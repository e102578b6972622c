//! Benchmarks split over machines: shard `I` of `N` runs the jobs (episode × run, in
//! [`crate::run_all`]'s fixed order) whose index is `I` modulo `N`, into a complete
//! output folder of its own with a `shard.json`; [`merge_shards`] puts `N` such folders
//! back together into what one job would have written.
//!
//! `shard.json` (every `bench` writes one; an unsharded run is shard 0 of 1):
//!
//! ```json
//! {"version": 1, "shard": 0, "of": 3, "key": {"policy": "oracle", "seed": 0, ...},
//!  "jobs": 10, "results": [{"job": 0, "suite": "hri-single", "run": 1, "outcome": {...}}, ...]}
//! ```
//!
//! `key` is everything that makes two shards parts of one benchmark; a merge refuses
//! shards whose keys differ, a shard count that differs, and a missing or repeated shard,
//! naming it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::metrics::EpisodeOutcome;
use crate::report::Report;
use crate::runner::EpisodeResult;

/// The version of `shard.json`.
pub const SHARD_VERSION: u32 = 1;

/// The most shards a benchmark may be split into.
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
        let pairs = [
            ("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT"),
            ("JOB_COMPLETION_INDEX", "EGO_SHARDS"),
        ];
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

/// `I/N`, or `auto` for [`Shard::from_env`] on the process environment.
impl FromStr for Shard {
    type Err = Error;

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

fn shard_err(message: String) -> Error {
    Error::Shard(message)
}

/// One job's result as a shard keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardResult {
    /// The job's index in the runner's order.
    pub job: usize,
    /// The suite's name.
    pub suite: String,
    /// The run, from 1.
    pub run: usize,
    /// The metrics' view of the episode.
    pub outcome: EpisodeOutcome,
}

/// `shard.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// [`SHARD_VERSION`].
    pub version: u32,
    /// Which shard.
    pub shard: usize,
    /// Of how many.
    pub of: usize,
    /// What the benchmark was: policy, seed, suites, counts and settings.
    pub key: BTreeMap<String, String>,
    /// Jobs of the whole benchmark.
    pub jobs: usize,
    /// This shard's results, in job order.
    pub results: Vec<ShardResult>,
}

impl ShardManifest {
    /// The manifest of `shard` for its `results` (each with its job index).
    pub fn new(
        shard: Shard,
        key: BTreeMap<String, String>,
        jobs: usize,
        results: &[(usize, &EpisodeResult)],
    ) -> ShardManifest {
        ShardManifest {
            version: SHARD_VERSION,
            shard: shard.index,
            of: shard.count,
            key,
            jobs,
            results: results
                .iter()
                .map(|(job, r)| ShardResult {
                    job: *job,
                    suite: r.suite.to_string(),
                    run: r.run,
                    outcome: r.outcome.clone(),
                })
                .collect(),
        }
    }

    /// Reads `dir/shard.json`.
    pub fn read(dir: &Path) -> Result<ShardManifest> {
        let path = dir.join("shard.json");
        let text = std::fs::read_to_string(&path).map_err(|source| Error::Io {
            path: path.clone(),
            source,
        })?;
        let m: ShardManifest =
            serde_json::from_str(&text).map_err(|source| Error::Json { path, source })?;
        if m.version != SHARD_VERSION {
            return Err(shard_err(format!(
                "{}: shard.json version {} (this build reads {SHARD_VERSION})",
                dir.display(),
                m.version
            )));
        }
        Ok(m)
    }

    /// The JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Merges the shard folders `dirs` into `out`: every episode folder copied, the results
/// in job order, and the report of the whole benchmark (returned; the caller writes it,
/// and `out/shard.json` as shard 0 of 1). Refuses shards of different benchmarks, a
/// missing or repeated shard, and an episode folder two shards both wrote.
pub fn merge_shards(dirs: &[PathBuf], out: &Path) -> Result<(Report, ShardManifest)> {
    let first = dirs
        .first()
        .ok_or_else(|| shard_err("nothing to merge: name the shard folders".into()))?;
    let manifests = dirs
        .iter()
        .map(|d| ShardManifest::read(d))
        .collect::<Result<Vec<_>>>()?;
    let reference = &manifests[0];
    let mut seen: BTreeMap<usize, &PathBuf> = BTreeMap::new();
    for (dir, m) in dirs.iter().zip(&manifests) {
        if m.of != reference.of || m.jobs != reference.jobs {
            return Err(shard_err(format!(
                "{} is shard {} of {} ({} jobs), {} is shard {} of {} ({} jobs)",
                dir.display(),
                m.shard,
                m.of,
                m.jobs,
                first.display(),
                reference.shard,
                reference.of,
                reference.jobs
            )));
        }
        if m.key != reference.key {
            let differ: Vec<String> = m
                .key
                .iter()
                .filter(|(k, v)| reference.key.get(*k) != Some(*v))
                .map(|(k, v)| format!("{k} = {v:?} (not {:?})", reference.key.get(k)))
                .collect();
            return Err(shard_err(format!(
                "{} is a shard of another benchmark than {}: {}",
                dir.display(),
                first.display(),
                differ.join(", ")
            )));
        }
        if let Some(other) = seen.insert(m.shard, dir) {
            return Err(shard_err(format!(
                "shard {} of {} is both {} and {}",
                m.shard,
                m.of,
                other.display(),
                dir.display()
            )));
        }
    }
    let missing: Vec<String> = (0..reference.of)
        .filter(|i| !seen.contains_key(i))
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(shard_err(format!(
            "shard(s) {} of {} missing (given {})",
            missing.join(", "),
            reference.of,
            dirs.len()
        )));
    }
    let mut results: Vec<ShardResult> = manifests
        .iter()
        .flat_map(|m| m.results.iter().cloned())
        .collect();
    results.sort_by_key(|r| r.job);
    let complete =
        results.len() == reference.jobs && results.iter().enumerate().all(|(i, r)| r.job == i);
    if !complete {
        return Err(shard_err(format!(
            "the shards hold {} results for {} jobs (a shard folder is incomplete: rerun it)",
            results.len(),
            reference.jobs
        )));
    }
    for dir in dirs {
        copy_episodes(&dir.join("episodes"), &out.join("episodes"))?;
    }
    let key = &reference.key;
    let field = |k: &str| key.get(k).cloned().unwrap_or_default();
    let number = |k: &str| field(k).parse::<u64>().unwrap_or(0);
    let report = Report::from_outcomes(
        &field("policy"),
        number("seed"),
        usize::try_from(number("episodes")).unwrap_or(0),
        usize::try_from(number("runs")).unwrap_or(0),
        &field("noise"),
        results.iter().map(|r| (r.suite.clone(), r.run, &r.outcome)),
    );
    let merged = ShardManifest {
        version: SHARD_VERSION,
        shard: 0,
        of: 1,
        key: key.clone(),
        jobs: reference.jobs,
        results,
    };
    Ok((report, merged))
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Copies every episode folder in `from` into `to`; one that is already there came
/// from another shard.
fn copy_episodes(from: &Path, to: &Path) -> Result<()> {
    if !from.is_dir() {
        return Ok(());
    }
    std::fs::create_dir_all(to).map_err(io_err(to))?;
    let mut entries = std::fs::read_dir(from)
        .map_err(io_err(from))?
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(io_err(from))?;
    entries.sort_by_key(std::fs::DirEntry::file_name);
    for e in entries {
        let target = to.join(e.file_name());
        if target.exists() {
            return Err(shard_err(format!(
                "{} is in two shards (already in {})",
                e.path().display(),
                to.display()
            )));
        }
        copy_tree(&e.path(), &target)?;
    }
    Ok(())
}

fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    if from.is_dir() {
        std::fs::create_dir_all(to).map_err(io_err(to))?;
        for e in std::fs::read_dir(from).map_err(io_err(from))? {
            let e = e.map_err(io_err(from))?;
            copy_tree(&e.path(), &to.join(e.file_name()))?;
        }
    } else {
        std::fs::copy(from, to).map_err(io_err(from))?;
    }
    Ok(())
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
}

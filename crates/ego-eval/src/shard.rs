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

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::metrics::EpisodeOutcome;
use crate::report::Report;
use crate::runner::EpisodeResult;
use ego_shard::Shard;

/// The version of `shard.json`.
pub const SHARD_VERSION: u32 = 1;

fn shard_err(message: String) -> Error {
    Error::Shard(message)
}

impl From<ego_shard::ShardError> for Error {
    fn from(e: ego_shard::ShardError) -> Error {
        Error::Shard(e.0)
    }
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
    /// The episode runs it holds, by their folder names under `episodes/`.
    pub fn episode_ids(&self) -> std::collections::BTreeSet<String> {
        self.results.iter().map(|r| r.outcome.id.clone()).collect()
    }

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
        // The counts bound every loop of a merge: a file's `of` is untrusted.
        Shard::new(m.shard, m.of)
            .map_err(|e| shard_err(format!("{}: shard.json: {e}", dir.display())))?;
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
    for (dir, m) in dirs.iter().zip(&manifests) {
        copy_episodes(
            &dir.join("episodes"),
            &out.join("episodes"),
            &m.episode_ids(),
        )?;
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

/// Copies the episode folders in `from` named in `ids` into `to` (any other is not this
/// shard's run: a folder an earlier run left); one that is already there came from
/// another shard.
fn copy_episodes(from: &Path, to: &Path, ids: &std::collections::BTreeSet<String>) -> Result<()> {
    if !from.is_dir() {
        return Ok(());
    }
    std::fs::create_dir_all(to).map_err(io_err(to))?;
    let mut entries = std::fs::read_dir(from)
        .map_err(io_err(from))?
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(io_err(from))?;
    entries.sort_by_key(std::fs::DirEntry::file_name);
    entries.retain(|e| ids.contains(&*e.file_name().to_string_lossy()));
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

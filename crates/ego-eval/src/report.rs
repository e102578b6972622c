//! The benchmark report: `report.json` and `report.md`.
//!
//! `report.json` schema:
//!
//! ```json
//! {"version": 1, "policy": "oracle", "seed": 0, "episodes": 20, "runs": 3, "noise": "off",
//!  "geodesic": "any-angle shortest path …", "view_similarity": "SSIM … skimage…",
//!  "suites": {"hri-single": {"runs": [RunMetrics, ...], "mean": RunMetrics}, ...}}
//! ```
//!
//! where each `RunMetrics` holds `episodes`, `success_at` keyed by threshold
//! string (`"0.5"` … `"3.0"`, fractions), `task_success` (a fraction),
//! `task_success_by_category`, `nla_f1`, `view_similarity`,
//! `collisions_per_episode`, `steps`, `path_length`, `decide_ms_p50` and
//! `decide_ms_p90`. Fractions are in 0..=1; the Markdown shows percentages.
//! `view_similarity` and the latencies are `null` (Markdown and HTML: `n/a`) when no
//! episode of the run has one.

use std::collections::BTreeMap;
use std::fmt::Write;

/// A metric with `digits` decimals, or `n/a` when no episode has a value for it.
pub(crate) fn or_na(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "n/a".into(), |v| format!("{v:.digits$}"))
}
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::metrics::{RunMetrics, SUCCESS_THRESHOLDS, mean_of_runs, summarize, threshold_key};
use crate::runner::EpisodeResult;

/// The version of the report schema.
pub const REPORT_VERSION: u32 = 1;

/// One suite's runs and their mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteReport {
    /// Each run.
    pub runs: Vec<RunMetrics>,
    /// The field-by-field mean of the runs.
    pub mean: RunMetrics,
}

/// The whole benchmark report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// Schema version.
    pub version: u32,
    /// The policy's name.
    pub policy: String,
    /// The generator seed.
    pub seed: u64,
    /// Episodes per suite.
    pub episodes: usize,
    /// Runs per episode set.
    pub runs: usize,
    /// Actuation noise (`off` or `paper`).
    pub noise: String,
    /// How the distance to goal behind every `success_at` is measured.
    #[serde(default)]
    pub geodesic: String,
    /// What `view_similarity` is, exactly, with the scikit-image call that reproduces it.
    #[serde(default)]
    pub view_similarity: String,
    /// Per suite.
    pub suites: BTreeMap<String, SuiteReport>,
}

/// `report.json`'s `geodesic`: the distance to goal's definition.
pub const GEODESIC_DEFINITION: &str = "any-angle shortest path on the navigable floor (Theta* over the 0.05 m \
    occupancy grid, pulled tight between the exact end points; free cells have the body's 0.25 m clearance, \
    crouching allowed); `egoactor sim geodesic` prints it for two points";

/// `report.json`'s `view_similarity`: the final view similarity's definition.
pub const VIEW_SIMILARITY_DEFINITION: &str = "SSIM (Wang et al. 2004) of the last frame and the reference frame \
    rendered at the goal pose, on Rec. 601 luma (0.299 R + 0.587 G + 0.114 B, 0..255): 11x11 Gaussian window, \
    sigma 1.5, K1 0.01, K2 0.03, L 255, population covariances, mean over the valid region; equal to \
    skimage.metrics.structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, \
    data_range=255) on the two luma arrays";

impl Report {
    /// Builds the report from every episode result.
    pub fn from_results(
        policy: &str,
        seed: u64,
        episodes: usize,
        runs: usize,
        noise: &str,
        results: &[EpisodeResult],
    ) -> Report {
        Report::from_outcomes(
            policy,
            seed,
            episodes,
            runs,
            noise,
            results
                .iter()
                .map(|r| (r.suite.to_string(), r.run, &r.outcome)),
        )
    }

    /// Builds the report from `(suite, run, outcome)` of every episode run, in the
    /// runner's order (what a merge of shards has, [`crate::merge_shards`]).
    pub fn from_outcomes<'a>(
        policy: &str,
        seed: u64,
        episodes: usize,
        runs: usize,
        noise: &str,
        outcomes: impl IntoIterator<Item = (String, usize, &'a crate::metrics::EpisodeOutcome)>,
    ) -> Report {
        let mut by_suite: BTreeMap<String, BTreeMap<usize, Vec<crate::metrics::EpisodeOutcome>>> =
            BTreeMap::new();
        for (suite, run, outcome) in outcomes {
            by_suite
                .entry(suite)
                .or_default()
                .entry(run)
                .or_default()
                .push(outcome.clone());
        }
        let suites = by_suite
            .into_iter()
            .map(|(name, runs)| {
                let runs: Vec<RunMetrics> = runs.values().map(|o| summarize(o)).collect();
                let mean = mean_of_runs(&runs);
                (name, SuiteReport { runs, mean })
            })
            .collect();
        Report {
            version: REPORT_VERSION,
            policy: policy.into(),
            seed,
            episodes,
            runs,
            noise: noise.into(),
            geodesic: GEODESIC_DEFINITION.into(),
            view_similarity: VIEW_SIMILARITY_DEFINITION.into(),
            suites,
        }
    }

    /// Reads a `report.json`.
    pub fn read(path: &Path) -> Result<Report> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The JSON text.
    pub fn to_json(&self) -> String {
        // A report of numbers and strings always serializes.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The Markdown report: one table per suite shaped like the paper's
    /// (success at each threshold, NLA F1, view similarity per run and their
    /// mean), then task success by category.
    pub fn to_markdown(&self) -> String {
        let mut md = String::new();
        let _ = writeln!(md, "# EgoActor benchmark: `{}`\n", self.policy);
        let _ = writeln!(
            md,
            "Seed {}, {} episodes per suite, {} run(s), actuation noise {}. Success at d: ended by the policy \
             and geodesic distance to the goal < d. Percentages.\n",
            self.seed, self.episodes, self.runs, self.noise
        );
        let _ = writeln!(md, "- Distance to goal: {}.", self.geodesic);
        let _ = writeln!(md, "- View similarity: {}.\n", self.view_similarity);
        let pct = |v: f64| format!("{:.1}", v * 100.0);
        let _ = writeln!(md, "## Summary (mean of runs)\n");
        let _ = writeln!(
            md,
            "| suite | task success | SR@1.0 | SR@2.0 | NLA F1 | view sim | collisions/ep | steps | decide p50 ms | decide p90 ms |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
        for (name, s) in &self.suites {
            let m = &s.mean;
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {:.3} | {} | {:.2} | {:.1} | {} | {} |",
                pct(m.task_success),
                pct(m.success_at.get("1.0").copied().unwrap_or(0.0)),
                pct(m.success_at.get("2.0").copied().unwrap_or(0.0)),
                m.nla_f1,
                or_na(m.view_similarity, 3),
                m.collisions_per_episode,
                m.steps,
                or_na(m.decide_ms_p50, 2),
                or_na(m.decide_ms_p90, 2)
            );
        }
        for (name, s) in &self.suites {
            let _ = writeln!(md, "\n## {name}\n");
            let head: Vec<String> = SUCCESS_THRESHOLDS
                .iter()
                .map(|d| format!("SR@{}", threshold_key(*d)))
                .collect();
            let _ = writeln!(
                md,
                "| run | {} | NLA F1 | view sim | task success |",
                head.join(" | ")
            );
            let _ = writeln!(md, "|---|{}---|---|---|", "---|".repeat(head.len()));
            let row = |label: &str, m: &RunMetrics| {
                let sr: Vec<String> = SUCCESS_THRESHOLDS
                    .iter()
                    .map(|d| pct(m.success_at.get(&threshold_key(*d)).copied().unwrap_or(0.0)))
                    .collect();
                format!(
                    "| {label} | {} | {:.3} | {} | {} |",
                    sr.join(" | "),
                    m.nla_f1,
                    or_na(m.view_similarity, 3),
                    pct(m.task_success)
                )
            };
            for (i, r) in s.runs.iter().enumerate() {
                let _ = writeln!(md, "{}", row(&format!("{}", i + 1), r));
            }
            let _ = writeln!(md, "{}", row("mean", &s.mean));
            if !s.mean.task_success_by_category.is_empty() {
                let _ = writeln!(md, "\n| category | task success (mean) |\n|---|---|");
                for (cat, v) in &s.mean.task_success_by_category {
                    let _ = writeln!(md, "| {cat} | {} |", pct(*v));
                }
            }
        }
        md
    }
}

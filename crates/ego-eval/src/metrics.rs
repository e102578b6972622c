//! Per-episode outcomes and their summaries, as DESIGN.md "Metrics" defines
//! them: success at distance thresholds, task success, NLA unigram F1, final
//! view similarity, collisions, steps, path length and decision latency.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The paper's success thresholds, metres.
pub const SUCCESS_THRESHOLDS: [f64; 8] = [0.5, 0.8, 1.0, 1.2, 1.5, 2.0, 2.5, 3.0];

/// The JSON key of a threshold: `"0.5"` … `"3.0"`.
pub fn threshold_key(d: f64) -> String {
    format!("{d:.1}")
}

/// What happened in one episode, as the metrics need it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeOutcome {
    /// Episode identifier (`<suite>-<seed>-<index>`).
    pub id: String,
    /// The task category within the suite (the paper's table rows:
    /// `approach`, `say_hi`, `ask_location`, `request_item`, `pick`, `place`,
    /// `enter_left`, …).
    pub category: String,
    /// The policy ended the episode (Stop or a terminal NLA), not the step limit
    /// or a failure.
    pub ended_by_policy: bool,
    /// Geodesic distance on the navigable grid from the final position to the
    /// goal, metres; `None` when the goal cannot be reached from there.
    pub distance_geodesic: Option<f64>,
    /// Straight-line distance to the goal, metres.
    pub distance_euclidean: f64,
    /// The suite's own success rule held.
    pub task_success: bool,
    /// The NLA the policy produced (its last non-stop NLA, else
    /// `Stop and no action` if it stopped, else empty).
    pub nla_predicted: String,
    /// The reference NLA.
    pub nla_reference: String,
    /// SSIM of the final frame against the frame rendered at the goal pose.
    pub view_similarity: Option<f64>,
    /// Collisions during the episode.
    pub collisions: u32,
    /// Decision steps taken.
    pub steps: u32,
    /// Distance walked, metres.
    pub path_length: f64,
    /// Time each decision took, milliseconds.
    pub decide_ms: Vec<f64>,
}

impl EpisodeOutcome {
    /// Success at distance `d`: ended by the policy and geodesic distance < d.
    pub fn success_at(&self, d: f64) -> bool {
        self.ended_by_policy && self.distance_geodesic.is_some_and(|g| g < d)
    }

    /// Unigram F1 of the predicted NLA against the reference.
    pub fn nla_f1(&self) -> f64 {
        ego_action::unigram_f1(&self.nla_predicted, &self.nla_reference)
    }
}

/// The metrics of one run over a set of episodes (or their mean over runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunMetrics {
    /// Episodes in the run.
    pub episodes: usize,
    /// Fraction successful at each threshold, keyed `"0.5"` … `"3.0"`.
    pub success_at: BTreeMap<String, f64>,
    /// Fraction that met the suite's success rule.
    pub task_success: f64,
    /// Task success per category.
    pub task_success_by_category: BTreeMap<String, f64>,
    /// Mean NLA unigram F1.
    pub nla_f1: f64,
    /// Mean final view similarity over the episodes that have one (`None`: none has).
    pub view_similarity: Option<f64>,
    /// Mean collisions per episode.
    pub collisions_per_episode: f64,
    /// Mean decision steps per episode.
    pub steps: f64,
    /// Mean path length per episode, metres.
    pub path_length: f64,
    /// Median decision latency, milliseconds (`None`: no decision was timed).
    pub decide_ms_p50: Option<f64>,
    /// 90th-percentile decision latency, milliseconds (`None`: no decision was timed).
    pub decide_ms_p90: Option<f64>,
}

fn fraction(n: usize, of: usize) -> f64 {
    if of == 0 { 0.0 } else { n as f64 / of as f64 }
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    mean_of_some(values).unwrap_or(0.0)
}

/// The mean, or `None` for no values.
fn mean_of_some(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The q-quantile (0..=1) by linear interpolation between closest ranks
/// (numpy's default); 0 for no values.
pub fn percentile(values: &[f64], q: f64) -> f64 {
    quantile(values, q).unwrap_or(0.0)
}

/// [`percentile`] over the finite values, `None` when there are none.
fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    Some(v[lo] + (v[hi] - v[lo]) * (pos - lo as f64))
}

/// Summarizes one run.
pub fn summarize(outcomes: &[EpisodeOutcome]) -> RunMetrics {
    let n = outcomes.len();
    let success_at = SUCCESS_THRESHOLDS
        .iter()
        .map(|&d| {
            (
                threshold_key(d),
                fraction(outcomes.iter().filter(|o| o.success_at(d)).count(), n),
            )
        })
        .collect();
    let mut by_cat: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for o in outcomes {
        let e = by_cat.entry(o.category.clone()).or_default();
        e.0 += usize::from(o.task_success);
        e.1 += 1;
    }
    let decide: Vec<f64> = outcomes
        .iter()
        .flat_map(|o| o.decide_ms.iter().copied())
        .collect();
    RunMetrics {
        episodes: n,
        success_at,
        task_success: fraction(outcomes.iter().filter(|o| o.task_success).count(), n),
        task_success_by_category: by_cat
            .into_iter()
            .map(|(k, (s, t))| (k, fraction(s, t)))
            .collect(),
        nla_f1: mean(outcomes.iter().map(EpisodeOutcome::nla_f1)),
        view_similarity: mean_of_some(outcomes.iter().filter_map(|o| o.view_similarity)),
        collisions_per_episode: mean(outcomes.iter().map(|o| f64::from(o.collisions))),
        steps: mean(outcomes.iter().map(|o| f64::from(o.steps))),
        path_length: mean(outcomes.iter().map(|o| o.path_length)),
        decide_ms_p50: quantile(&decide, 0.5),
        decide_ms_p90: quantile(&decide, 0.9),
    }
}

/// The mean of several runs, field by field (as the paper's appendix reports).
pub fn mean_of_runs(runs: &[RunMetrics]) -> RunMetrics {
    let avg = |f: &dyn Fn(&RunMetrics) -> f64| mean(runs.iter().map(f));
    // Over the runs that have the value.
    let avg_some = |f: &dyn Fn(&RunMetrics) -> Option<f64>| mean_of_some(runs.iter().filter_map(f));
    let keyed = |f: &dyn Fn(&RunMetrics) -> &BTreeMap<String, f64>| {
        let mut keys: Vec<&String> = runs.iter().flat_map(|r| f(r).keys()).collect();
        keys.sort();
        keys.dedup();
        keys.into_iter()
            .map(|k| {
                (
                    k.clone(),
                    mean(runs.iter().filter_map(|r| f(r).get(k).copied())),
                )
            })
            .collect::<BTreeMap<_, _>>()
    };
    RunMetrics {
        episodes: runs.first().map_or(0, |r| r.episodes),
        success_at: keyed(&|r| &r.success_at),
        task_success: avg(&|r| r.task_success),
        task_success_by_category: keyed(&|r| &r.task_success_by_category),
        nla_f1: avg(&|r| r.nla_f1),
        view_similarity: avg_some(&|r| r.view_similarity),
        collisions_per_episode: avg(&|r| r.collisions_per_episode),
        steps: avg(&|r| r.steps),
        path_length: avg(&|r| r.path_length),
        decide_ms_p50: avg_some(&|r| r.decide_ms_p50),
        decide_ms_p90: avg_some(&|r| r.decide_ms_p90),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(ended: bool, dist: Option<f64>, success: bool, nla: &str) -> EpisodeOutcome {
        EpisodeOutcome {
            id: "t".into(),
            category: if success { "a".into() } else { "b".into() },
            ended_by_policy: ended,
            distance_geodesic: dist,
            distance_euclidean: dist.unwrap_or(9.0),
            task_success: success,
            nla_predicted: nla.into(),
            nla_reference: "Say hi to the man".into(),
            view_similarity: Some(0.5),
            collisions: 2,
            steps: 10,
            path_length: 3.0,
            decide_ms: vec![1.0, 2.0, 3.0, 4.0],
        }
    }

    #[test]
    fn success_needs_the_policy_to_stop_and_strict_distance() {
        let o = outcome(true, Some(1.0), true, "");
        assert!(!o.success_at(1.0));
        assert!(o.success_at(1.2));
        let o = outcome(false, Some(0.1), true, "");
        assert!(!o.success_at(3.0));
        let o = outcome(true, None, true, "");
        assert!(!o.success_at(3.0));
    }

    #[test]
    fn summary_by_hand() {
        let runs = [
            outcome(true, Some(0.4), true, "Say hi to the man"),
            outcome(true, Some(1.1), false, "Say hi"),
            outcome(false, Some(0.2), false, ""),
            outcome(true, None, true, "Wave"),
        ];
        let m = summarize(&runs);
        assert_eq!(m.episodes, 4);
        assert!((m.success_at["0.5"] - 0.25).abs() < 1e-12);
        assert!((m.success_at["1.2"] - 0.5).abs() < 1e-12);
        assert!((m.success_at["3.0"] - 0.5).abs() < 1e-12);
        assert!((m.task_success - 0.5).abs() < 1e-12);
        assert!((m.task_success_by_category["a"] - 1.0).abs() < 1e-12);
        // F1: 1; "say hi" vs 5 tokens: P=1, R=2/5 → 4/7; 0; 0.
        assert!((m.nla_f1 - (1.0 + 4.0 / 7.0) / 4.0).abs() < 1e-12);
        assert!((m.collisions_per_episode - 2.0).abs() < 1e-12);
        // 16 latencies: 1,2,3,4 four times; p50 = 2.5, p90 = 4.
        assert!((m.decide_ms_p50.unwrap() - 2.5).abs() < 1e-12);
        assert!((m.decide_ms_p90.unwrap() - 4.0).abs() < 1e-12);
        assert!((m.view_similarity.unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_metric_with_no_values_is_none_not_zero() {
        // Reported as 0.000 before: a perfect-looking latency, the worst view similarity.
        let mut o = outcome(true, Some(0.4), true, "Say hi");
        o.view_similarity = None;
        o.decide_ms.clear();
        let m = summarize(&[o.clone(), o]);
        assert_eq!(
            (m.view_similarity, m.decide_ms_p50, m.decide_ms_p90),
            (None, None, None)
        );
        let v = serde_json::to_value(&m).unwrap();
        assert!(
            v["view_similarity"].is_null() && v["decide_ms_p50"].is_null(),
            "{v}"
        );
        let back: RunMetrics = serde_json::from_value(v).unwrap();
        assert_eq!(back, m);
        // The mean of runs is over the runs that have the value.
        let timed = summarize(&[outcome(true, Some(0.4), true, "")]);
        let mean = mean_of_runs(&[m.clone(), timed]);
        assert!((mean.decide_ms_p50.unwrap() - 2.5).abs() < 1e-12);
        assert!((mean.view_similarity.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(mean_of_runs(&[m.clone(), m]).view_similarity, None);
    }

    #[test]
    fn percentile_interpolates() {
        assert!((percentile(&[10.0, 20.0, 30.0, 40.0, 50.0], 0.9) - 46.0).abs() < 1e-12);
        assert!(percentile(&[], 0.5).abs() < 1e-12);
    }

    #[test]
    fn mean_of_runs_averages_fields() {
        let a = summarize(&[outcome(true, Some(0.4), true, "Say hi to the man")]);
        let b = summarize(&[outcome(true, Some(2.0), false, "")]);
        let m = mean_of_runs(&[a, b]);
        assert!((m.success_at["0.5"] - 0.5).abs() < 1e-12);
        assert!((m.task_success - 0.5).abs() < 1e-12);
        assert!((m.task_success_by_category["a"] - 1.0).abs() < 1e-12);
        assert!((m.task_success_by_category["b"] - 0.0).abs() < 1e-12);
    }
}

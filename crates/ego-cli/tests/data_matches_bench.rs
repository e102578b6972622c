//! The simulator data source against the benchmark: a demonstration's
//! targets are the actions of the benchmark's own oracle steps on the same
//! episodes (run 1). Here, above both crates, so that `ego-data` does not
//! depend on `ego-eval`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::Path;

use ego_data::{NoProgress, SimConfig, build_sim, read_samples};
use ego_eval::{BenchConfig, run_episode};
use ego_runtime::AgentConfig;
use ego_sim::{NoiseMode, PolicySpec, Suite};

fn config(episodes: usize, policy: PolicySpec) -> SimConfig {
    SimConfig {
        suites: vec![Suite::HriSingle],
        episodes,
        seed: 3,
        policy,
        agent: AgentConfig::default(),
        noise: NoiseMode::Off,
    }
}

/// Every sample of the first shard, as JSON.
fn shard_json(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("shard-00000.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn demonstrations_are_the_benchmarks_oracle_steps() {
    let out = tempfile::tempdir().unwrap();
    let c = config(2, PolicySpec::Oracle);
    let m = build_sim(out.path(), &c, 16, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!((m.source.as_str(), m.units, m.shards.len()), ("sim", 2, 1));
    let samples = shard_json(out.path());
    assert_eq!(samples.len() as u64, m.samples);
    // the same episodes run by the benchmark: our targets are its steps' actions
    let bench = BenchConfig {
        suites: c.suites.clone(),
        episodes: c.episodes,
        runs: 1,
        seed: c.seed,
        policy: PolicySpec::Oracle,
        agent: c.agent,
        noise: c.noise,
        save_frames: false,
    };
    let mut expected = Vec::new();
    for e in ego_eval::generate(&bench).unwrap() {
        let r = run_episode(&e, 1, &bench).unwrap();
        for s in &r.record.steps {
            expected.push((e.id.clone(), s.step as usize, s.actions.join("; ")));
        }
    }
    let got: Vec<(String, usize, String)> = samples
        .iter()
        .map(|s| {
            (
                s["meta"]["episode"].as_str().unwrap().to_string(),
                s["meta"]["step"].as_u64().unwrap() as usize,
                s["target"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    assert_eq!(got, expected);
    // each episode ends with an NLA or the stop, and recent actions are the earlier targets
    for w in samples.windows(2) {
        if w[0]["meta"]["episode"] == w[1]["meta"]["episode"] {
            let recent = w[1]["recent"].as_array().unwrap();
            assert_eq!(recent[recent.len() - 2]["actions"], w[0]["target"]);
        } else {
            let last = ego_action::parse(w[0]["target"].as_str().unwrap()).unwrap();
            assert!(
                last.iter().any(ego_action::Action::is_nla),
                "{}",
                w[0]["target"]
            );
        }
    }
    // images at their slots' resolutions, paths relative to the folder
    for (_, _, s) in read_samples(out.path()).unwrap() {
        let images = s
            .prepare_images(&ego_context::ImageOptions::default())
            .unwrap();
        assert!(images.history.iter().all(|i| i.height() == 240));
        assert!(images.recent.iter().all(|i| i.height() == 480));
    }
}

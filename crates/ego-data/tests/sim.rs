//! The simulator and `DAgger` sources: the agent loop drives, the oracle labels.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{shard_json, tree};
use ego_data::{Manifest, NoProgress, Progress, SimConfig, build_sim, read_samples};
use ego_eval::{BenchConfig, PolicySpec, run_episode};
use ego_runtime::AgentConfig;
use ego_sim::{NoiseMode, Suite};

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

#[test]
fn demonstrations_are_the_benchmarks_oracle_steps() {
    let out = tempfile::tempdir().unwrap();
    let c = config(2, PolicySpec::Oracle);
    let m = build_sim(out.path(), &c, 16, &NoProgress).unwrap();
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

#[test]
fn dagger_labels_the_visited_states_with_the_oracle() {
    let out = tempfile::tempdir().unwrap();
    let mut c = config(1, PolicySpec::Random);
    c.agent.max_steps = 5;
    let m = build_sim(out.path(), &c, 16, &NoProgress).unwrap();
    assert_eq!((m.source.as_str(), m.samples), ("dagger", 5));
    let samples = shard_json(out.path());
    let mut differ = 0;
    for (k, s) in samples.iter().enumerate() {
        assert_eq!(s["meta"]["policy"], "random");
        let executed = s["meta"]["executed"].as_str().unwrap();
        if executed != s["target"].as_str().unwrap() {
            differ += 1;
        }
        // the context shows what the driving policy did, not the labels
        if k > 0 {
            let recent = s["recent"].as_array().unwrap();
            assert_eq!(
                recent[recent.len() - 2]["actions"],
                samples[k - 1]["meta"]["executed"]
            );
        }
    }
    assert!(
        differ > 0,
        "a random policy never agrees with the oracle five times"
    );
}

/// Panics when the `n`-th unit finishes: a build killed midway.
struct KillAt(usize, AtomicUsize);

impl Progress for KillAt {
    fn unit_done(&self, _samples: usize) {
        assert!(
            self.1.fetch_add(1, Ordering::SeqCst) + 1 != self.0,
            "killed"
        );
    }
}

#[test]
fn resume_after_a_kill_midway_ends_identical() {
    let c = config(3, PolicySpec::Oracle);
    let fresh = tempfile::tempdir().unwrap();
    build_sim(fresh.path(), &c, 1, &NoProgress).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let kill = Arc::new(KillAt(2, AtomicUsize::new(0)));
    let k = kill.clone();
    let path = dir.path().to_path_buf();
    let c2 = c.clone();
    let r = std::thread::spawn(move || build_sim(&path, &c2, 1, &*k)).join();
    assert!(r.is_err(), "the build was killed");
    // one shard whole and listed, the next not written; the manifest says incomplete
    let m = Manifest::read(dir.path()).unwrap();
    assert!(!m.complete);
    assert_eq!(m.shards.len(), 1);
    assert!(!dir.path().join("shard-00001.jsonl").exists());
    // a half-built folder does not export
    let e = ego_data::export(
        dir.path(),
        &dir.path().join("x.jsonl"),
        ego_data::ExportFormat::MsSwift,
        &ego_data::Balance::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("did not finish"), "{e}");
    // a write cut off by the kill
    std::fs::write(
        dir.path().join(".shard-00001.jsonl.egodata-tmp"),
        b"{\"half",
    )
    .unwrap();
    build_sim(dir.path(), &c, 1, &NoProgress).unwrap();
    assert_eq!(tree(dir.path()), tree(fresh.path()));
    assert!(Manifest::read(dir.path()).unwrap().complete);
}

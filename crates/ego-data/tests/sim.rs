//! The simulator and `DAgger` sources: the agent loop drives, the oracle labels.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{shard_json, tree};
use ego_data::{Manifest, NoProgress, Progress, SimConfig, build_sim};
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

#[test]
fn dagger_labels_the_visited_states_with_the_oracle() {
    let out = tempfile::tempdir().unwrap();
    let mut c = config(1, PolicySpec::Random);
    c.agent.max_steps = 5;
    let m = build_sim(out.path(), &c, 16, ego_data::Shard::WHOLE, &NoProgress).unwrap();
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
    build_sim(fresh.path(), &c, 1, ego_data::Shard::WHOLE, &NoProgress).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let kill = Arc::new(KillAt(2, AtomicUsize::new(0)));
    let k = kill.clone();
    let path = dir.path().to_path_buf();
    let c2 = c.clone();
    let r =
        std::thread::spawn(move || build_sim(&path, &c2, 1, ego_data::Shard::WHOLE, &*k)).join();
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
        dir.path().join(format!(
            ".shard-00001.jsonl.a1b2c3{}",
            ego_context::TEMP_SUFFIX
        )),
        b"{\"half",
    )
    .unwrap();
    build_sim(dir.path(), &c, 1, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(tree(dir.path()), tree(fresh.path()));
    assert!(Manifest::read(dir.path()).unwrap().complete);
}

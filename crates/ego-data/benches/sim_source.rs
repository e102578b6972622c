//! Samples per second of the simulator source: the oracle drives generated
//! episodes through the agent loop and executor, every decision step becomes
//! a sample, JPEGs and the JSONL shard are written to a fresh folder.
//!
//! `cargo bench -p ego-data --bench sim_source`; the throughput line is
//! samples/s (criterion's elements/s). `EGO_BENCH_EPISODES` (default 4) sets
//! the episodes per suite of one iteration; suites are hri-single and manip.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)] // a bench on known-good inputs

use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ego_data::{NoProgress, SimConfig, build_sim};
use ego_runtime::AgentConfig;
use ego_sim::{NoiseMode, PolicySpec, Suite};

fn config() -> SimConfig {
    let episodes = std::env::var("EGO_BENCH_EPISODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(4);
    SimConfig {
        suites: vec![Suite::HriSingle, Suite::Manip],
        episodes,
        seed: 0,
        policy: PolicySpec::Oracle,
        agent: AgentConfig::default(),
        noise: NoiseMode::Off,
    }
}

fn sim_source(c: &mut Criterion) {
    let config = config();
    let probe = tempfile::tempdir().unwrap();
    let samples = build_sim(
        probe.path(),
        &config,
        16,
        ego_data::Shard::WHOLE,
        &NoProgress,
    )
    .unwrap()
    .samples;
    let mut g = c.benchmark_group("data_sim");
    g.throughput(Throughput::Elements(samples));
    g.sample_size(10);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(8));
    g.bench_function(format!("{samples}_samples"), |b| {
        b.iter_with_setup(
            || tempfile::tempdir().unwrap(),
            |dir| build_sim(dir.path(), &config, 16, ego_data::Shard::WHOLE, &NoProgress).unwrap(),
        );
    });
    g.finish();
}

criterion_group!(benches, sim_source);
criterion_main!(benches);

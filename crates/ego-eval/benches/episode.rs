//! One closed-loop oracle episode in the simulator (render, memory + sample
//! with 480p/240p JPEG encoding, decide, plan, execute at 50 Hz), and the
//! per-step cost derived from it.
#![allow(missing_docs, clippy::unwrap_used)] // a bench on known-good inputs

use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use ego_eval::{BenchConfig, run_episode};
use ego_runtime::AgentConfig;
use ego_sim::{NoiseMode, PolicySpec, Suite, generate_episode};

fn bench(c: &mut Criterion) {
    let config = BenchConfig {
        suites: vec![Suite::HriSingle],
        episodes: 1,
        runs: 1,
        seed: 0,
        policy: PolicySpec::Oracle,
        agent: AgentConfig::default(),
        noise: NoiseMode::Off,
        save_frames: false,
    };
    let mut g = c.benchmark_group("closed_loop");
    g.sample_size(10);
    for suite in [Suite::HriSingle, Suite::Vln] {
        let episode = Arc::new(generate_episode(suite, 0, 0).unwrap());
        let steps = run_episode(&episode, 1, &config)
            .unwrap()
            .record
            .steps
            .len();
        g.bench_function(format!("oracle_episode_{suite}_{steps}_steps"), |b| {
            b.iter(|| {
                run_episode(&episode, 1, &config)
                    .unwrap()
                    .record
                    .steps
                    .len()
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Hot paths of the simulator: rendering a 640x480 frame of generated scenes,
//! integrating a segment with collisions, one oracle decision.
//! Run: `cargo bench -p ego-sim -- --warm-up-time 1 --measurement-time 5`.
#![allow(missing_docs, clippy::unwrap_used)] // benchmark setup unwraps like tests do

use criterion::{Criterion, criterion_group, criterion_main};
use ego_runtime::Segment;
use ego_sim::{Oracle, OracleConfig, Renderer, Suite, WorldOptions, generate_episode};

fn render(c: &mut Criterion) {
    for suite in [Suite::HriMulti, Suite::Manip, Suite::Traverse, Suite::Vln] {
        let e = generate_episode(suite, 1, 0).unwrap();
        let mut w = e.world(WorldOptions::default()).unwrap();
        let tris = w.mesh().tris.len();
        let mut r = Renderer::new();
        c.bench_function(&format!("render_640x480_{suite}_{tris}tris"), |b| {
            b.iter(|| w.render(&mut r));
        });
    }
}

fn step(c: &mut Criterion) {
    let e = generate_episode(Suite::Vln, 1, 0).unwrap();
    let w0 = e.world(WorldOptions::default()).unwrap();
    let seg = Segment {
        vx: 0.5,
        wz: 0.3,
        duration: 1.5,
        ..Segment::default()
    };
    c.bench_function("step_1.5s_segment_vln", |b| {
        b.iter(|| {
            let mut w = w0.probe();
            w.step(&seg)
        });
    });
    let oracle = Oracle::new(&e, OracleConfig::default()).unwrap();
    c.bench_function("oracle_decision_vln", |b| {
        b.iter(|| oracle.next_actions(&w0));
    });
    c.bench_function("generate_episode_vln", |b| {
        b.iter(|| generate_episode(Suite::Vln, 1, 3).unwrap());
    });
}

criterion_group!(benches, render, step);
criterion_main!(benches);

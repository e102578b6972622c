//! Parse + print throughput on typical and messy model outputs.
#![allow(missing_docs, clippy::unwrap_used)] // a bench on known-good inputs

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ego_action::{parse, print};

const OUTPUTS: [&str; 6] = [
    "Turn left 20.0 degrees; Move forward 0.60 meters",
    "Move forward 0.26 meters; Look down 10.0 degrees; Pick up the water bottle",
    "The next action is turn LEFT 30deg, then move forward 0.5m.",
    "Ask \u{201c}Could you please show me the way to the reception?\u{201d}",
    "- Right sidewalk 40 cm\n- Lower down 0.08 meters\n- Stop and no action",
    "Turn right 12.5 degrees; Move forward 1.20 meters; Left sidewalk 0.20 meters; Say hi to the man",
];

fn bench(c: &mut Criterion) {
    let bytes: usize = OUTPUTS.iter().map(|s| s.len()).sum();
    let mut g = c.benchmark_group("action");
    g.throughput(Throughput::Bytes(bytes as u64));
    g.bench_function("parse", |b| {
        b.iter(|| {
            OUTPUTS
                .iter()
                .map(|s| parse(std::hint::black_box(s)).unwrap().len())
                .sum::<usize>()
        });
    });
    let parsed: Vec<_> = OUTPUTS.iter().map(|s| parse(s).unwrap()).collect();
    g.bench_function("print", |b| {
        b.iter(|| {
            parsed
                .iter()
                .map(|a| print(std::hint::black_box(a)).len())
                .sum::<usize>()
        });
    });
    g.bench_function("parse_print", |b| {
        b.iter(|| {
            OUTPUTS
                .iter()
                .map(|s| print(&parse(std::hint::black_box(s)).unwrap()).len())
                .sum::<usize>()
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! One decision step's agent-side work for a 100-frame episode: select the
//! frames, resize and encode what is not cached yet, and render the OpenAI
//! body to JSON bytes.
//!
//! - `step_warm`: the steady state of an episode: 99 earlier steps have filled
//!   the cache; push frame 100, build the sample, render and serialize.
//! - `step_cold`: the same sample from an empty cache (13 resizes + encodes),
//!   the work of a client that caches nothing.
//!
//! Frames are 640×480 synthetic images (the same formula as
//! `scripts/bench_context_python.py`), or the PNG files of `EGO_BENCH_FRAMES`
//! (a folder of `000000.png`…; the script's `--write DIR` makes them).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)] // a bench on known-good inputs

use std::hint::black_box;
use std::sync::Arc;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use ego_context::{
    ChatOptions, EpisodeMemory, ImageOptions, Prompt, history_image, scale_and_encode,
};
use image::{Rgb, RgbImage};

const FRAMES: u32 = 100;
const INSTRUCTION: &str =
    "Approach the person with a grey sweater and ask him the location of the kitchen";

fn synthetic(i: u32) -> RgbImage {
    RgbImage::from_fn(640, 480, |x, y| {
        Rgb([
            ((x + 3 * i) % 256) as u8,
            ((2 * y + i) % 256) as u8,
            (((x / 16 + y / 16 + i) % 2) * 128 + 64) as u8,
        ])
    })
}

fn frames() -> Vec<Arc<RgbImage>> {
    match std::env::var_os("EGO_BENCH_FRAMES") {
        Some(dir) => (0..FRAMES)
            .map(|i| {
                let p = std::path::Path::new(&dir).join(format!("{i:06}.png"));
                Arc::new(
                    image::open(&p)
                        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
                        .into_rgb8(),
                )
            })
            .collect(),
        None => (0..FRAMES).map(|i| Arc::new(synthetic(i))).collect(),
    }
}

fn memory_with(frames: &[Arc<RgbImage>], warm: bool) -> EpisodeMemory {
    let mut m = EpisodeMemory::new(INSTRUCTION);
    for (i, f) in frames.iter().enumerate() {
        m.push_frame(i as f64 * 0.5, Arc::clone(f)).unwrap();
        if warm {
            m.sample().unwrap();
        }
        m.record_action_text("Turn left 12.5 degrees; Move forward 0.30 meters")
            .unwrap();
    }
    m
}

fn step(
    memory: &EpisodeMemory,
    prompt: &Prompt,
    images: &ImageOptions,
    chat: &ChatOptions,
) -> usize {
    let sample = memory.sample().unwrap();
    let body = prompt.render_openai(&sample, images, chat).unwrap();
    body.to_json().unwrap().len()
}

fn bench(c: &mut Criterion) {
    let frames = frames();
    let prompt = Prompt::default();
    let images = ImageOptions::default();
    let chat = ChatOptions::new("egoactor-8b");
    let (last, before) = frames.split_last().unwrap();
    let warm99 = memory_with(before, true);
    let cold100 = memory_with(&frames, false);

    let mut g = c.benchmark_group("context");
    g.sample_size(20);
    g.bench_function("step_warm", |b| {
        b.iter_batched(
            || warm99.clone(),
            |mut m| {
                m.push_frame(99.0 * 0.5, Arc::clone(last)).unwrap();
                black_box(step(&m, &prompt, &images, &chat))
            },
            BatchSize::SmallInput,
        );
    });
    g.bench_function("step_cold", |b| {
        b.iter_batched(
            || cold100.clone(),
            |m| black_box(step(&m, &prompt, &images, &chat)),
            BatchSize::SmallInput,
        );
    });
    g.finish();

    // Where a step's time goes.
    let mut g = c.benchmark_group("parts");
    g.sample_size(20);
    let f = &*frames[0];
    g.bench_function("jpeg_640x480", |b| {
        b.iter(|| scale_and_encode(black_box(f), 480, 90).unwrap());
    });
    g.bench_function("resize_encode_320x240", |b| {
        b.iter(|| scale_and_encode(black_box(f), 240, 90).unwrap());
    });
    // For the choice of encoder: the `image` crate's own JPEG encoder on the same frame.
    g.bench_function("image_crate_jpeg_640x480", |b| {
        b.iter(|| {
            let mut out = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
                .encode_image(black_box(f))
                .unwrap();
            out
        });
    });
    // A session client's work per step: the history image of a 1080p camera JPEG
    // (decode, resize to 240p, encode), what it keeps of a frame leaving the window.
    let camera = RgbImage::from_fn(1920, 1080, |x, y| {
        Rgb([
            (x % 256) as u8,
            (y % 256) as u8,
            ((x / 7 + y / 5) % 256) as u8,
        ])
    });
    let camera = scale_and_encode(&camera, 1080, 90).unwrap();
    g.bench_function("history_image_of_1080p_jpeg", |b| {
        b.iter(|| history_image(black_box(camera.jpeg()), &images).unwrap());
    });
    let warm = memory_with(&frames, true);
    g.bench_function("render_cached_body", |b| {
        b.iter(|| step(&warm, &prompt, &images, &chat));
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

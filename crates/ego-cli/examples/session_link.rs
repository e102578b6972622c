//! Stateless vs session decisions over one link, interleaved step by step: bytes sent,
//! agent-side work (frame in hand to request built) and step latency, for the frames and
//! actions of an oracle episode in the simulator. The camera's JPEG is emulated by
//! encoding each rendered frame once at quality 90 (what the G1 image server sends);
//! the stateless client sees its decoding, as the agent's memory would.
//!
//! ```sh
//! egoactor serve --model-dir crates/ego-qwen3vl/tests/data/tiny --addr 127.0.0.1:8000 &
//! cargo run --release -p ego-cli --example session_link -- http://127.0.0.1:8000/v1 tiny 30
//! ```
//! It prints one JSON line per step and a summary (p50/p90). `scripts/bench_sessions.sh`
//! runs it directly and through a shaped link.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a measurement script: a failure ends it

use std::sync::Arc;
use std::time::{Duration, Instant};

use ego_context::{ChatOptions, EpisodeMemory, ImageOptions, Prompt};
use ego_policy::{CameraImage, FrameStep, HttpConfig, HttpPolicy, Policy, SessionPolicy};
use ego_runtime::{Executor, ExecutorConfig};
use ego_sim::{Oracle, OracleConfig, Renderer, SimIo, Suite, generate_episode, lock};

fn percentile(v: &[f64], p: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((s.len() as f64 - 1.0) * p).round() as usize]
}

/// `ENDPOINT MODEL STEPS` from the command line, as the clients' configuration.
fn options() -> (HttpConfig, String, usize) {
    let args: Vec<String> = std::env::args().collect();
    let endpoint = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "http://127.0.0.1:8000/v1".into());
    let model = args.get(2).cloned().unwrap_or_else(|| "tiny".into());
    let steps: usize = args.get(3).map_or(30, |s| s.parse().unwrap());
    let config = HttpConfig {
        temperature: 0.0,
        max_tokens: 8,
        api_key_env: None,
        timeout: Duration::from_mins(2),
        ..HttpConfig::new(endpoint, model.clone())
    };
    (config, model, steps)
}

fn main() {
    let (config, model, steps) = options();
    let episode = generate_episode(Suite::Vln, 0, 0).unwrap();
    let world = episode
        .world(episode.world_options(0, ego_sim::NoiseMode::Off))
        .unwrap();
    let mut io = SimIo::new(world);
    let oracle = Oracle::new(&episode, OracleConfig::default()).unwrap();
    let mut executor = Executor::new(ExecutorConfig::default()).unwrap();
    let mut renderer = Renderer::new();
    let mut http = HttpPolicy::new(config.clone()).unwrap();
    let mut session = SessionPolicy::new(config).unwrap();
    http.begin_episode(0);
    session.begin_episode(0);
    let mut memory = EpisodeMemory::new(episode.instruction.clone());
    let instruction: Arc<str> = episode.instruction.clone().into();
    let prompt = Prompt::default();
    let mut executed: Option<String> = None;
    let (mut lat_a, mut lat_b, mut work_a, mut work_b) = (vec![], vec![], vec![], vec![]);
    let (mut bytes_a, mut bytes_b) = (vec![], vec![]);
    for k in 0..steps {
        let (pixels, t) = {
            let mut w = lock(&io.world);
            (w.render(&mut renderer), w.time())
        };
        let (jpeg, decoded) = camera_jpeg(&pixels);

        // Stateless: memory, sample, request (the agent's context step, then the policy's).
        let t0 = Instant::now();
        if let Some(e) = &executed {
            memory.record_action_text(e.clone()).unwrap();
            memory.compact().unwrap();
        }
        memory.push_frame(t, decoded).unwrap();
        let sample = memory.sample().unwrap();
        let context_ms = t0.elapsed().as_secs_f64() * 1e3;
        let body = prompt
            .render_openai(
                &sample,
                &ImageOptions::default(),
                &ChatOptions::new(model.clone()),
            )
            .unwrap()
            .to_json()
            .unwrap();
        let t1 = Instant::now();
        let a = http.decide(&sample);
        let stateless_ms = t1.elapsed().as_secs_f64() * 1e3;

        let before = session.bytes_sent();
        let step = FrameStep {
            instruction: Arc::clone(&instruction),
            index: k as u64,
            t,
            image: CameraImage::Jpeg(jpeg),
            executed: executed.clone(),
        };
        let t2 = Instant::now();
        let b = session.decide_frame(&step);
        let session_ms = t2.elapsed().as_secs_f64() * 1e3;
        let work_session = b
            .as_ref()
            .map_or(0.0, |d| d.timings.build.as_secs_f64() * 1e3);
        let work_stateless = context_ms
            + a.as_ref()
                .map_or(0.0, |d| d.timings.build.as_secs_f64() * 1e3);
        let same = match (&a, &b) {
            (Ok(x), Ok(y)) => x.raw == y.raw,
            (Err(_), Err(_)) => true,
            _ => false,
        };
        println!(
            "{}",
            serde_json::json!({
                "step": k, "stateless_bytes": body.len(), "session_bytes": session.bytes_sent() - before,
                "stateless_ms": stateless_ms, "session_ms": session_ms,
                "stateless_work_ms": work_stateless, "session_work_ms": work_session,
                "same_answer": same,
            })
        );
        lat_a.push(stateless_ms);
        lat_b.push(session_ms);
        work_a.push(work_stateless);
        work_b.push(work_session);
        bytes_a.push(body.len() as f64);
        bytes_b.push((session.bytes_sent() - before) as f64);
        // The oracle drives the body, whatever the tiny model said.
        let actions = oracle.next_actions(&lock(&io.world));
        let report = io.execute(&mut executor, &actions).unwrap();
        executed = Some(ego_action::print(&report.executed));
        if report.ending.is_some() {
            executed = Some(String::new());
        }
    }
    summary(steps, &bytes_a, &bytes_b, &lat_a, &lat_b, &work_a, &work_b);
}

/// A rendered frame as a camera would send it (JPEG, quality 90), and its decoding.
fn camera_jpeg(pixels: &image::RgbImage) -> (Arc<[u8]>, image::RgbImage) {
    let mut jpeg = std::io::Cursor::new(Vec::new());
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90)
        .encode_image(pixels)
        .unwrap();
    let jpeg: Arc<[u8]> = jpeg.into_inner().into();
    let decoded = image::load_from_memory(&jpeg).unwrap().to_rgb8();
    (jpeg, decoded)
}

/// The summary line: steady-state bytes (from step 13, when the sample is full), p50/p90.
fn summary(
    steps: usize,
    bytes_a: &[f64],
    bytes_b: &[f64],
    lat_a: &[f64],
    lat_b: &[f64],
    work_a: &[f64],
    work_b: &[f64],
) {
    let steady = |v: &[f64]| v[v.len().min(13)..].to_vec();
    println!(
        "{}",
        serde_json::json!({
            "summary": {
                "steps": steps,
                "bytes_per_step_steady_mean": {
                    "stateless": steady(bytes_a).iter().sum::<f64>() / steady(bytes_a).len().max(1) as f64,
                    "session": steady(bytes_b).iter().sum::<f64>() / steady(bytes_b).len().max(1) as f64,
                },
                "latency_ms": {
                    "stateless": {"p50": percentile(lat_a, 0.5), "p90": percentile(lat_a, 0.9)},
                    "session": {"p50": percentile(lat_b, 0.5), "p90": percentile(lat_b, 0.9)},
                },
                "agent_work_ms": {
                    "stateless": {"p50": percentile(work_a, 0.5), "p90": percentile(work_a, 0.9)},
                    "session": {"p50": percentile(work_b, 0.5), "p90": percentile(work_b, 0.9)},
                },
            }
        })
    );
}

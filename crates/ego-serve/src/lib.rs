//! `egoactor serve`: the native Qwen3-VL engine behind an OpenAI-compatible HTTP API,
//! bounded against hostile clients.
//!
//! Routes: `POST /v1/chat/completions` (`"stream": true` answers with server-sent
//! events) and `GET /v1/models`, also without the `/v1` prefix. Bad requests get a 4xx
//! with OpenAI's `{"error": {"message", "type", "param", "code"}}` body naming what is
//! wrong and, for a limit, the option that sets it: 400 past `--max-images`,
//! `--max-image-pixels` (after the processor's resize), `--max-prompt-tokens` or the
//! model's positions; 404 `model_not_found` for a `model` this server does not serve;
//! 408 for a body slower than `--body-timeout`; 413 past `--max-request-bytes`; 431 for
//! headers over 64 kibibytes; 503 `server_busy` with `Retry-After` when the queue is full.
//!
//! The HTTP stack is hyper (HTTP/1.1, and HTTP/2 by prior knowledge) with axum's
//! routing, on tokio. [`ServeConfig`] holds every bound: connections at once, the
//! queue of generation requests, the time a client has for its headers and its body,
//! a connection's lifetime. The engine runs on its own thread, one request at a time
//! (`worker`); slow or stalled clients hold a connection slot, never the engine.

mod activity;
mod api;
mod config;
mod error;
mod listener;
mod session_api;
mod sessions;
mod stream;
mod worker;

use std::net::SocketAddr;
use std::sync::atomic::AtomicU64;
use std::time::Duration;

use anyhow::Context;
use ego_qwen3vl::{Engine, GenerateOptions};

pub use self::config::{
    DEFAULT_MAX_IMAGE_PIXELS, DEFAULT_MAX_IMAGES, DEFAULT_MAX_PROMPT_TOKENS, MAX_HEADER_BYTES,
    ServeConfig,
};

/// The sampling defaults a request starts from: the checkpoint's `generation_config.json`
/// (its temperature when it samples, greedy when it does not).
fn defaults(engine: &Engine) -> GenerateOptions {
    let d = engine.generation_defaults();
    GenerateOptions {
        temperature: if d.do_sample == Some(true) {
            d.temperature.unwrap_or(1.0)
        } else {
            0.0
        },
        ..GenerateOptions::default()
    }
}

/// Serves `engine` until the process ends. `ready` is called with the bound address
/// once the socket listens.
pub fn serve(
    engine: Engine,
    config: ServeConfig,
    ready: impl FnOnce(SocketAddr) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let listener = std::net::TcpListener::bind(config.addr)
        .with_context(|| format!("cannot listen on {}", config.addr))?;
    listener.set_nonblocking(true)?;
    let addr = listener.local_addr()?;
    let defaults = defaults(&engine);
    let queue = worker::Queue::start(engine, config.prompt, config.max_queue)
        .context("cannot start the engine's thread")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("serve")
        .build()
        .context("cannot start the server's runtime")?;
    let state = api::AppState {
        queue,
        config: config.clone(),
        defaults,
        seq: AtomicU64::new(0),
        sessions: sessions::Sessions::new(config.session_ttl, config.max_sessions),
        decoding: tokio::sync::Semaphore::new(
            std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
        ),
        buffered: tokio::sync::Semaphore::new(api::kib(
            config.max_buffered_bytes.max(config.max_request_bytes),
        ) as usize),
    };
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let state = std::sync::Arc::new(state);
        let sweep = (config.session_ttl / 4).clamp(Duration::from_secs(1), Duration::from_secs(30));
        let swept = state.clone();
        tokio::spawn(async move {
            loop {
                tokio::time::sleep(sweep).await;
                swept.sessions.sweep();
            }
        });
        ready(addr)?;
        listener::accept_loop(listener, api::router(state), config).await;
        Ok(())
    })
}

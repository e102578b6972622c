//! The routes: `GET /v1/models`, `POST /v1/chat/completions` (also without `/v1`), and
//! JSON 404/405 answers for everything else.

use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use axum::Router;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{Method, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use ego_qwen3vl::{FinishReason, GenerateOptions, Generation};
use serde_json::{Value, json};

use crate::config::ServeConfig;
use crate::error::ApiError;
use crate::stream::event_stream;
use crate::worker::{Event, Queue};

/// What every handler shares.
pub(crate) struct AppState {
    pub(crate) queue: Queue,
    pub(crate) config: ServeConfig,
    /// Sampling defaults from the checkpoint's `generation_config.json`.
    pub(crate) defaults: GenerateOptions,
    pub(crate) seq: AtomicU64,
    pub(crate) sessions: crate::sessions::Sessions,
    /// Chat requests decoding their images at once (one per core): with
    /// [`decode_limit`], what the server holds in decoded images is bounded.
    pub(crate) decoding: tokio::sync::Semaphore,
    /// Request bodies held at once, in kibibytes ([`ServeConfig::max_buffered_bytes`]).
    pub(crate) buffered: tokio::sync::Semaphore,
}

/// A request body and its share of [`AppState::buffered`], held while it is alive.
pub(crate) struct RequestBody<'a> {
    pub(crate) bytes: axum::body::Bytes,
    pub(crate) budget: tokio::sync::SemaphorePermit<'a>,
}

impl std::ops::Deref for RequestBody<'_> {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        &self.bytes
    }
}

/// Kibibytes, rounded up: the unit of [`AppState::buffered`].
pub(crate) fn kib(bytes: usize) -> u32 {
    u32::try_from(bytes.div_ceil(1024)).unwrap_or(u32::MAX)
}

/// Most pixels one image of a chat request with `images` images may decode to: the
/// request's share of what its limits let reach the vision tower (`--max-images`
/// images of `--max-image-pixels` each), never more than the decoder's own limit. A
/// request of 13 frames under the defaults may send 4 MP each, one image 40 MP; 32
/// images of 40 MP (3.8 GB decoded from a few hundred kilobytes of PNG) are refused.
pub(crate) fn decode_limit(images: usize, limits: &ego_qwen3vl::PromptLimits) -> u64 {
    let budget = (limits.max_images.max(1) as u64).saturating_mul(limits.max_image_pixels);
    let share = budget / images.max(1) as u64;
    // Room for the processor's rounding to its 32-pixel factor: an image that rounds
    // down to --max-image-pixels decodes.
    let side = (share as f64).sqrt() + 32.0;
    ((side * side) as u64).min(ego_context::ImageOptions::default().max_pixels)
}

pub(crate) fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/v1/models", get(models))
        .route("/models", get(models))
        .route("/v1/chat/completions", post(chat))
        .route("/chat/completions", post(chat))
        .fallback(no_route)
        .route("/v1/egoacting/sessions", post(crate::session_api::open))
        .route(
            "/v1/egoacting/sessions/{id}",
            get(crate::session_api::show).delete(crate::session_api::close),
        )
        .route(
            "/v1/egoacting/sessions/{id}/steps",
            post(crate::session_api::step),
        )
        .route(
            "/v1/egoacting/sessions/{id}/frames",
            post(crate::session_api::frame),
        )
        .method_not_allowed_fallback(not_allowed)
        .with_state(state)
}

async fn no_route(uri: Uri) -> ApiError {
    ApiError::invalid(StatusCode::NOT_FOUND, format!("no route {:?}", uri.path()))
}

async fn not_allowed(method: Method, uri: Uri) -> ApiError {
    ApiError::invalid(
        StatusCode::METHOD_NOT_ALLOWED,
        format!("{method} is not allowed on {}", uri.path()),
    )
}

async fn models(State(s): State<Arc<AppState>>) -> Response {
    axum::Json(json!({"object": "list", "data": [{
        "id": s.queue.model(), "object": "model", "owned_by": "egoactor",
    }]}))
    .into_response()
}

pub(crate) fn now_s() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// Sampling fields a client may set (a chat request's, or a session's `options`).
#[derive(Debug, Clone, Copy, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Sampling {
    pub(crate) max_tokens: Option<u32>,
    pub(crate) temperature: Option<f64>,
    pub(crate) top_p: Option<f64>,
    pub(crate) top_k: Option<u32>,
    pub(crate) seed: Option<u64>,
}

/// `fields` over the checkpoint's defaults, each checked.
pub(crate) fn sampling(
    fields: &Sampling,
    defaults: &GenerateOptions,
    max_tokens: usize,
) -> Result<GenerateOptions, ApiError> {
    let bad = |m: String| ApiError::invalid(StatusCode::BAD_REQUEST, m);
    let mut o = defaults.clone();
    if let Some(m) = fields.max_tokens {
        if !(1..=max_tokens).contains(&(m as usize)) {
            return Err(bad(format!(
                "`max_tokens` must be an integer in 1..={max_tokens} (the server's --max-tokens-limit)"
            )));
        }
        o.max_new_tokens = m as usize;
    }
    if let Some(t) = fields.temperature {
        if !(0.0..=100.0).contains(&t) {
            return Err(bad("`temperature` must be in [0, 100]".into()));
        }
        o.temperature = t;
    }
    if let Some(p) = fields.top_p {
        if !(p > 0.0 && p <= 1.0) {
            return Err(bad("`top_p` must be in (0, 1]".into()));
        }
        o.top_p = p;
    }
    if let Some(k) = fields.top_k {
        o.top_k = k as usize;
    }
    if let Some(s) = fields.seed {
        o.seed = s;
    }
    Ok(o)
}

/// A chat request's sampling options.
fn options(
    req: &ego_context::ChatRequest,
    defaults: &GenerateOptions,
    max_tokens: usize,
) -> Result<GenerateOptions, ApiError> {
    if req.n.is_some_and(|n| n != 1) {
        return Err(ApiError::invalid(
            StatusCode::BAD_REQUEST,
            "only `n` = 1 is supported",
        ));
    }
    let fields = Sampling {
        max_tokens: req.max_completion_tokens.or(req.max_tokens),
        temperature: req.temperature,
        top_p: req.top_p,
        top_k: req.top_k,
        seed: req.seed,
    };
    sampling(&fields, defaults, max_tokens)
}

/// The body, within the size limit, the body timeout and the bytes all bodies may hold.
pub(crate) async fn read_body(request: Request, s: &AppState) -> Result<RequestBody<'_>, ApiError> {
    let config = &s.config;
    let limit = config.max_request_bytes;
    let too_big = || {
        ApiError::invalid(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("the body is over {limit} bytes (the server's --max-request-bytes)"),
        )
    };
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_big());
    }
    let share = declared.map_or(limit, |n| usize::try_from(n).unwrap_or(limit));
    let budget = s.buffered.try_acquire_many(kib(share)).map_err(|_| {
        ApiError::busy(
            1,
            format!(
                "the server holds {} bytes of request bodies already, the most it buffers at once",
                config.max_buffered_bytes.max(limit)
            ),
        )
    })?;
    let read = axum::body::to_bytes(request.into_body(), limit);
    match tokio::time::timeout(config.body_timeout, read).await {
        Err(_) => Err(ApiError::invalid(
            StatusCode::REQUEST_TIMEOUT,
            format!(
                "the body did not arrive within {} s (the server's --body-timeout)",
                config.body_timeout.as_secs_f64()
            ),
        )),
        Ok(Ok(bytes)) => Ok(RequestBody { bytes, budget }),
        Ok(Err(e)) if is_length_limit(&e) => Err(too_big()),
        Ok(Err(e)) => Err(ApiError::invalid(
            StatusCode::BAD_REQUEST,
            format!("cannot read the body: {e}"),
        )),
    }
}

fn is_length_limit(e: &axum::Error) -> bool {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(s) = source {
        if s.is::<http_body_util::LengthLimitError>() {
            return true;
        }
        source = s.source();
    }
    false
}

async fn chat(State(s): State<Arc<AppState>>, request: Request) -> Response {
    match answer(&s, request).await {
        Ok(r) => r,
        Err(e) => {
            tracing::debug!(status = %e.status, message = %e.message, "refused");
            e.into_response()
        }
    }
}

async fn answer(s: &Arc<AppState>, request: Request) -> Result<Response, ApiError> {
    let RequestBody {
        bytes,
        budget: _held,
    } = read_body(request, s).await?;
    let req = ego_context::ChatRequest::from_json(&bytes)
        .map_err(|e| ApiError::invalid(StatusCode::BAD_REQUEST, e.to_string()))?;
    drop(bytes);
    if !req.model.is_empty() && req.model != s.queue.model() {
        return Err(ApiError::coded(
            StatusCode::NOT_FOUND,
            "model_not_found",
            format!(
                "the model {:?} does not exist here; this server serves {:?}",
                req.model,
                s.queue.model()
            ),
        ));
    }
    let options = options(&req, &s.defaults, s.config.max_tokens)?;
    let images = req
        .messages
        .iter()
        .flat_map(|m| &m.content)
        .filter(|p| p.image_url().is_some())
        .count();
    let max_images = s.config.prompt.max_images;
    if images > max_images {
        return Err(ApiError::coded(
            StatusCode::BAD_REQUEST,
            "limit_exceeded",
            format!(
                "images in the request: {images} is over the limit of {max_images} (the server's --max-images)"
            ),
        ));
    }
    let stream = req.stream.unwrap_or(false);
    let decode_max = decode_limit(images, &s.config.prompt);
    let decoding = s
        .decoding
        .acquire()
        .await
        .map_err(|e| ApiError::server(format!("the image decoders are closed: {e}")))?;
    let messages = tokio::task::spawn_blocking(move || {
        ego_qwen3vl::messages_from_chat(&req, None, decode_max)
    })
    .await
    .map_err(|e| ApiError::server(format!("reading the images failed: {e}")))?
    .map_err(|e| {
        let mut e = ApiError::from_engine(e);
        // The engine words an image over the decode limit with the limit's number;
        // the share is named only where it, not the decoder's own cap, was the limit.
        let shared = decode_max < ego_context::ImageOptions::default().max_pixels;
        if shared && e.message.contains(&format!("{decode_max}")) {
            let _ = write!(
                e.message,
                " (each of this request's {images} images may decode to {decode_max} pixels: \
                 the server's --max-images x --max-image-pixels, shared among them)"
            );
        }
        e
    })?;
    drop(decoding);
    let mut events = s.queue.submit(messages, options).map_err(ApiError::from)?;
    match events.recv().await {
        Some(Event::Started) => {}
        Some(Event::Refused(e) | Event::Done(Err(e))) => return Err(ApiError::from_engine(e)),
        Some(Event::Piece(_) | Event::Done(Ok(_))) | None => {
            return Err(ApiError::server("the engine ended the request unanswered"));
        }
    }
    let id = format!("chatcmpl-{}", s.seq.fetch_add(1, Ordering::Relaxed) + 1);
    let model = s.queue.model().to_string();
    if stream {
        let body = Body::from_stream(event_stream(events, id, now_s(), model));
        return Ok((
            [
                (header::CONTENT_TYPE, "text/event-stream"),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            body,
        )
            .into_response());
    }
    loop {
        match events.recv().await {
            Some(Event::Piece(_)) => {}
            Some(Event::Done(Ok(g))) => {
                return Ok(axum::Json(completion(&g, &id, &model)).into_response());
            }
            Some(Event::Done(Err(e))) => return Err(ApiError::from_engine(e)),
            Some(Event::Started | Event::Refused(_)) | None => {
                return Err(ApiError::server("the engine ended the request unanswered"));
            }
        }
    }
}

pub(crate) fn finish_reason(g: &Generation) -> &'static str {
    match g.finish_reason {
        FinishReason::Stop => "stop",
        FinishReason::Length => "length",
    }
}

pub(crate) fn usage(g: &Generation) -> Value {
    json!({
        "prompt_tokens": g.prompt_tokens,
        "completion_tokens": g.tokens.len(),
        "total_tokens": g.prompt_tokens + g.tokens.len(),
    })
}

fn completion(g: &Generation, id: &str, model: &str) -> Value {
    json!({
        "id": id,
        "object": "chat.completion",
        "created": now_s(),
        "model": model,
        "choices": [{
            "index": 0,
            "message": {"role": "assistant", "content": g.text},
            "finish_reason": finish_reason(g),
        }],
        "usage": usage(g),
        "timings": g.timings,
    })
}

//! The EgoActing session routes, under `/v1/egoacting/sessions`.
//!
//! - `POST /v1/egoacting/sessions` `{"instruction", "model"?, "options"?: {temperature,
//!   top_p, top_k, max_tokens, seed}}` → 201 `{"id", "expires_in", "history_image":
//!   {"height", "jpeg_quality"}}`.
//! - `POST /v1/egoacting/sessions/{id}/steps`: the body is one camera frame as the
//!   camera gave it (`Content-Type: image/jpeg` or `image/png`), with `X-Frame-Time`
//!   (seconds since the episode began) and `X-Executed-Actions` (percent-encoded action
//!   text executed since the previous frame; absent on the first step) → 200 `{"step",
//!   "frame", "text", "actions", "error"?, "usage", "vision": {"encoded", "cached"},
//!   "timings"}`.
//! - `POST /v1/egoacting/sessions/{id}/frames`: the same, recorded without a decision
//!   (204): how a client reopening a lost session sends the frames before the newest.
//!   With `X-Frame-Role: history` the body is instead the frame's history image, the
//!   JPEG the session would keep of it (`ego_context::history_image`, at the open
//!   answer's `history_image` height and quality): a client keeps only that of the
//!   frames older than the recent window, and such a frame is never a recent one.
//! - `GET /v1/egoacting/sessions/{id}` → its state; `DELETE` ends it (204).
//!
//! The server builds the sample exactly as a robot's [`EpisodeMemory`] would (the same
//! selection, resizing, JPEG encoding and prompt), so a step decides as the stateless
//! request built from the same frames and actions does. A step commits (its frame and
//! the executed actions join the memory) only when it is answered: a refused frame,
//! a full queue or a failed generation leaves the session as it was, and the client
//! may send the step again.

use std::sync::Arc;
use std::time::Instant;

use axum::extract::{Path, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use ego_context::{EpisodeMemory, ImageOptions, Prompt};
use ego_qwen3vl::{Generation, Message};
use serde_json::{Value, json};

use crate::api::{AppState, Sampling, read_body, sampling, usage};
use crate::error::ApiError;
use crate::sessions::{Lookup, Session, Slot};
use crate::worker::Event;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct OpenRequest {
    instruction: String,
    #[serde(default)]
    model: Option<String>,
    #[serde(default)]
    options: Sampling,
}

/// Longest instruction, bytes (a paper instruction is one sentence).
const MAX_INSTRUCTION_BYTES: usize = 4096;

fn bad(message: impl Into<String>) -> ApiError {
    ApiError::invalid(StatusCode::BAD_REQUEST, message)
}

pub(crate) async fn open(State(s): State<Arc<AppState>>, request: Request) -> Response {
    match open_session(&s, request).await {
        Ok(r) => r,
        Err(e) => e.into_response(),
    }
}

async fn open_session(s: &Arc<AppState>, request: Request) -> Result<Response, ApiError> {
    let body = read_body(request, s).await?;
    let req: OpenRequest = serde_json::from_slice(&body)
        .map_err(|e| bad(format!("the body is not a session request: {e}")))?;
    if let Some(m) = req.model.as_deref().filter(|m| *m != s.queue.model()) {
        return Err(ApiError::coded(
            StatusCode::NOT_FOUND,
            "model_not_found",
            format!(
                "the model {m:?} does not exist here; this server serves {:?}",
                s.queue.model()
            ),
        ));
    }
    if req.instruction.trim().is_empty() || req.instruction.len() > MAX_INSTRUCTION_BYTES {
        return Err(bad(format!(
            "`instruction` must be 1 to {MAX_INSTRUCTION_BYTES} bytes of text"
        )));
    }
    let options = sampling(&req.options, &s.defaults, s.config.max_tokens)?;
    // A camera frame is scaled to 480p and 240p before the model sees it, so it may be
    // as large as one image of a chat request (a 1080p or 4K camera), not
    // --max-image-pixels (what the vision tower sees).
    let images = ImageOptions {
        max_pixels: frame_limit(&s.config),
        ..ImageOptions::default()
    };
    let history_image =
        json!({"height": images.history_height, "jpeg_quality": images.jpeg_quality});
    let session = Session {
        memory: EpisodeMemory::with_options(req.instruction, images),
        options,
        steps: 0,
        last: None,
    };
    let id = s.sessions.open(session).map_err(|full| {
        ApiError::busy(
            full.retry_after_s,
            format!(
                "{} sessions are open, the most the server holds (its --max-sessions)",
                s.sessions.max
            ),
        )
    })?;
    let expires_in = s.sessions.ttl.as_secs();
    Ok((
        StatusCode::CREATED,
        axum::Json(json!({"id": id, "expires_in": expires_in, "history_image": history_image})),
    )
        .into_response())
}

fn find(s: &AppState, id: &str) -> Result<Arc<Slot>, ApiError> {
    match s.sessions.get(id) {
        Lookup::Live(slot) => Ok(slot),
        Lookup::Expired => Err(ApiError::invalid(
            StatusCode::GONE,
            format!(
                "session {id:?} expired after {} s idle (the server's --session-ttl)",
                s.sessions.ttl.as_secs()
            ),
        )),
        Lookup::Unknown => Err(ApiError::invalid(
            StatusCode::NOT_FOUND,
            format!("no session {id:?}"),
        )),
    }
}

pub(crate) async fn show(State(s): State<Arc<AppState>>, Path(id): Path<String>) -> Response {
    let slot = match find(&s, &id) {
        Ok(slot) => slot,
        Err(e) => return e.into_response(),
    };
    let Ok(session) = slot.session.try_lock() else {
        return axum::Json(json!({"id": id, "busy": true})).into_response();
    };
    let m = &session.memory;
    axum::Json(json!({
        "id": id,
        "instruction": m.instruction(),
        "steps": session.steps,
        "frames": m.len(),
        "frames_with_pixels": m.frames_with_pixels(),
        "bytes_held": m.bytes_held(),
        "expires_in": s.sessions.expires_in(&slot),
    }))
    .into_response()
}

pub(crate) async fn close(State(s): State<Arc<AppState>>, Path(id): Path<String>) -> Response {
    match find(&s, &id) {
        Ok(_) if s.sessions.close(&id) => StatusCode::NO_CONTENT.into_response(),
        Ok(_) => {
            ApiError::invalid(StatusCode::NOT_FOUND, format!("no session {id:?}")).into_response()
        }
        Err(e) => e.into_response(),
    }
}

pub(crate) async fn step(
    State(s): State<Arc<AppState>>,
    Path(id): Path<String>,
    request: Request,
) -> Response {
    respond(run_step(&s, &id, request, true).await)
}

/// `POST …/{id}/frames`: a frame recorded without a decision (a client reopening a
/// lost session sends the frames before the newest this way) → 204.
pub(crate) async fn frame(
    State(s): State<Arc<AppState>>,
    Path(id): Path<String>,
    request: Request,
) -> Response {
    respond(run_step(&s, &id, request, false).await)
}

fn respond(r: Result<Response, ApiError>) -> Response {
    match r {
        Ok(r) => r,
        Err(e) => {
            tracing::debug!(status = %e.status, message = %e.message, "step refused");
            e.into_response()
        }
    }
}

/// Most pixels of a session's camera frame: one chat image's decode limit, and at most
/// [`MAX_SESSION_FRAME_PIXELS`]. A session holds its recent frames at full size.
fn frame_limit(config: &crate::config::ServeConfig) -> u64 {
    crate::api::decode_limit(1, &config.prompt).min(MAX_SESSION_FRAME_PIXELS)
}

/// 4096 × 2304: a 4K camera's frame. A session keeps its 3 recent frames at full size
/// (28 MB each at this size), so `--max-sessions` of them stay within about 700 MB.
pub(crate) const MAX_SESSION_FRAME_PIXELS: u64 = 4096 * 2304;

/// The step's headers, read and checked.
struct StepHeaders {
    time: f64,
    executed: Option<String>,
    /// `X-Frame-Index`: the frame's index in the session, as the client counts.
    index: Option<u64>,
    /// `X-Frame-Role: history`: the body is the frame's history image.
    history_only: bool,
}

fn step_headers(headers: &HeaderMap) -> Result<StepHeaders, ApiError> {
    let kind = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(|v| {
            v.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        });
    if !matches!(kind.as_deref(), Some("image/jpeg" | "image/png")) {
        return Err(ApiError::invalid(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            format!(
                "a step's body is one frame, `Content-Type: image/jpeg` or `image/png` (got {})",
                kind.as_deref().unwrap_or("none")
            ),
        ));
    }
    let time = headers
        .get("x-frame-time")
        .ok_or_else(|| bad("`X-Frame-Time` (seconds since the episode began) is missing"))?
        .to_str()
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or_else(|| bad("`X-Frame-Time` must be a finite number of seconds, at least 0"))?;
    let executed = match headers.get("x-executed-actions") {
        None => None,
        Some(v) => {
            let raw = v
                .to_str()
                .map_err(|_| bad("`X-Executed-Actions` must be percent-encoded ASCII"))?;
            let text = percent_encoding::percent_decode_str(raw)
                .decode_utf8()
                .map_err(|_| bad("`X-Executed-Actions` is not percent-encoded UTF-8"))?;
            Some(canonical(&text)?)
        }
    };
    let index = match headers.get("x-frame-index") {
        None => None,
        Some(v) => Some(
            v.to_str()
                .ok()
                .and_then(|v| v.trim().parse::<u64>().ok())
                .ok_or_else(|| {
                    bad("`X-Frame-Index` must be the frame's index in the session, from 0")
                })?,
        ),
    };
    let history_only = match headers.get("x-frame-role").map(|v| v.to_str()) {
        None => false,
        Some(Ok(v)) if v.trim().eq_ignore_ascii_case("history") => true,
        Some(Ok(v)) if v.trim().eq_ignore_ascii_case("frame") => false,
        Some(_) => {
            return Err(bad(
                "`X-Frame-Role` must be `history` (the body is the frame's history image) or `frame`",
            ));
        }
    };
    if history_only && kind.as_deref() != Some("image/jpeg") {
        return Err(ApiError::invalid(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "a history image is a JPEG (`Content-Type: image/jpeg`)",
        ));
    }
    Ok(StepHeaders {
        time,
        executed,
        index,
        history_only,
    })
}

/// With `X-Frame-Index`: the answer again if the frame is the one just committed (a
/// retry whose first answer was lost), or a 409 if it is not the next one.
fn resent(
    id: &str,
    session: &crate::sessions::Session,
    h: &StepHeaders,
    decide: bool,
) -> Result<Option<Response>, ApiError> {
    let Some(index) = h.index else {
        return Ok(None);
    };
    let held = session.memory.len() as u64;
    if let Some(last) = &session.last
        && index.checked_add(1) == Some(held)
        && last.frame as u64 == index
        && last.time.to_bits() == h.time.to_bits()
        && last.answer.is_some() == decide
    {
        return Ok(Some(match &last.answer {
            Some(answer) => axum::Json(answer.clone()).into_response(),
            None => StatusCode::NO_CONTENT.into_response(),
        }));
    }
    if index == held {
        return Ok(None);
    }
    Err(ApiError::invalid(
        StatusCode::CONFLICT,
        format!(
            "`X-Frame-Index` {index}, but session {id:?} holds {held} frames: the next one is {held}"
        ),
    ))
}

/// Executed action text as canonical text ("" for none).
fn canonical(text: &str) -> Result<String, ApiError> {
    if text.trim().is_empty() {
        return Ok(String::new());
    }
    ego_action::parse(text)
        .map(|a| ego_action::print(&a))
        .map_err(|e| bad(format!("`X-Executed-Actions` is not action text: {e}")))
}

/// The memory after this step's frame, its sample as engine messages.
struct Prepared {
    memory: EpisodeMemory,
    /// `None` for a frame only recorded.
    messages: Option<Vec<Message>>,
}

fn prepare(
    id: &str,
    memory: &EpisodeMemory,
    frame: &[u8],
    h: &StepHeaders,
    max_pixels: u64,
    decide: bool,
) -> Result<Prepared, ApiError> {
    if h.history_only && decide {
        return Err(bad(
            "a step's frame is the newest, shown at the recent resolution: `X-Frame-Role: \
             history` is for `POST …/frames`",
        ));
    }
    let pixels = ego_context::decode_image(frame, max_pixels, "the step's frame").map_err(|e| {
        bad(format!(
            "{e} (a frame may have {max_pixels} pixels: --max-images × --max-image-pixels, \
             at most a 4K camera's 4096 x 2304)"
        ))
    })?;
    let mut next = memory.clone();
    match (&h.executed, next.is_empty()) {
        (Some(_), true) => {
            return Err(bad(
                "`X-Executed-Actions` on the first step: no frame came before it",
            ));
        }
        (Some(text), false) => next
            .record_action_text(text.clone())
            .map_err(|e| bad(e.to_string()))?,
        (None, _) => {}
    }
    if h.history_only {
        // Decoded above: a JPEG that does not decode is refused like any frame.
        let jpeg = ego_context::EncodedImage::from_jpeg(frame.to_vec())
            .map_err(|e| bad(format!("the history image: {e}")))?;
        next.push_history_frame(h.time, jpeg)
    } else {
        next.push_frame(h.time, pixels)
    }
    .map_err(|e| bad(e.to_string()))?;
    // Frames no later sample shows are freed on every step, recorded or decided (a
    // session of frames only held 3600 full frames, 4.9 MB each at 1280x1280), here
    // on the blocking pool: this can encode one history JPEG.
    if let Err(e) = next.compact() {
        tracing::warn!("cannot compact the frames of session {id}: {e}");
    }
    if !decide {
        return Ok(Prepared {
            memory: next,
            messages: None,
        });
    }
    let sample = next.sample().map_err(|e| bad(e.to_string()))?;
    let messages =
        ego_qwen3vl::sample_messages(&sample, &Prompt::default(), &ImageOptions::default())
            .map(Some)
            .map_err(ApiError::from_engine)?;
    Ok(Prepared {
        memory: next,
        messages,
    })
}

async fn run_step(
    s: &Arc<AppState>,
    id: &str,
    request: Request,
    decide: bool,
) -> Result<Response, ApiError> {
    let slot = find(s, id)?;
    let Ok(mut session) = slot.session.try_lock() else {
        return Err(ApiError::invalid(
            StatusCode::CONFLICT,
            format!("a step of session {id:?} is running; steps of one session go one at a time"),
        ));
    };
    slot.touch();
    let t0 = Instant::now();
    let headers = step_headers(request.headers())?;
    if let Some(again) = resent(id, &session, &headers, decide)? {
        return Ok(again);
    }
    let time = headers.time;
    let max_frames = s.config.max_session_frames;
    if session.memory.len() >= max_frames {
        return Err(ApiError::coded(
            StatusCode::PAYLOAD_TOO_LARGE,
            "limit_exceeded",
            format!(
                "session {id:?} holds {max_frames} frames, the most one session may (the server's --max-session-frames)"
            ),
        ));
    }
    let crate::api::RequestBody {
        bytes: frame,
        budget: _held,
    } = read_body(request, s).await?;
    let memory = session.memory.clone();
    let max_pixels = frame_limit(&s.config);
    let sid = id.to_string();
    // As chat requests: one decode per core at a time bounds the pixels being decoded.
    let decoding = s
        .decoding
        .acquire()
        .await
        .map_err(|e| ApiError::server(format!("the image decoders are closed: {e}")))?;
    let prepared = tokio::task::spawn_blocking(move || {
        prepare(&sid, &memory, &frame, &headers, max_pixels, decide)
    })
    .await
    .map_err(|e| ApiError::server(format!("preparing the step failed: {e}")))??;
    drop(decoding);
    let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;
    let Some(messages) = prepared.messages else {
        session.memory = prepared.memory;
        session.last = Some(crate::sessions::Committed {
            frame: session.memory.len() - 1,
            time,
            answer: None,
        });
        slot.touch();
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let options = ego_qwen3vl::GenerateOptions {
        seed: ego_rng::derive_seed(session.options.seed, "step", session.steps),
        ..session.options.clone()
    };
    let g = generate(s, messages, options).await?;
    let frame_index = prepared.memory.len() - 1;
    session.memory = prepared.memory;
    session.steps += 1;
    let answer = answer(&g, session.steps, frame_index, prepare_ms);
    session.last = Some(crate::sessions::Committed {
        frame: frame_index,
        time,
        answer: Some(answer.clone()),
    });
    slot.touch();
    Ok(axum::Json(answer).into_response())
}

async fn generate(
    s: &AppState,
    messages: Vec<Message>,
    options: ego_qwen3vl::GenerateOptions,
) -> Result<Generation, ApiError> {
    let mut events = s.queue.submit(messages, options).map_err(ApiError::from)?;
    loop {
        match events.recv().await {
            Some(Event::Started | Event::Piece(_)) => {}
            Some(Event::Done(Ok(g))) => return Ok(g),
            Some(Event::Refused(e) | Event::Done(Err(e))) => return Err(ApiError::from_engine(e)),
            None => return Err(ApiError::server("the engine ended the step unanswered")),
        }
    }
}

fn answer(g: &Generation, step: u64, frame: usize, prepare_ms: f64) -> Value {
    let images = g.image_tokens.len();
    let cached = g.timings.images_cached;
    let mut v = json!({
        "step": step,
        "frame": frame,
        "text": g.text,
        "usage": usage(g),
        "vision": {"encoded": images - cached.min(images), "cached": cached},
        "timings": g.timings,
        "server_prepare_ms": prepare_ms,
    });
    match ego_action::parse(&g.text) {
        Ok(actions) => v["actions"] = json!(actions),
        Err(e) => {
            v["actions"] = json!([]);
            v["error"] = json!(e.to_string());
        }
    }
    v
}

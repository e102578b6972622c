//! The session backend: EgoActing sessions on `egoactor serve`
//! (`/v1/egoacting/sessions`), so each step sends one camera frame instead of a
//! 13-image sample.
//!
//! The session opens at the episode's first frame and closes when the next episode
//! begins or the policy is dropped. Each step posts the newest frame as the camera gave
//! it (a JPEG untouched; a simulator's pixels as PNG, lossless, so the server sees the
//! pixels a stateless client would) with its time and the actions executed since the
//! previous frame. Timeouts and retries are the HTTP policy's ([`HttpConfig`]). A
//! session the server no longer knows (404 after a restart, 410 after it expired) is
//! reopened with the frames the selection rule can still show, and the step is sent
//! once more. Of a frame older than the recent window the client keeps only its history
//! image, the JPEG the server keeps of it (about 10 kB at 240p, where a 1080p camera
//! frame is some 300 kB), and reopening sends that (`X-Frame-Role: history`), so the
//! reopened session holds the same bytes the lost one did.

use std::sync::Arc;
use std::time::{Duration, Instant};

use percent_encoding::{NON_ALPHANUMERIC, utf8_percent_encode};
use serde_json::{Value, json};

use crate::decision::{CameraImage, Decision, FrameStep, Policy};
use crate::error::{Error, Result};
use crate::http::HttpConfig;
use crate::transport::{Method, Request, Transport, base_url, snippet};

/// A frame kept for reopening a lost session.
#[derive(Debug, Clone)]
struct Kept {
    body: Arc<[u8]>,
    content_type: &'static str,
    t: f64,
    executed: Option<String>,
    /// `body` is the frame's history image, not the frame.
    history_only: bool,
}

/// How the server makes a frame's history image (its open answer's `history_image`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct HistoryImage {
    height: u32,
    jpeg_quality: u8,
}

impl HistoryImage {
    /// From the open answer; `None` for a server that does not say (keeps whole frames).
    fn from_answer(v: &Value) -> Option<HistoryImage> {
        let h = v.get("history_image")?;
        let height = u32::try_from(h.get("height")?.as_u64()?).ok()?;
        let jpeg_quality = u8::try_from(h.get("jpeg_quality")?.as_u64()?).ok()?;
        ((1..=4096).contains(&height) && (1..=100).contains(&jpeg_quality)).then_some(
            HistoryImage {
                height,
                jpeg_quality,
            },
        )
    }
}

/// A [`Policy`] that keeps its episode on the server: see the module documentation.
#[derive(Debug)]
pub struct SessionPolicy {
    config: HttpConfig,
    sessions_url: String,
    transport: Transport,
    session: Option<String>,
    episode_seed: Option<u64>,
    /// Every frame of the episode the selection rule may still show (`None`: one it
    /// never can again).
    kept: Vec<Option<Kept>>,
    /// The history image of the session the kept frames were made for.
    history_image: Option<HistoryImage>,
    /// Frames the open session holds: the next frame's `X-Frame-Index`.
    posted: u64,
    bytes_sent: u64,
}

impl SessionPolicy {
    /// A session client of the server at `config.base_url` (such as
    /// `http://127.0.0.1:8000/v1`).
    pub fn new(config: HttpConfig) -> Result<SessionPolicy> {
        let base = base_url(&config.base_url)?;
        let base = base.strip_suffix("/chat/completions").unwrap_or(&base);
        let transport = Transport::new(&config);
        Ok(SessionPolicy {
            sessions_url: format!("{base}/egoacting/sessions"),
            config,
            transport,
            session: None,
            episode_seed: None,
            kept: Vec::new(),
            history_image: None,
            posted: 0,
            bytes_sent: 0,
        })
    }

    /// Request bytes sent so far (bodies and the step headers), for measurements.
    pub fn bytes_sent(&self) -> u64 {
        self.bytes_sent
    }

    /// The open session's id.
    pub fn session_id(&self) -> Option<&str> {
        self.session.as_deref()
    }

    /// Frames kept for reopening a lost session: (whole frames, history images, bytes).
    pub fn kept_frames(&self) -> (usize, usize, usize) {
        let kept = self.kept.iter().flatten();
        let history = kept.clone().filter(|k| k.history_only).count();
        let bytes = kept.clone().map(|k| k.body.len()).sum();
        (kept.count() - history, history, bytes)
    }

    fn open(&mut self, instruction: &str, deadline: Instant) -> Result<String> {
        let mut options = json!({
            "temperature": self.config.temperature,
            "max_tokens": self.config.max_tokens,
        });
        if let Some(seed) = self.episode_seed {
            options["seed"] = json!(seed);
        }
        let body = json!({
            "instruction": instruction,
            "model": self.config.model,
            "options": options,
        })
        .to_string();
        let req = Request {
            method: Method::Post,
            url: &self.sessions_url,
            content_type: "application/json",
            headers: &[],
            body: body.as_bytes(),
        };
        self.bytes_sent += body.len() as u64;
        let (_, text, _) = self.transport.send(&req, deadline)?;
        let v: Value = serde_json::from_str(&text).map_err(|e| self.bad(&text, &e.to_string()))?;
        let id = v
            .get("id")
            .and_then(Value::as_str)
            // It goes into the step URLs as it is: one path segment of plain characters.
            .filter(|id| {
                !id.is_empty()
                    && id.len() <= 128
                    && id
                        .bytes()
                        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_'))
            })
            .ok_or_else(|| {
                self.bad(
                    &text,
                    "no session `id` of 1 to 128 letters, digits, `-` or `_`",
                )
            })?
            .to_string();
        let history_image = HistoryImage::from_answer(&v);
        if self.kept.iter().flatten().any(|k| k.history_only) && history_image != self.history_image
        {
            // Not left open: every later step would open another one.
            self.delete(&id);
            return Err(self.bad(
                &text,
                &format!(
                    "the kept frames are history images of {:?}; this server's are {history_image:?}",
                    self.history_image
                ),
            ));
        }
        self.history_image = history_image;
        self.session = Some(id.clone());
        self.posted = 0;
        Ok(id)
    }

    fn bad(&self, body: &str, what: &str) -> Error {
        Error::BadResponse {
            url: self.sessions_url.clone(),
            message: format!("{what}; body starts {:?}", snippet(body)),
        }
    }

    /// Posts one frame to `…/{id}/{route}` (`steps` decides, `frames` only records).
    fn post_frame(
        &mut self,
        id: &str,
        route: &str,
        frame: &Kept,
        deadline: Instant,
    ) -> Result<(String, u32)> {
        let url = format!("{}/{id}/{route}", self.sessions_url);
        // The frame's place in the session: a retry after a lost answer gets that answer
        // again instead of adding the frame twice, and a server that holds other frames
        // says so (409) instead of deciding on another context.
        let mut headers = vec![
            ("X-Frame-Time", format!("{}", frame.t)),
            ("X-Frame-Index", self.posted.to_string()),
        ];
        if let Some(e) = &frame.executed {
            headers.push((
                "X-Executed-Actions",
                utf8_percent_encode(e, NON_ALPHANUMERIC).to_string(),
            ));
        }
        if frame.history_only {
            headers.push(("X-Frame-Role", "history".into()));
        }
        self.bytes_sent += frame.body.len() as u64
            + headers
                .iter()
                .map(|(k, v)| k.len() + v.len() + 4)
                .sum::<usize>() as u64;
        let req = Request {
            method: Method::Post,
            url: &url,
            content_type: frame.content_type,
            headers: &headers,
            body: &frame.body,
        };
        let (_, text, attempts) = self.transport.send(&req, deadline)?;
        if route == "steps" {
            let answered = serde_json::from_str::<Value>(&text)
                .ok()
                .and_then(|v| v.get("frame").and_then(Value::as_u64));
            if answered != Some(self.posted) {
                return Err(self.bad(
                    &text,
                    &format!(
                        "the answer is for frame {answered:?} of the session, not {}",
                        self.posted
                    ),
                ));
            }
        }
        self.posted += 1;
        Ok((text, attempts))
    }

    /// Reopens a lost session and sends it the frames before the newest one.
    fn reopen(&mut self, instruction: &str, deadline: Instant) -> Result<String> {
        tracing::warn!("the server lost session; reopening it with the kept frames");
        let id = self.open(instruction, deadline)?;
        let before: Vec<Kept> = self.kept[..self.kept.len().saturating_sub(1)]
            .iter()
            .flatten()
            .cloned()
            .collect();
        for frame in &before {
            if let Err(e) = self.post_frame(&id, "frames", frame, deadline) {
                // A session holding some of the frames would decide on another context at
                // the next step: it is dropped, and the next step reopens from the start.
                self.session = None;
                self.delete(&id);
                return Err(e);
            }
        }
        Ok(id)
    }

    /// Ends session `id` on the server, best effort: one not ended expires by itself.
    fn delete(&mut self, id: &str) {
        let url = format!("{}/{id}", self.sessions_url);
        let req = Request {
            method: Method::Delete,
            url: &url,
            content_type: "",
            headers: &[],
            body: &[],
        };
        if let Err(e) = self
            .transport
            .send(&req, Instant::now() + Duration::from_secs(2))
        {
            tracing::debug!("cannot close session {id}: {e}");
        }
    }

    /// The frame that has just left the recent window (no later sample shows it at the
    /// recent resolution), if it is still whole, and the server's history image.
    fn leaving_window(&self) -> Option<(usize, Arc<[u8]>, HistoryImage)> {
        let h = self.history_image?;
        let i = self.kept.len().checked_sub(ego_context::RECENT_LEN + 1)?;
        let frame = self.kept[i].as_ref().filter(|k| !k.history_only)?;
        Some((i, Arc::clone(&frame.body), h))
    }

    /// Keeps only the history image of frame `i`, as the server does, if it was `made`
    /// as the session's server makes one now (a reopen may have reached another). A
    /// frame that cannot be made one stays whole: reopening then sends it as it came.
    fn keep_history(
        &mut self,
        i: usize,
        made_for: HistoryImage,
        made: ego_context::Result<ego_context::EncodedImage>,
    ) {
        if self.history_image != Some(made_for) {
            return;
        }
        let Some(frame) = self.kept.get_mut(i).and_then(Option::as_mut) else {
            return;
        };
        match made {
            Ok(jpeg) => {
                frame.body = jpeg.jpeg().into();
                frame.content_type = "image/jpeg";
                frame.history_only = true;
            }
            Err(e) => tracing::warn!("frame {i} is kept whole: {e}"),
        }
    }

    /// Sends the step (reopening a lost session) and answers its text and attempts.
    fn send_step(
        &mut self,
        step: &FrameStep,
        frame: &Kept,
        deadline: Instant,
    ) -> Result<(String, u32)> {
        let id = match self.session.clone() {
            Some(id) => id,
            None if self.kept.len() == 1 => self.open(&step.instruction, deadline)?,
            None => self.reopen(&step.instruction, deadline)?,
        };
        match self.post_frame(&id, "steps", frame, deadline) {
            Err(Error::Status {
                status: 404 | 410, ..
            }) => {
                self.session = None;
                let id = self.reopen(&step.instruction, deadline)?;
                self.post_frame(&id, "steps", frame, deadline)
            }
            other => other,
        }
    }

    /// Forgets the frames no later sample can show (between frame 0 and the history
    /// pool's second pick, which only moves forward).
    fn forget_unpickable(&mut self) {
        let n = self.kept.len();
        let pool = n.saturating_sub(ego_context::RECENT_LEN);
        if pool > ego_context::HISTORY_LEN {
            let second = ego_context::select_frames(n).history[1];
            for k in &mut self.kept[1..second] {
                *k = None;
            }
        }
    }

    /// The decision in a step's answer.
    fn decision(
        &self,
        text: &str,
        build: Duration,
        model_time: Duration,
        attempts: u32,
    ) -> Result<Decision> {
        let v: Value = serde_json::from_str(text).map_err(|e| self.bad(text, &e.to_string()))?;
        let raw = v
            .get("text")
            .and_then(Value::as_str)
            .ok_or_else(|| self.bad(text, "no `text`"))?
            .to_string();
        // As the HTTP policy: an answer without text is an error, not an empty decision.
        if raw.trim().is_empty() {
            return Err(Error::NoText {
                url: self.sessions_url.clone(),
                detail: format!("`text` is empty (usage {})", v["usage"]),
            });
        }
        Ok(Decision::from_text(
            self.config.model.clone(),
            raw,
            build,
            model_time,
            attempts,
        ))
    }

    fn close(&mut self) {
        if let Some(id) = self.session.take() {
            self.delete(&id);
        }
        self.kept.clear();
        self.history_image = None;
    }
}

impl Drop for SessionPolicy {
    fn drop(&mut self) {
        self.close();
    }
}

/// The frame as it goes up: a JPEG as it came, pixels as a fast PNG.
fn frame_body(image: &CameraImage) -> Result<(Arc<[u8]>, &'static str)> {
    match image {
        CameraImage::Jpeg(bytes) => Ok((Arc::clone(bytes), "image/jpeg")),
        CameraImage::Pixels(px) => {
            let mut out = Vec::new();
            let encoder = image::codecs::png::PngEncoder::new_with_quality(
                &mut out,
                image::codecs::png::CompressionType::Fast,
                image::codecs::png::FilterType::Sub,
            );
            image::ImageEncoder::write_image(
                encoder,
                px.as_raw(),
                px.width(),
                px.height(),
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| Error::Config(format!("cannot encode the frame as PNG: {e}")))?;
            Ok((out.into(), "image/png"))
        }
    }
}

impl Policy for SessionPolicy {
    fn model(&self) -> &str {
        &self.config.model
    }

    /// The next frame opens a new session whose steps derive their seeds from `seed`.
    fn begin_episode(&mut self, seed: u64) {
        self.close();
        self.episode_seed = Some(seed);
    }

    fn wants_frames(&self) -> bool {
        true
    }

    /// One decision from a whole sample (`egoactor act --session`): a fresh session gets
    /// the sample's frames in order (history, then recent with their actions), each as
    /// the JPEG of its slot, and decides at the last. The server re-encodes them once.
    fn decide(&mut self, sample: &ego_context::Sample) -> Result<Decision> {
        let start = Instant::now();
        let deadline = start + self.config.timeout;
        let images = sample.prepare_images(&self.config.images)?;
        self.close();
        let jpeg = |e: &ego_context::EncodedImage| -> Arc<[u8]> { e.jpeg().into() };
        let mut frames: Vec<Kept> = (sample.history.iter().zip(&images.history))
            .map(|(h, img)| Kept {
                body: jpeg(img),
                content_type: "image/jpeg",
                t: h.t,
                executed: None,
                history_only: false,
            })
            .collect();
        for (i, (r, img)) in sample.recent.iter().zip(&images.recent).enumerate() {
            let executed = match i {
                0 => None,
                _ => Some(sample.recent[i - 1].actions.clone().unwrap_or_default()),
            };
            frames.push(Kept {
                body: jpeg(img),
                content_type: "image/jpeg",
                t: r.t,
                executed,
                history_only: false,
            });
        }
        let last = frames
            .pop()
            .ok_or_else(|| Error::Config("the sample has no recent frame".into()))?;
        let build = start.elapsed();
        let sent = Instant::now();
        let id = self.open(&sample.instruction, deadline)?;
        for frame in &frames {
            self.post_frame(&id, "frames", frame, deadline)?;
        }
        let (text, attempts) = self.post_frame(&id, "steps", &last, deadline)?;
        let decision = self.decision(&text, build, sent.elapsed(), attempts);
        self.close();
        decision
    }

    fn decide_frame(&mut self, step: &FrameStep) -> Result<Decision> {
        let start = Instant::now();
        let deadline = start + self.config.timeout;
        if step.index == 0 {
            self.close();
        }
        let (body, content_type) = frame_body(&step.image)?;
        let frame = Kept {
            body,
            content_type,
            t: step.t,
            executed: step.executed.clone(),
            history_only: false,
        };
        self.kept.push(Some(frame.clone()));
        self.forget_unpickable();
        let leaving = self.leaving_window();
        let build = start.elapsed();
        let sent = Instant::now();
        // The history image (about 10 ms for a 1080p JPEG) is made while the server
        // thinks; until then a reopen sends the frame whole, which gives the same.
        let (sent_step, made) = std::thread::scope(|scope| {
            let job = leaving.map(|(i, body, h)| {
                let options = ego_context::ImageOptions {
                    history_height: h.height,
                    jpeg_quality: h.jpeg_quality,
                    ..ego_context::ImageOptions::default()
                };
                let job = scope.spawn(move || ego_context::history_image(&body, &options));
                (i, h, job)
            });
            let sent_step = self.send_step(step, &frame, deadline);
            (sent_step, job.map(|(i, h, job)| (i, h, job.join())))
        });
        match made {
            Some((i, h, Ok(made))) => self.keep_history(i, h, made),
            Some((i, _, Err(_))) => tracing::warn!("making frame {i}'s history image panicked"),
            None => {}
        }
        let (text, attempts) = sent_step?;
        self.decision(&text, build, sent.elapsed(), attempts)
    }
}

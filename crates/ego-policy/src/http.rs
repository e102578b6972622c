//! The HTTP backend for OpenAI-compatible chat-completions servers.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use ego_context::{ChatOptions, ImageOptions, Prompt, Sample};
use serde_json::Value;

use crate::decision::{Decision, Policy};
use crate::error::{Error, Result};

/// Settings of an [`HttpPolicy`]. Every field has a default that works with a
/// local vLLM/SGLang/llama.cpp server except `base_url` and `model`.
#[derive(Debug, Clone)]
pub struct HttpConfig {
    /// Server base URL, such as `http://127.0.0.1:8000/v1`; `/chat/completions`
    /// is appended unless the URL already ends with it.
    pub base_url: String,
    /// The `model` field of the request.
    pub model: String,
    /// Environment variable holding the API key, sent as `Authorization:
    /// Bearer …` when set (default `OPENAI_API_KEY`; `None` sends no key).
    pub api_key_env: Option<String>,
    /// Sampling temperature (default 0.2, as the paper).
    pub temperature: f64,
    /// Token budget of the answer (default 128).
    pub max_tokens: u32,
    /// Longest wait for a TCP connection, per attempt (default 5 s).
    pub connect_timeout: Duration,
    /// Budget of one whole decision, all attempts and backoff included
    /// (default 30 s): a hanging server cannot hold the robot longer.
    pub timeout: Duration,
    /// Extra attempts after a connection error or a 5xx answer (default 2);
    /// 4xx answers are never retried.
    pub retries: u32,
    /// Wait before the first retry, doubled before each next one (default 250 ms).
    pub backoff: Duration,
    /// Image sizes, JPEG quality and pixel limit.
    pub images: ImageOptions,
}

impl HttpConfig {
    /// Defaults for `model` served at `base_url`.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> Self {
        Self {
            base_url: base_url.into(),
            model: model.into(),
            api_key_env: Some("OPENAI_API_KEY".into()),
            temperature: 0.2,
            max_tokens: 128,
            connect_timeout: Duration::from_secs(5),
            timeout: Duration::from_secs(30),
            retries: 2,
            backoff: Duration::from_millis(250),
            images: ImageOptions::default(),
        }
    }
}

/// A [`Policy`] that asks an OpenAI-compatible server (vLLM, SGLang,
/// llama.cpp server, mistral.rs, hosted APIs) through `POST /chat/completions`.
#[derive(Debug)]
pub struct HttpPolicy {
    config: HttpConfig,
    url: String,
    api_key: Option<String>,
    prompt: Prompt,
    agent: ureq::Agent,
    /// The episode's seed (once an episode began) and the next step.
    episode_seed: Option<u64>,
    step: u64,
}

/// Answer bodies longer than this are cut off (a completion is a few KB).
const MAX_BODY: u64 = 16 << 20;
/// How much of an error body goes into an error message.
const BODY_SNIPPET: usize = 300;

impl HttpPolicy {
    /// A backend with the bundled EgoActing prompt; reads the API key from
    /// `config.api_key_env` now.
    pub fn new(config: HttpConfig) -> Result<Self> {
        Self::with_prompt(config, Prompt::default())
    }

    /// A backend with a replacement prompt template.
    pub fn with_prompt(config: HttpConfig, prompt: Prompt) -> Result<Self> {
        let url = chat_url(&config.base_url)?;
        let api_key = (config.api_key_env.as_deref())
            .and_then(|k| std::env::var(k).ok())
            .filter(|k| !k.is_empty());
        let agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_connect(Some(config.connect_timeout))
            .max_redirects(0)
            .build()
            .new_agent();
        Ok(Self {
            config,
            url,
            api_key,
            prompt,
            agent,
            episode_seed: None,
            step: 0,
        })
    }

    /// Replaces the API key (or removes it with `None`).
    #[must_use]
    pub fn with_api_key(mut self, key: Option<String>) -> Self {
        self.api_key = key;
        self
    }

    /// The URL requests go to.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The configuration.
    pub fn config(&self) -> &HttpConfig {
        &self.config
    }

    /// Sends one body, retrying connection errors and 5xx answers with
    /// exponential backoff inside the decision's time budget. Returns the
    /// answer's body text and the attempts made.
    fn send(&self, body: &[u8], deadline: Instant) -> Result<(String, u32)> {
        let mut backoff = self.config.backoff;
        let mut attempts = 0;
        loop {
            let Some(remaining) = deadline
                .checked_duration_since(Instant::now())
                .filter(|d| !d.is_zero())
            else {
                return Err(self.timeout(attempts));
            };
            attempts += 1;
            let retry_left = attempts <= self.config.retries;
            let mut req = (self
                .agent
                .post(&self.url)
                .config()
                .timeout_global(Some(remaining))
                .build())
            .header("Content-Type", "application/json")
            .header("Accept", "application/json");
            if let Some(key) = &self.api_key {
                req = req.header("Authorization", &format!("Bearer {key}"));
            }
            let mut asked_wait = None;
            let failure = match req.send(body) {
                Ok(mut resp) => {
                    let status = resp.status().as_u16();
                    asked_wait = retry_after(&resp);
                    match resp.body_mut().with_config().limit(MAX_BODY).read_to_vec() {
                        // A well-formed answer is never retried: say what came back.
                        Ok(bytes) if (200..300).contains(&status) => {
                            return match String::from_utf8(bytes) {
                                Ok(text) => Ok((text, attempts)),
                                Err(e) => Err(Error::BadResponse {
                                    url: self.url.clone(),
                                    message: format!(
                                        "HTTP {status} answer is not UTF-8 (invalid byte at offset {})",
                                        e.utf8_error().valid_up_to()
                                    ),
                                }),
                            };
                        }
                        Err(ureq::Error::BodyExceedsLimit(limit)) => {
                            return Err(Error::BadResponse {
                                url: self.url.clone(),
                                message: format!(
                                    "HTTP {status} answer is longer than the limit of {limit} bytes"
                                ),
                            });
                        }
                        Ok(bytes) => {
                            let text = String::from_utf8_lossy(&bytes);
                            let err = Error::Status {
                                url: self.url.clone(),
                                status,
                                body: snippet(&text),
                                attempts,
                            };
                            // 429 and 5xx are the server's state, worth another try.
                            if (status < 500 && status != 429) || !retry_left {
                                return Err(err);
                            }
                            err
                        }
                        Err(e) => self.transport(e, attempts)?,
                    }
                }
                Err(e) => self.transport(e, attempts)?,
            };
            if !retry_left {
                return Err(failure);
            }
            // A server that says when to come back (`Retry-After`) is waited for that
            // long, and not at all when that is past the decision's budget.
            let wait = asked_wait.map_or(backoff, |w| w.max(backoff));
            let left = deadline.saturating_duration_since(Instant::now());
            if wait >= left {
                return Err(failure);
            }
            std::thread::sleep(wait);
            backoff = backoff.saturating_mul(2);
        }
    }

    /// Classifies a transport error: a timeout of the whole budget ends the
    /// decision (`Err`), anything else is a connection error worth retrying (`Ok`).
    fn transport(&self, e: ureq::Error, attempts: u32) -> Result<Error> {
        match e {
            ureq::Error::Timeout(ureq::Timeout::Connect) => Ok(Error::Connect {
                url: self.url.clone(),
                attempts,
                message: "connection timed out".into(),
            }),
            ureq::Error::Timeout(_) => Err(self.timeout(attempts)),
            ureq::Error::BadUri(m) => Err(Error::Config(format!("bad URL {}: {m}", self.url))),
            ureq::Error::TlsRequired | ureq::Error::Tls(_) => Err(Error::Config(format!(
                "{} needs TLS: build ego-policy with the `tls` feature",
                self.url
            ))),
            other => Ok(Error::Connect {
                url: self.url.clone(),
                attempts,
                message: other.to_string(),
            }),
        }
    }

    fn timeout(&self, attempts: u32) -> Error {
        Error::Timeout {
            url: self.url.clone(),
            after: self.config.timeout,
            attempts,
        }
    }
}

impl Policy for HttpPolicy {
    fn model(&self) -> &str {
        &self.config.model
    }

    /// Each decision of the episode then sends its own `seed`, derived from this one.
    fn begin_episode(&mut self, seed: u64) {
        self.episode_seed = Some(seed);
        self.step = 0;
    }

    fn decide(&mut self, sample: &Sample) -> Result<Decision> {
        let start = Instant::now();
        let seed = (self.episode_seed).map(|s| ego_rng::derive_seed(s, "step", self.step));
        self.step += 1;
        let chat = ChatOptions {
            model: self.config.model.clone(),
            temperature: self.config.temperature,
            max_tokens: self.config.max_tokens,
            seed,
        };
        let body = self
            .prompt
            .render_openai(sample, &self.config.images, &chat)?
            .to_json()?;
        let build = start.elapsed();
        let sent = Instant::now();
        let (text, attempts) = self.send(&body, sent + self.config.timeout)?;
        let model_time = sent.elapsed();
        let (model, raw) = completion_text(&text, &self.url, &self.config.model)?;
        Ok(Decision::from_text(model, raw, build, model_time, attempts))
    }
}

/// `…/v1` → `…/v1/chat/completions`; a URL already ending in `/chat/completions` stays.
fn chat_url(base: &str) -> Result<String> {
    let base = base.trim().trim_end_matches('/');
    if !(base.starts_with("http://") || base.starts_with("https://")) {
        return Err(Error::Config(format!(
            "endpoint must start with http:// or https://: {base:?}"
        )));
    }
    if base.starts_with("https://") && !cfg!(feature = "tls") {
        return Err(Error::Config(format!(
            "{base} needs TLS: build ego-policy with the `tls` feature"
        )));
    }
    Ok(if base.ends_with("/chat/completions") {
        base.to_owned()
    } else {
        format!("{base}/chat/completions")
    })
}

fn snippet(text: &str) -> String {
    let t = text.trim();
    match t.char_indices().nth(BODY_SNIPPET) {
        Some((i, _)) => format!("{}…", &t[..i]),
        None => t.to_owned(),
    }
}

/// The reported model and the text of the first choice of a chat completion.
/// Content may be a string or a list of `{"type":"text","text":…}` parts.
fn completion_text(body: &str, url: &str, fallback_model: &str) -> Result<(String, String)> {
    let bad = |message: String| Error::BadResponse {
        url: url.into(),
        message,
    };
    let v: Value = serde_json::from_str(body)
        .map_err(|e| bad(format!("{e}; body starts {:?}", snippet(body))))?;
    let model = v
        .get("model")
        .and_then(Value::as_str)
        .filter(|m| !m.is_empty())
        .unwrap_or(fallback_model)
        .to_owned();
    let choice = (v
        .get("choices")
        .and_then(Value::as_array)
        .and_then(|c| c.first()))
    .ok_or_else(|| bad(format!("no `choices[0]`; body starts {:?}", snippet(body))))?;
    let message = choice.get("message");
    let text = match message.and_then(|m| m.get("content")) {
        Some(Value::String(s)) => s.clone(),
        Some(Value::Array(parts)) => parts
            .iter()
            .filter_map(|p| p.get("text").and_then(Value::as_str))
            .collect(),
        _ => String::new(),
    };
    if text.trim().is_empty() {
        let finish = choice
            .get("finish_reason")
            .and_then(Value::as_str)
            .unwrap_or("none");
        let mut detail =
            format!("`choices[0].message.content` is empty or missing (finish_reason: {finish})");
        if let Some(r) = message
            .and_then(|m| m.get("refusal"))
            .and_then(Value::as_str)
        {
            let _ = write!(detail, "; refusal: {r:?}");
        }
        if message
            .and_then(|m| m.get("reasoning_content"))
            .is_some_and(|r| !r.is_null())
        {
            detail.push_str(
                "; the answer has only `reasoning_content` (raise max_tokens or disable thinking)",
            );
        }
        return Err(Error::NoText {
            url: url.into(),
            detail,
        });
    }
    Ok((model, text))
}

/// A `Retry-After` of whole seconds (the HTTP-date form is not read), at most an hour.
fn retry_after(resp: &ureq::http::Response<ureq::Body>) -> Option<Duration> {
    let v = resp.headers().get("retry-after")?.to_str().ok()?;
    let s: u64 = v.trim().parse().ok()?;
    Some(Duration::from_secs(s.min(3600)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chat_url_forms() {
        assert_eq!(
            chat_url("http://h:8000/v1").unwrap(),
            "http://h:8000/v1/chat/completions"
        );
        assert_eq!(
            chat_url("http://h:8000/v1/").unwrap(),
            "http://h:8000/v1/chat/completions"
        );
        assert_eq!(
            chat_url("http://h/v1/chat/completions").unwrap(),
            "http://h/v1/chat/completions"
        );
        assert!(matches!(chat_url("h:8000"), Err(Error::Config(_))));
        if !cfg!(feature = "tls") {
            assert!(
                chat_url("https://api.example.com/v1")
                    .unwrap_err()
                    .to_string()
                    .contains("tls")
            );
        }
    }

    #[test]
    fn completion_text_forms() {
        let ok = r#"{"model":"srv","choices":[{"message":{"role":"assistant","content":"Turn left 10.0 degrees"},"finish_reason":"stop"}]}"#;
        assert_eq!(
            completion_text(ok, "u", "m").unwrap(),
            ("srv".into(), "Turn left 10.0 degrees".into())
        );
        let parts = r#"{"choices":[{"message":{"content":[{"type":"text","text":"Stop "},{"type":"text","text":"and no action"}]}}]}"#;
        assert_eq!(
            completion_text(parts, "u", "m").unwrap(),
            ("m".into(), "Stop and no action".into())
        );
        let null = r#"{"choices":[{"message":{"content":null,"reasoning_content":"thinking..."},"finish_reason":"length"}]}"#;
        let e = completion_text(null, "u", "m").unwrap_err().to_string();
        assert!(
            e.contains("without text") && e.contains("length") && e.contains("reasoning_content"),
            "{e}"
        );
        assert!(matches!(
            completion_text(r#"{"choices":[]}"#, "u", "m"),
            Err(Error::BadResponse { .. })
        ));
        assert!(matches!(
            completion_text("<html>", "u", "m"),
            Err(Error::BadResponse { .. })
        ));
        assert!(matches!(
            completion_text(r#"{"choices":[{"message":{"content":"  "}}]}"#, "u", "m"),
            Err(Error::NoText { .. })
        ));
    }

    #[test]
    fn snippet_cuts_on_char_boundaries() {
        let long = "é".repeat(1000);
        assert_eq!(snippet(&long).chars().count(), BODY_SNIPPET + 1);
    }
}

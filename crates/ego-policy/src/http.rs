//! The HTTP backend for OpenAI-compatible chat-completions servers.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use ego_context::{ChatOptions, ImageOptions, Prompt, Sample};
use serde_json::Value;

use crate::decision::{Decision, Policy};
use crate::error::{Error, Result};
use crate::transport::{Method, Request, Transport, base_url, snippet};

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
    prompt: Prompt,
    transport: Transport,
    /// The episode's seed (once an episode began) and the next step.
    episode_seed: Option<u64>,
    step: u64,
}

impl HttpPolicy {
    /// A backend with the bundled EgoActing prompt; reads the API key from
    /// `config.api_key_env` now.
    pub fn new(config: HttpConfig) -> Result<Self> {
        Self::with_prompt(config, Prompt::default())
    }

    /// A backend with a replacement prompt template.
    pub fn with_prompt(config: HttpConfig, prompt: Prompt) -> Result<Self> {
        let url = chat_url(&config.base_url)?;
        let transport = Transport::new(&config);
        Ok(Self {
            config,
            url,
            prompt,
            transport,
            episode_seed: None,
            step: 0,
        })
    }

    /// Replaces the API key (or removes it with `None`).
    #[must_use]
    pub fn with_api_key(mut self, key: Option<String>) -> Self {
        self.transport.set_api_key(key);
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
        let request = Request {
            method: Method::Post,
            url: &self.url,
            content_type: "application/json",
            headers: &[],
            body: &body,
        };
        let (_, text, attempts) = self.transport.send(&request, sent + self.config.timeout)?;
        let model_time = sent.elapsed();
        let (model, raw) = completion_text(&text, &self.url, &self.config.model)?;
        Ok(Decision::from_text(model, raw, build, model_time, attempts))
    }
}

/// `…/v1` → `…/v1/chat/completions`; a URL already ending in `/chat/completions` stays.
fn chat_url(base: &str) -> Result<String> {
    let base = base_url(base)?;
    Ok(if base.ends_with("/chat/completions") {
        base
    } else {
        format!("{base}/chat/completions")
    })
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
        use crate::transport::BODY_SNIPPET;
        let long = "é".repeat(1000);
        assert_eq!(snippet(&long).chars().count(), BODY_SNIPPET + 1);
    }
}

//! `egoactor act`: ask an OpenAI-compatible server for the next actions.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use ego_context::{ImageOptions, Prompt, Sample};
use ego_policy::{HttpConfig, HttpPolicy, Policy, SessionPolicy};

use super::bounds::in_range;
use crate::ExitError;

/// Sends a sample to an OpenAI-compatible chat-completions server (vLLM,
/// SGLang, llama.cpp server…) and prints the parsed actions in canonical
/// text, one per line, or the whole decision as JSON with `--json`.
///
/// Exit codes: 1 bad input (sample, template, image), 2 the answer does not
/// parse as actions (the raw answer is printed on stderr, or in the JSON),
/// 3 the server could not be reached, timed out or answered an error.
#[derive(clap::Args)]
pub struct Args {
    /// The EgoActing sample JSON; image paths are relative to its folder.
    #[arg(long, value_name = "FILE")]
    sample: PathBuf,
    /// Server base URL, e.g. `http://127.0.0.1:8000/v1` (`/chat/completions` is appended).
    #[arg(long, value_name = "URL")]
    endpoint: String,
    /// Model name the server serves.
    #[arg(long, value_name = "NAME")]
    model: String,
    /// Print the decision as JSON (`model`, `raw`, `actions`, `parse_error`, `timings`, `attempts`).
    #[arg(long)]
    json: bool,
    /// Prompt template replacing the bundled EgoActing one (minijinja).
    #[arg(long, value_name = "FILE", conflicts_with = "session")]
    template: Option<PathBuf>,
    /// Decide through an EgoActing session on `egoactor serve` instead: a fresh session
    /// gets the sample's frames one by one and decides at the last (the server's own
    /// prompt; the server re-encodes each frame once).
    #[arg(long)]
    session: bool,
    /// Environment variable holding the API key (sent as a Bearer token when set).
    #[arg(long, value_name = "VAR", default_value = "OPENAI_API_KEY")]
    api_key_env: String,
    /// Sampling temperature.
    #[arg(long, default_value_t = 0.2, value_parser = in_range(0.0, 2.0))]
    temperature: f64,
    /// Token budget of the answer.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(1..=1 << 20))]
    max_tokens: u32,
    /// Time budget of the whole decision, retries included, seconds.
    #[arg(long, value_name = "SECS", default_value_t = 30.0, value_parser = in_range(0.05, 86_400.0))]
    timeout: f64,
    /// Longest wait for a connection, per attempt, seconds.
    #[arg(long, value_name = "SECS", default_value_t = 5.0, value_parser = in_range(0.05, 3600.0))]
    connect_timeout: f64,
    /// Extra attempts after connection errors and 5xx answers (never after 4xx).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(0..=100))]
    retries: u32,
    /// Reject images with more pixels than this, before decoding (1 to 2^28: a decode
    /// may allocate 8 bytes a pixel).
    #[arg(long, default_value_t = ImageOptions::default().max_pixels,
          value_parser = clap::value_parser!(u64).range(1..=(1 << 28)))]
    max_pixels: u64,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let sample = Sample::read(&self.sample)?;
        let prompt = match &self.template {
            Some(p) => Prompt::from_file(p)?,
            None => Prompt::default(),
        };
        let config = HttpConfig {
            api_key_env: Some(self.api_key_env),
            temperature: self.temperature,
            max_tokens: self.max_tokens,
            // in range: clap checked both
            timeout: Duration::from_secs_f64(self.timeout),
            connect_timeout: Duration::from_secs_f64(self.connect_timeout),
            retries: self.retries,
            images: ImageOptions {
                max_pixels: self.max_pixels,
                ..ImageOptions::default()
            },
            ..HttpConfig::new(self.endpoint, self.model)
        };
        let mut policy: Box<dyn Policy> = if self.session {
            Box::new(SessionPolicy::new(config)?)
        } else {
            Box::new(HttpPolicy::with_prompt(config, prompt)?)
        };
        let decision = policy.decide(&sample).map_err(|e| match e {
            ego_policy::Error::Context(e) => anyhow::Error::new(e),
            e => ExitError {
                code: 3,
                message: e.to_string(),
            }
            .into(),
        })?;
        let mut out = std::io::stdout().lock();
        if self.json {
            writeln!(out, "{}", decision.to_json())?;
        }
        match decision.actions() {
            Ok(actions) => {
                if !self.json {
                    for a in actions {
                        writeln!(out, "{a}")?;
                    }
                }
                Ok(())
            }
            Err(e) => Err(ExitError {
                code: 2,
                message: e.to_string(),
            }
            .into()),
        }
    }
}

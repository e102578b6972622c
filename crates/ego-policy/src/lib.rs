//! Who decides: the Policy trait, the OpenAI-compatible HTTP backend, and the
//! model-free policies a robot can run (stop, replay, one shared model).
//!
//! A [`Policy`] turns an EgoActing [`Sample`](ego_context::Sample) into a
//! [`Decision`]: the model's raw text, the parsed actions (or the parse error,
//! kept beside the text), where the time went and which model answered.
//! [`HttpPolicy`] asks any OpenAI-compatible chat-completions server — vLLM,
//! SGLang, llama.cpp server, mistral.rs, hosted APIs (with the `tls`
//! feature) — with one user message of interleaved text and JPEG `data:` URLs.
//! Every decision has a time budget ([`HttpConfig::timeout`]), connection
//! errors and 5xx answers are retried with exponential backoff inside it, and
//! 4xx answers are never retried.
//!
//! ```no_run
//! use ego_policy::{HttpConfig, HttpPolicy, Policy};
//! let mut policy = HttpPolicy::new(HttpConfig::new("http://127.0.0.1:8000/v1", "egoactor-8b"))?;
//! let sample = ego_context::Sample::read("sample.json")?;
//! let decision = policy.decide(&sample)?;
//! println!("{}", ego_action::print(decision.actions()?));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod decision;
mod error;
mod fixed;
mod http;
mod session;
mod transport;

pub use self::decision::{CameraImage, Decision, FrameStep, Policy, ScriptedPolicy, Timings};
pub use self::error::{Error, Result};
pub use self::fixed::{ConstantPolicy, SharedPolicy};
pub use self::http::{HttpConfig, HttpPolicy};
pub use self::session::SessionPolicy;

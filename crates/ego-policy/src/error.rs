//! Errors of the policy crate.

use std::time::Duration;

/// Anything that can go wrong while asking a policy for a decision.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The sample could not be rendered into a request (unreadable image…).
    #[error(transparent)]
    Context(#[from] ego_context::Error),
    /// A configuration that cannot work (bad URL, HTTPS without the `tls` feature).
    #[error("invalid policy configuration: {0}")]
    Config(String),
    /// The server could not be reached or dropped the connection, on every attempt.
    #[error("cannot reach {url} after {attempts} attempt(s): {message}")]
    Connect {
        /// The request URL.
        url: String,
        /// Attempts made.
        attempts: u32,
        /// The last transport error.
        message: String,
    },
    /// No answer within the decision's time budget.
    #[error("no answer from {url} within {:.1} s ({attempts} attempt(s))", after.as_secs_f64())]
    Timeout {
        /// The request URL.
        url: String,
        /// The budget ([`HttpConfig::timeout`](crate::HttpConfig::timeout)).
        after: Duration,
        /// Attempts made.
        attempts: u32,
    },
    /// The server answered with an error status (4xx at once, 5xx after the retries).
    #[error("{url} answered HTTP {status} after {attempts} attempt(s): {body}")]
    Status {
        /// The request URL.
        url: String,
        /// The HTTP status.
        status: u16,
        /// The start of the answer's body.
        body: String,
        /// Attempts made.
        attempts: u32,
    },
    /// A 2xx answer that is not a chat completion.
    #[error("{url} answered something that is not a chat completion: {message}")]
    BadResponse {
        /// The request URL.
        url: String,
        /// What was wrong.
        message: String,
    },
    /// A chat completion without any text in its first choice.
    #[error("{url} answered without text: {detail}")]
    NoText {
        /// The request URL.
        url: String,
        /// What the answer held instead (finish reason, refusal…).
        detail: String,
    },
    /// Model text that is not a valid action sequence.
    #[error("cannot parse the model's answer {raw:?}: {source}")]
    Parse {
        /// The model's text.
        raw: String,
        /// The parse error, with its byte span in `raw`.
        source: ego_action::ParseError,
    },
    /// An in-process model (the native engine) failed while deciding.
    #[error("model {model} failed")]
    Engine {
        /// The model's name.
        model: String,
        /// The engine's error, with its chain.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A file a policy reads (a replay log) that cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A policy that has nothing more to say (a scripted policy at its end).
    #[error("policy {0} has no more decisions")]
    Exhausted(String),
}

/// The result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

//! Error answers in OpenAI's shape: `{"error": {"message", "type", "param", "code"}}`.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use ego_qwen3vl::{Error as EngineError, Limit};
use serde_json::json;

use crate::worker::Rejected;

/// A refused or failed request, as the client will see it.
#[derive(Debug)]
pub(crate) struct ApiError {
    pub(crate) status: StatusCode,
    kind: &'static str,
    code: Option<&'static str>,
    pub(crate) message: String,
    retry_after_s: Option<u64>,
}

impl ApiError {
    /// 400, or another 4xx, for what the client sent.
    pub(crate) fn invalid(status: StatusCode, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            kind: "invalid_request_error",
            code: None,
            message: message.into(),
            retry_after_s: None,
        }
    }

    /// The same with OpenAI's `code`.
    pub(crate) fn coded(
        status: StatusCode,
        code: &'static str,
        message: impl Into<String>,
    ) -> ApiError {
        ApiError {
            code: Some(code),
            ..ApiError::invalid(status, message)
        }
    }

    /// 500: the server failed.
    pub(crate) fn server(message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::INTERNAL_SERVER_ERROR,
            kind: "server_error",
            code: None,
            message: message.into(),
            retry_after_s: None,
        }
    }

    /// 503 with `Retry-After`.
    pub(crate) fn busy(retry_after_s: u64, message: impl Into<String>) -> ApiError {
        ApiError {
            status: StatusCode::SERVICE_UNAVAILABLE,
            kind: "server_error",
            code: Some("server_busy"),
            message: message.into(),
            retry_after_s: Some(retry_after_s),
        }
    }

    /// What the engine said, as the client's fault (400) where it is one.
    pub(crate) fn from_engine(e: EngineError) -> ApiError {
        match e {
            EngineError::Limit {
                limit,
                what,
                value,
                max,
            } => {
                let (flag, code) = match limit {
                    Limit::Images => ("the server's --max-images", "limit_exceeded"),
                    Limit::ImagePixels => ("the server's --max-image-pixels", "limit_exceeded"),
                    Limit::PromptTokens => (
                        "the server's --max-prompt-tokens",
                        "context_length_exceeded",
                    ),
                    Limit::Positions => (
                        "the model's max_position_embeddings",
                        "context_length_exceeded",
                    ),
                };
                ApiError::coded(
                    StatusCode::BAD_REQUEST,
                    code,
                    format!("{what}: {value} is over the limit of {max} ({flag})"),
                )
            }
            e @ (EngineError::Request(_)
            | EngineError::Image { .. }
            | EngineError::Template(_)
            | EngineError::Context(_)) => ApiError::invalid(StatusCode::BAD_REQUEST, e.to_string()),
            e => ApiError::server(e.to_string()),
        }
    }

    /// The event a stream sends when it fails after it opened.
    pub(crate) fn event(&self) -> serde_json::Value {
        json!({"error": {"message": self.message, "type": self.kind, "param": null, "code": self.code}})
    }
}

impl From<Rejected> for ApiError {
    /// A job the queue did not take: 503 with `Retry-After` when it is full.
    fn from(r: Rejected) -> ApiError {
        match r {
            Rejected::Full {
                retry_after_s,
                queued,
            } => ApiError::busy(
                retry_after_s,
                format!(
                    "{queued} requests are queued, the most the server holds (its --max-queue); retry after {retry_after_s} s"
                ),
            ),
            Rejected::Stopped => ApiError::server("the engine has stopped"),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let mut response = (self.status, axum::Json(self.event())).into_response();
        if let Some(s) = self.retry_after_s {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        response
    }
}

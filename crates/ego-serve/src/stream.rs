//! `"stream": true`: the answer as OpenAI's server-sent events — `chat.completion.chunk`
//! objects, then `data: [DONE]` — each sent as the engine decodes it. The body ends
//! after `[DONE]` (hyper writes the chunked encoding's last chunk then); a failure
//! after the stream opened is an `{"error": …}` event before `[DONE]`. A client that
//! goes away drops the stream, and with it the channel the engine writes to, which
//! stops the generation.

use std::convert::Infallible;

use axum::body::Bytes;
use futures_util::Stream;
use serde_json::{Value, json};
use tokio::sync::mpsc::UnboundedReceiver;

use crate::api::{finish_reason, usage};
use crate::error::ApiError;
use crate::worker::Event;

struct Chunks {
    id: String,
    created: u64,
    model: String,
}

impl Chunks {
    fn chunk(&self, delta: &Value, finish: Option<&str>, usage: Option<Value>) -> String {
        let mut v = json!({
            "id": self.id,
            "object": "chat.completion.chunk",
            "created": self.created,
            "model": self.model,
            "choices": [{"index": 0, "delta": delta, "finish_reason": finish}],
        });
        if let (Some(u), Value::Object(map)) = (usage, &mut v) {
            map.insert("usage".into(), u);
        }
        data(&v.to_string())
    }
}

fn data(s: &str) -> String {
    format!("data: {s}\n\n")
}

enum Phase {
    Open,
    Pieces,
    Ended,
}

/// The event stream of a started job.
pub(crate) fn event_stream(
    events: UnboundedReceiver<Event>,
    id: String,
    created: u64,
    model: String,
) -> impl Stream<Item = Result<Bytes, Infallible>> {
    let chunks = Chunks { id, created, model };
    futures_util::stream::unfold(
        (events, chunks, Phase::Open),
        |(mut events, chunks, phase)| async move {
            let text = match phase {
                Phase::Ended => return None,
                Phase::Open => {
                    let t = chunks.chunk(&json!({"role": "assistant", "content": ""}), None, None);
                    return Some((Ok(Bytes::from(t)), (events, chunks, Phase::Pieces)));
                }
                Phase::Pieces => match events.recv().await {
                    Some(Event::Piece(p)) => {
                        let t = chunks.chunk(&json!({"content": p}), None, None);
                        return Some((Ok(Bytes::from(t)), (events, chunks, Phase::Pieces)));
                    }
                    Some(Event::Done(Ok(g))) => {
                        chunks.chunk(&json!({}), Some(finish_reason(&g)), Some(usage(&g)))
                    }
                    Some(Event::Done(Err(e))) => {
                        data(&ApiError::from_engine(e).event().to_string())
                    }
                    Some(Event::Started | Event::Refused(_)) | None => data(
                        &ApiError::server("the engine ended the request unanswered")
                            .event()
                            .to_string(),
                    ),
                },
            };
            let last = format!("{text}{}", data("[DONE]"));
            Some((Ok(Bytes::from(last)), (events, chunks, Phase::Ended)))
        },
    )
}

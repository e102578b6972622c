//! `egoactor serve` with `"stream": true`: the answer as OpenAI's server-sent events
//! (`chat.completion.chunk` objects, then `data: [DONE]`), each piece written and flushed
//! as the engine decodes it, in a chunked HTTP/1.1 body.

use std::io::Write;

use ego_qwen3vl::{Engine, FinishReason, GenerateOptions, Message};
use serde_json::{Value, json};
use tiny_http::Request;

/// The open event stream of one request.
struct Events {
    out: chunked_transfer::Encoder<Box<dyn Write + Send>>,
    id: String,
    created: u64,
    model: String,
}

impl Events {
    fn open(req: Request, id: String, created: u64, model: String) -> std::io::Result<Events> {
        let mut w = req.into_writer();
        w.write_all(
            b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\n\
              Transfer-Encoding: chunked\r\n\r\n",
        )?;
        Ok(Events {
            out: chunked_transfer::Encoder::with_flush_after_write(w),
            id,
            created,
            model,
        })
    }

    fn send(&mut self, data: &str) -> std::io::Result<()> {
        self.out.write_all(format!("data: {data}\n\n").as_bytes())?;
        self.out.get_mut().flush()
    }

    fn chunk(&mut self, delta: &Value, finish: Option<&str>, extra: Option<Value>) -> bool {
        let mut v = json!({
            "id": self.id,
            "object": "chat.completion.chunk",
            "created": self.created,
            "model": self.model,
            "choices": [{"index": 0, "delta": delta, "finish_reason": finish}],
        });
        if let (Some(Value::Object(extra)), Value::Object(map)) = (extra, &mut v) {
            map.extend(extra);
        }
        self.send(&v.to_string()).is_ok()
    }
}

/// Answers `req` by streaming the generation of `messages`; errors after the stream
/// opened are sent as an `{"error": ...}` event before `[DONE]`.
pub fn stream_chat(
    engine: &mut Engine,
    req: Request,
    messages: &[Message],
    options: &GenerateOptions,
    id: String,
    created: u64,
) {
    let mut events = match Events::open(req, id, created, engine.name().to_string()) {
        Ok(e) => e,
        Err(e) => {
            tracing::warn!("cannot open the event stream: {e}");
            return;
        }
    };
    if !events.chunk(&json!({"role": "assistant", "content": ""}), None, None) {
        return;
    }
    let result = engine.generate_streaming(messages, options, &mut |piece| {
        events.chunk(&json!({"content": piece}), None, None)
    });
    let ok = match result {
        Ok(g) => {
            let finish = match g.finish_reason {
                FinishReason::Stop => "stop",
                FinishReason::Length => "length",
            };
            let usage = json!({"usage": {
                "prompt_tokens": g.prompt_tokens,
                "completion_tokens": g.tokens.len(),
                "total_tokens": g.prompt_tokens + g.tokens.len(),
            }});
            events.chunk(&json!({}), Some(finish), Some(usage))
        }
        Err(e) => events
            .send(&json!({"error": {"message": e.to_string(), "type": "server_error"}}).to_string())
            .is_ok(),
    };
    if ok && let Err(e) = events.send("[DONE]") {
        tracing::warn!("cannot end the event stream: {e}");
    }
}

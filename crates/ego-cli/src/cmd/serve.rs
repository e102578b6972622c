//! `egoactor serve`: the native engine behind an OpenAI-compatible HTTP API.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context;
use ego_qwen3vl::{Engine, Error as EngineError, FinishReason, GenerateOptions, Message};
use serde_json::{Value, json};
use tiny_http::{Header, Method, Request, Response, Server};

/// Serves `POST /v1/chat/completions` (`"stream": true` answers with server-sent events)
/// and `GET /v1/models` with the native
/// Qwen3-VL engine, one request at a time. Bad requests get a 4xx with an OpenAI-style
/// `{"error": {"message", "type"}}` body. Prints `listening on http://ADDR/v1` on stdout
/// once the socket is bound.
#[derive(clap::Args)]
pub struct Args {
    /// The checkpoint folder.
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// A PEFT low-rank adapter folder, merged into the weights at load time.
    #[arg(long, value_name = "DIR")]
    pub lora: Option<PathBuf>,
    /// Address to listen on (port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:8000")]
    pub addr: String,
    /// The model name reported to clients (the folder name by default).
    #[arg(long)]
    pub name: Option<String>,
    /// Largest request body accepted, bytes.
    #[arg(long, default_value_t = 64 << 20)]
    pub max_request_bytes: usize,
    /// Largest `max_tokens` a request may ask for.
    #[arg(long, default_value_t = 4096)]
    pub max_tokens_limit: usize,
    /// Run on the CPU even when built with CUDA.
    #[arg(long)]
    pub cpu: bool,
}

struct Reply {
    status: u16,
    body: Value,
}

fn error(status: u16, kind: &str, message: impl Into<String>) -> Reply {
    Reply {
        status,
        body: json!({"error": {"message": message.into(), "type": kind, "code": status}}),
    }
}

fn options(
    req: &ego_context::ChatRequest,
    engine: &Engine,
    limit: usize,
) -> Result<GenerateOptions, Reply> {
    let bad = |m: String| error(400, "invalid_request_error", m);
    let defaults = engine.generation_defaults();
    let mut o = GenerateOptions {
        temperature: if defaults.do_sample == Some(true) {
            defaults.temperature.unwrap_or(1.0)
        } else {
            0.0
        },
        ..GenerateOptions::default()
    };
    if let Some(m) = req.max_completion_tokens.or(req.max_tokens) {
        if !(1..=limit).contains(&(m as usize)) {
            return Err(bad(format!(
                "`max_tokens` must be an integer in 1..={limit}"
            )));
        }
        o.max_new_tokens = m as usize;
    }
    if let Some(t) = req.temperature {
        if !(0.0..=100.0).contains(&t) {
            return Err(bad("`temperature` must be in [0, 100]".into()));
        }
        o.temperature = t;
    }
    if let Some(p) = req.top_p {
        if !(p > 0.0 && p <= 1.0) {
            return Err(bad("`top_p` must be in (0, 1]".into()));
        }
        o.top_p = p;
    }
    if let Some(k) = req.top_k {
        o.top_k = k as usize;
    }
    if let Some(s) = req.seed {
        o.seed = s;
    }
    if req.n.is_some_and(|n| n != 1) {
        return Err(bad("only `n` = 1 is supported".into()));
    }
    Ok(o)
}

/// A chat request read and checked: its messages, options, and whether it streams.
struct ChatRequest {
    messages: Vec<Message>,
    options: GenerateOptions,
    stream: bool,
}

fn chat_request(engine: &Engine, body: &[u8], limit: usize) -> Result<ChatRequest, Reply> {
    let req = ego_context::ChatRequest::from_json(body)
        .map_err(|e| error(400, "invalid_request_error", e.to_string()))?;
    let options = options(&req, engine, limit)?;
    let max_pixels = ego_context::ImageOptions::default().max_pixels;
    let messages = ego_qwen3vl::messages_from_chat(&req, None, max_pixels)
        .map_err(|e| error(400, "invalid_request_error", e.to_string()))?;
    Ok(ChatRequest {
        messages,
        options,
        stream: req.stream.unwrap_or(false),
    })
}

fn now_s() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn chat(engine: &mut Engine, messages: &[Message], opts: &GenerateOptions, seq: u64) -> Reply {
    match engine.generate(messages, opts) {
        Ok(g) => {
            let created = now_s();
            let finish = match g.finish_reason {
                FinishReason::Stop => "stop",
                FinishReason::Length => "length",
            };
            Reply {
                status: 200,
                body: json!({
                    "id": format!("chatcmpl-{seq}"),
                    "object": "chat.completion",
                    "created": created,
                    "model": engine.name(),
                    "choices": [{
                        "index": 0,
                        "message": {"role": "assistant", "content": g.text},
                        "finish_reason": finish,
                    }],
                    "usage": {
                        "prompt_tokens": g.prompt_tokens,
                        "completion_tokens": g.tokens.len(),
                        "total_tokens": g.prompt_tokens + g.tokens.len(),
                    },
                    "timings": g.timings,
                }),
            }
        }
        Err(
            e @ (EngineError::Request(_) | EngineError::Image { .. } | EngineError::Template(_)),
        ) => error(400, "invalid_request_error", e.to_string()),
        Err(e) => error(500, "server_error", e.to_string()),
    }
}

fn read_body(req: &mut Request, limit: usize) -> Result<Vec<u8>, Reply> {
    if req.body_length().is_some_and(|n| n > limit) {
        return Err(error(
            413,
            "invalid_request_error",
            format!("the body is over {limit} bytes"),
        ));
    }
    let mut body = Vec::new();
    let read = req
        .as_reader()
        .take(limit as u64 + 1)
        .read_to_end(&mut body);
    match read {
        Err(e) => Err(error(
            400,
            "invalid_request_error",
            format!("cannot read the body: {e}"),
        )),
        Ok(_) if body.len() > limit => Err(error(
            413,
            "invalid_request_error",
            format!("the body is over {limit} bytes"),
        )),
        Ok(_) => Ok(body),
    }
}

fn respond(req: Request, reply: &Reply) {
    let bytes = serde_json::to_vec(&reply.body).unwrap_or_default();
    let mut response = Response::from_data(bytes).with_status_code(reply.status);
    if let Ok(h) = Header::from_bytes("Content-Type", "application/json") {
        response.add_header(h);
    }
    if let Err(e) = req.respond(response) {
        tracing::warn!("cannot send the answer: {e}");
    }
}

impl Args {
    /// Runs the server until the process is stopped.
    pub fn run(self) -> anyhow::Result<()> {
        let mut engine = super::generate::load(&self.model_dir, self.lora.as_deref(), self.cpu)?;
        if let Some(n) = &self.name {
            engine = engine.with_name(n.clone());
        }
        let server = Server::http(&self.addr)
            .map_err(|e| anyhow::anyhow!("cannot listen on {}: {e}", self.addr))?;
        let addr = server
            .server_addr()
            .to_ip()
            .context("the server is not on an IP address")?;
        {
            let mut out = std::io::stdout().lock();
            writeln!(out, "listening on http://{addr}/v1")?;
            out.flush()?;
        }
        let mut seq = 0u64;
        for mut req in server.incoming_requests() {
            let path = req
                .url()
                .split('?')
                .next()
                .unwrap_or("")
                .trim_end_matches('/')
                .to_string();
            let reply = match (req.method(), path.as_str()) {
                (Method::Get, "/v1/models" | "/models") => Reply {
                    status: 200,
                    body: json!({"object": "list", "data": [{
                        "id": engine.name(), "object": "model", "owned_by": "egoactor",
                    }]}),
                },
                (Method::Post, "/v1/chat/completions" | "/chat/completions") => {
                    seq += 1;
                    let parsed = read_body(&mut req, self.max_request_bytes)
                        .and_then(|body| chat_request(&engine, &body, self.max_tokens_limit));
                    match parsed {
                        Ok(c) if c.stream => {
                            tracing::debug!(%path, "streaming request");
                            super::serve_stream::stream_chat(
                                &mut engine,
                                req,
                                &c.messages,
                                &c.options,
                                format!("chatcmpl-{seq}"),
                                now_s(),
                            );
                            continue;
                        }
                        Ok(c) => chat(&mut engine, &c.messages, &c.options, seq),
                        Err(r) => r,
                    }
                }
                (_, "/v1/models" | "/models" | "/v1/chat/completions" | "/chat/completions") => {
                    error(
                        405,
                        "invalid_request_error",
                        format!("{} is not allowed here", req.method()),
                    )
                }
                _ => error(404, "invalid_request_error", format!("no route {path:?}")),
            };
            tracing::debug!(status = reply.status, %path, "request");
            respond(req, &reply);
        }
        Ok(())
    }
}

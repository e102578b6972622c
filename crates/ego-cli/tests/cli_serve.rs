//! `egoactor serve` on the tiny Qwen3-VL fixture, driven by ego-policy's `HttpPolicy`
//! (the HTTP backend against a real server), plus its 4xx answers.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::{Read, Write};
use std::net::TcpStream;

mod support;
use support::serve::{Server, dechunk, fixture};

use ego_context::{EpisodeMemory, Sample};
use ego_policy::{HttpConfig, HttpPolicy, Policy};
use ego_qwen3vl::{Engine, GenerateOptions, LoadOptions, NativePolicy};

fn sample() -> Sample {
    let mut m = EpisodeMemory::new("Walk to the red door and say hi");
    for k in 0..3u32 {
        m.push_frame(
            f64::from(k) * 1.5,
            image::RgbImage::from_fn(640, 480, |x, y| {
                image::Rgb([(x / 3 + k * 20) as u8, (y / 2) as u8, ((x + y) / 5) as u8])
            }),
        )
        .unwrap();
        if k < 2 {
            m.record_action_text("Move forward 0.30 meters").unwrap();
        }
    }
    m.sample().unwrap()
}

#[test]
fn http_policy_gets_the_native_answer_from_serve() {
    let server = Server::start(&["--name", "tiny-egoactor"]);
    let config = HttpConfig {
        temperature: 0.0,
        max_tokens: 6,
        ..HttpConfig::new(server.url.clone(), "tiny-egoactor")
    };
    let mut http = HttpPolicy::new(config).unwrap();
    let s = sample();
    let over_http = http.decide(&s).unwrap();

    let engine = Engine::load(&fixture(), &LoadOptions::default()).unwrap();
    let options = GenerateOptions {
        temperature: 0.0,
        max_new_tokens: 6,
        ..GenerateOptions::default()
    };
    let mut native = NativePolicy::new(engine, options);
    let in_process = native.decide(&s).unwrap();
    assert_eq!(over_http.model, "tiny-egoactor");
    assert_eq!(over_http.raw, in_process.raw);
    assert!(!over_http.raw.is_empty());
}

#[test]
fn serve_lists_the_model_and_answers_bad_requests_with_4xx() {
    let server = Server::start(&["--max-request-bytes", "2000"]);
    let (status, _, body) =
        server.raw(b"GET /v1/models HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    assert_eq!(status, 200);
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["data"][0]["id"], "tiny");

    let post = |body: &str| {
        let (status, _, body) = server.post(body);
        (status, body)
    };
    let (status, body) = post("{not json");
    assert_eq!(status, 400, "{body}");
    assert!(body.contains("not JSON"));
    let (status, _) = post(r#"{"messages": "hi"}"#);
    assert_eq!(status, 400);
    let (status, body) =
        post(r#"{"messages": [{"role": "user", "content": "hi"}], "stream": "yes"}"#);
    assert_eq!(status, 400);
    assert!(body.contains("`stream` must be a boolean"), "{body}");
    let (status, _) = post(
        r#"{"messages": [{"role": "user", "content": [{"type": "image_url", "image_url": {"url": "data:image/png;base64,AAAA"}}]}]}"#,
    );
    assert_eq!(status, 400);
    let (status, _) = post(&format!(
        r#"{{"messages": [], "pad": "{}"}}"#,
        "x".repeat(3000)
    ));
    assert_eq!(status, 413);
    let (status, body) = post(
        r#"{"messages": [{"role": "user", "content": "Say hi"}], "max_tokens": 3, "temperature": 0}"#,
    );
    assert_eq!(status, 200, "{body}");
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert!(v["usage"]["completion_tokens"].as_u64().unwrap() <= 3);
    let (status, _, _) =
        server.raw(b"GET /v1/nope HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    assert_eq!(status, 404);
}

#[test]
fn streaming_answers_are_server_sent_chunks_that_add_up_to_the_answer() {
    let server = Server::start(&[]);
    let request = |stream: bool| {
        let body = format!(
            r#"{{"messages": [{{"role": "user", "content": "Walk to the door"}}], "max_tokens": 12, "temperature": 0, "stream": {stream}}}"#
        );
        let host = server
            .url
            .trim_start_matches("http://")
            .split('/')
            .next()
            .unwrap()
            .to_string();
        let mut s = TcpStream::connect(host).unwrap();
        write!(
            s,
            "POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
        .unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        let (head, body) = out.split_once("\r\n\r\n").unwrap();
        (head.to_string(), body.to_string())
    };
    let (_, whole) = request(false);
    let whole: serde_json::Value = serde_json::from_str(&whole).unwrap();
    let answer = whole["choices"][0]["message"]["content"].as_str().unwrap();

    let (head, body) = request(true);
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    let lower = head.to_ascii_lowercase();
    assert!(lower.contains("content-type: text/event-stream"), "{head}");
    assert!(lower.contains("transfer-encoding: chunked"), "{head}");
    let events: Vec<String> = dechunk(&body)
        .split("\n\n")
        .filter(|e| !e.is_empty())
        .map(|e| e.strip_prefix("data: ").expect("a data line").to_string())
        .collect();
    assert_eq!(events.last().map(String::as_str), Some("[DONE]"));
    let chunks: Vec<serde_json::Value> = events[..events.len() - 1]
        .iter()
        .map(|e| serde_json::from_str(e).unwrap())
        .collect();
    assert!(
        chunks
            .iter()
            .all(|c| c["object"] == "chat.completion.chunk")
    );
    assert_eq!(chunks[0]["choices"][0]["delta"]["role"], "assistant");
    let streamed: String = chunks
        .iter()
        .filter_map(|c| c["choices"][0]["delta"]["content"].as_str())
        .collect();
    assert_eq!(
        streamed, answer,
        "the pieces add up to the non-streaming answer"
    );
    let last = chunks.last().unwrap();
    assert_eq!(
        last["choices"][0]["finish_reason"],
        whole["choices"][0]["finish_reason"]
    );
    assert_eq!(last["usage"], whole["usage"]);
}

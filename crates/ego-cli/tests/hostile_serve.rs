//! Attacks on a real `egoactor serve` (tiny fixture, 127.0.0.1), each bounded in time:
//! stalled and slow clients, endless headers, oversized images, prompts and bodies,
//! floods past the queue, foreign protocol lines. The server must stay up, answer a
//! normal request within a bound, refuse each attack with its 4xx naming the limit, and
//! keep its peak memory under [`PEAK_RSS_LIMIT`].
//!
//! The latency figures (p50/p99 of a normal request with and without 20 stalled
//! clients) and the peak memory are printed; `cargo test -p ego-cli --test hostile_serve
//! -- --nocapture` shows them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::{Cursor, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use base64::Engine as _;

mod support;
use support::serve::{Server, post_request};

/// The peak resident memory the server may reach under these attacks. The tiny model and
/// the runtime take about 40 megabytes; the largest admitted image (1280×1280) adds
/// its decode, resize and vision activations.
const PEAK_RSS_LIMIT: u64 = 1 << 30;

/// A normal request must be answered within this, whatever else is connected.
const ANSWER_BOUND: Duration = Duration::from_secs(20);

const NORMAL: &str = r#"{"messages": [{"role": "user", "content": "Walk to the door"}], "max_tokens": 4, "temperature": 0}"#;

fn png_data_url(width: u32, height: u32) -> String {
    let img = image::RgbImage::from_fn(width, height, |x, y| {
        image::Rgb([(x % 251) as u8, (y % 241) as u8, ((x ^ y) % 239) as u8])
    });
    let mut png = Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png).unwrap();
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png.into_inner())
    )
}

fn with_images(urls: &[String]) -> String {
    let mut parts = vec![serde_json::json!({"type": "text", "text": "Where is the door?"})];
    for u in urls {
        parts.push(serde_json::json!({"type": "image_url", "image_url": {"url": u}}));
    }
    serde_json::json!({
        "messages": [{"role": "user", "content": parts}],
        "max_tokens": 3,
        "temperature": 0,
    })
    .to_string()
}

/// Times `n` normal requests; every one must be a 200 within [`ANSWER_BOUND`].
fn latencies(server: &Server, n: usize) -> Vec<Duration> {
    let mut out: Vec<Duration> = (0..n)
        .map(|_| {
            let t0 = Instant::now();
            let (status, _, body) = server.post(NORMAL);
            let dt = t0.elapsed();
            assert_eq!(status, 200, "{body}");
            assert!(dt < ANSWER_BOUND, "a normal request took {dt:?}");
            dt
        })
        .collect();
    out.sort();
    out
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

/// 20 stalled clients, as an attacker would hold them: 7 that send half a header, 7 that
/// declare a body and send 10 bytes of it, 6 that connect and send nothing.
fn stall_20(server: &Server) -> Vec<TcpStream> {
    (0..20)
        .map(|i| {
            let mut s = server.connect(Duration::from_secs(5));
            match i % 3 {
                0 => s
                    .write_all(b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-")
                    .unwrap(),
                1 => s
                    .write_all(
                        b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100000\r\n\r\n{\"messages\"",
                    )
                    .unwrap(),
                _ => {}
            }
            s
        })
        .collect()
}

#[test]
fn a_normal_request_is_answered_while_20_clients_stall() {
    let server = Server::start(&["--header-timeout", "120", "--body-timeout", "120"]);
    latencies(&server, 3); // warm up
    let alone = latencies(&server, 40);
    let stalled = stall_20(&server);
    let crowded = latencies(&server, 40);
    eprintln!(
        "normal request alone: p50 {:?} p99 {:?}; with 20 stalled clients: p50 {:?} p99 {:?}; peak RSS {} MB",
        percentile(&alone, 0.5),
        percentile(&alone, 0.99),
        percentile(&crowded, 0.5),
        percentile(&crowded, 0.99),
        server.peak_rss() >> 20,
    );
    drop(stalled);
    assert!(server.peak_rss() < PEAK_RSS_LIMIT);
}

/// Reads what the server sends before it closes `s` (or the read timeout ends it).
fn read_until_closed(s: &mut TcpStream) -> Result<String, std::io::Error> {
    let mut out = Vec::new();
    s.read_to_end(&mut out)?;
    Ok(String::from_utf8_lossy(&out).into_owned())
}

#[test]
fn stalled_clients_are_cut_off_at_their_timeouts() {
    let server = Server::start(&["--header-timeout", "1", "--body-timeout", "1"]);
    let t0 = Instant::now();
    let mut stalled = stall_20(&server);
    for (i, s) in stalled.iter_mut().enumerate() {
        let got = read_until_closed(s)
            .unwrap_or_else(|e| panic!("stalled client {i} was still open after 5 s: {e}"));
        if i % 3 == 1 {
            assert!(got.starts_with("HTTP/1.1 408"), "client {i}: {got}");
            assert!(got.contains("--body-timeout"), "client {i}: {got}");
        }
    }
    assert!(t0.elapsed() < Duration::from_secs(10));
    let (status, _, _) = server.post(NORMAL);
    assert_eq!(status, 200);
}

#[test]
fn a_header_without_an_end_is_cut_off_in_bounded_memory() {
    let mut server = Server::start(&[]);
    let before = server.peak_rss();
    let mut s = server.connect(Duration::from_secs(10));
    let line = vec![b'A'; 1 << 20];
    let mut sent = 0usize;
    s.write_all(b"GET /v1/models HTTP/1.1\r\nX-Long: ").unwrap();
    // The server answers 431 and closes once the header passes its limit; writing on
    // then fails. 300 megabytes used to grow the server by 570.
    while sent < 300 << 20 {
        if s.write_all(&line).is_err() {
            break;
        }
        sent += line.len();
    }
    assert!(
        sent < 300 << 20,
        "the server took 300 megabytes of one header line"
    );
    let got = read_until_closed(&mut s).unwrap_or_default();
    assert!(got.is_empty() || got.starts_with("HTTP/1.1 431"), "{got}");
    assert!(server.alive());
    assert!(server.peak_rss() < before + (64 << 20));
    let (status, _, _) = server.post(NORMAL);
    assert_eq!(status, 200);
}

#[test]
fn refused_requests_name_their_limit() {
    let mut server = Server::start(&[]);
    let tiny = png_data_url(32, 32);
    let huge_text = serde_json::json!({
        "messages": [{"role": "user", "content": "walk ".repeat(8 << 20)}],
    })
    .to_string();
    let long_text = serde_json::json!({
        "messages": [{"role": "user", "content": "walk ".repeat(20_000)}],
    })
    .to_string();
    let cases: Vec<(&str, String, u16, &str)> = vec![
        (
            "a 4096x4096 image",
            with_images(&[png_data_url(4096, 4096)]),
            400,
            "--max-image-pixels",
        ),
        (
            "a 2048x2048 image",
            with_images(&[png_data_url(2048, 2048)]),
            400,
            "--max-image-pixels",
        ),
        (
            "33 images",
            with_images(&vec![tiny.clone(); 33]),
            400,
            "--max-images",
        ),
        (
            "a 40-megabyte text",
            huge_text,
            400,
            "max_position_embeddings",
        ),
        (
            "a 100-kilobyte text",
            long_text,
            400,
            "max_position_embeddings",
        ),
        (
            "an answer past the model's positions",
            r#"{"messages": [{"role": "user", "content": "hi"}], "max_tokens": 4095}"#.into(),
            400,
            "prompt and answer tokens",
        ),
        (
            "max_tokens past the server's limit",
            r#"{"messages": [{"role": "user", "content": "hi"}], "max_tokens": 5000}"#.into(),
            400,
            "--max-tokens-limit",
        ),
        (
            "an unknown model",
            r#"{"model": "gpt-4o", "messages": [{"role": "user", "content": "hi"}]}"#.into(),
            404,
            "model_not_found",
        ),
        (
            "n = 2",
            r#"{"messages": [{"role": "user", "content": "hi"}], "n": 2}"#.into(),
            400,
            "`n`",
        ),
    ];
    for (what, body, status, named) in &cases {
        let t0 = Instant::now();
        let (got, _, answer) = server.post(body);
        assert_eq!(got, *status, "{what}: {answer}");
        assert!(answer.contains(named), "{what}: {answer}");
        assert!(
            t0.elapsed() < ANSWER_BOUND,
            "{what} took {:?}",
            t0.elapsed()
        );
    }
    // A declared body over the limit is refused before it is sent.
    let (status, _, answer) = server.raw(
        b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Length: 100000000\r\nConnection: close\r\n\r\n",
    );
    assert_eq!(status, 413, "{answer}");
    assert!(answer.contains("--max-request-bytes"), "{answer}");
    assert!(server.alive());
    let (status, _, _) = server.post(NORMAL);
    assert_eq!(status, 200);
    eprintln!(
        "peak RSS after the refusals: {} MB",
        server.peak_rss() >> 20
    );
    assert!(server.peak_rss() < PEAK_RSS_LIMIT);

    // A server's own prompt limit is named as such.
    let strict = Server::start(&["--max-prompt-tokens", "64"]);
    let (status, _, answer) = strict.post(
        &serde_json::json!({"messages": [{"role": "user", "content": "walk ".repeat(200)}]})
            .to_string(),
    );
    assert_eq!(status, 400, "{answer}");
    assert!(answer.contains("--max-prompt-tokens"), "{answer}");
}

#[test]
fn regression_chat_images_decode_within_the_requests_share() {
    // Chat images were decoded up to 40 MP each whatever the limits: 32 flat 40 MP
    // PNGs (a few hundred kilobytes) became 3.8 GB before the queue took the request.
    // (The processor brings every image to at least 256x256, so the limit is above.)
    let server = Server::start(&["--max-images", "2", "--max-image-pixels", "70000"]);
    let (status, _, answer) = server.post(&with_images(&[
        png_data_url(320, 300),
        png_data_url(320, 300),
    ]));
    assert_eq!(status, 400, "{answer}");
    assert!(
        answer.contains("each of this request's 2 images may decode to")
            && answer.contains("--max-images x --max-image-pixels"),
        "{answer}"
    );
    // Alone, the same image has the whole budget (140,000 pixels) to decode in; its
    // resize is then over --max-image-pixels, as before.
    let (status, _, answer) = server.post(&with_images(&[png_data_url(320, 300)]));
    assert_eq!(status, 400, "{answer}");
    assert!(
        answer.contains("after the processor's resize") && !answer.contains("may decode"),
        "{answer}"
    );
    let (status, _, answer) = server.post(&with_images(&[
        png_data_url(256, 256),
        png_data_url(256, 256),
    ]));
    assert_eq!(status, 200, "two images within their share: {answer}");
}

#[test]
fn the_largest_admitted_image_runs_within_the_stated_peak() {
    let server = Server::start(&[]);
    let before = server.peak_rss();
    let t0 = Instant::now();
    let (status, _, answer) = server.post(&with_images(&[png_data_url(1280, 1280)]));
    let dt = t0.elapsed();
    assert_eq!(status, 200, "{answer}");
    let v: serde_json::Value = serde_json::from_str(&answer).unwrap();
    assert!(v["usage"]["prompt_tokens"].as_u64().unwrap() > 1600);
    eprintln!(
        "a 1280x1280 image: {dt:?}, peak RSS {} MB (from {} MB)",
        server.peak_rss() >> 20,
        before >> 20
    );
    assert!(server.peak_rss() < PEAK_RSS_LIMIT);
}

#[test]
fn a_full_queue_answers_503_with_retry_after() {
    let server = Server::start(&["--max-queue", "1"]);
    let body = with_images(&[png_data_url(1280, 1280)]);
    let answers: Vec<(u16, String, String)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..8).map(|_| scope.spawn(|| server.post(&body))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let ok = answers.iter().filter(|a| a.0 == 200).count();
    let busy: Vec<_> = answers.iter().filter(|a| a.0 == 503).collect();
    assert_eq!(ok + busy.len(), answers.len(), "{answers:?}");
    assert!(ok >= 1, "{answers:?}");
    assert!(
        !busy.is_empty(),
        "8 requests at once, a queue of 1: {answers:?}"
    );
    for (_, head, body) in busy {
        let retry = head
            .lines()
            .find_map(|l| {
                l.to_ascii_lowercase()
                    .strip_prefix("retry-after: ")
                    .map(str::to_string)
            })
            .unwrap_or_else(|| panic!("no Retry-After: {head}"));
        assert!(retry.trim().parse::<u64>().unwrap() >= 1);
        assert!(body.contains("--max-queue"), "{body}");
    }
}

#[test]
fn a_stream_ends_with_the_last_chunk() {
    let server = Server::start(&[]);
    let body = r#"{"messages": [{"role": "user", "content": "Walk to the door"}], "max_tokens": 8, "stream": true}"#;
    // No `Connection: close`: the answer must end by itself, as `curl -N` waits for it.
    let request = post_request(body).replace("Connection: close\r\n", "");
    let mut s = server.connect(Duration::from_secs(10));
    s.write_all(request.as_bytes()).unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    while !got.ends_with(b"0\r\n\r\n") {
        let n = s
            .read(&mut buf)
            .unwrap_or_else(|e| panic!("the stream did not end: {e}"));
        assert!(n > 0, "closed before the last chunk");
        got.extend_from_slice(&buf[..n]);
    }
    let text = String::from_utf8_lossy(&got);
    assert!(text.contains("data: [DONE]"), "{text}");
}

#[test]
fn foreign_protocol_lines_get_an_answer() {
    let server = Server::start(&[]);
    let (status, head, _) =
        server.raw(b"GET /v1/models HTTP/2.0\r\nHost: x\r\nConnection: close\r\n\r\n");
    assert!(head.starts_with("HTTP/1.1 "), "{head}");
    assert!((400..600).contains(&status), "{head}");
    // HTTP/2 by prior knowledge: the server's SETTINGS frame answers the preface.
    let mut s = server.connect(Duration::from_secs(10));
    s.write_all(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\x00\x00\x00\x04\x00\x00\x00\x00\x00")
        .unwrap();
    let mut frame = [0u8; 9];
    s.read_exact(&mut frame).unwrap();
    assert_eq!(frame[3], 0x4, "a SETTINGS frame: {frame:?}");
    let (status, _, _) = server.post(NORMAL);
    assert_eq!(status, 200);
}

#[test]
fn regression_an_idle_http2_connection_is_closed_at_the_header_timeout() {
    // hyper's header timeout is HTTP/1's: an HTTP/2 connection that sent its preface and
    // no request kept its slot for the connection's whole lifetime (10 minutes), and
    // --max-connections of them locked every other client out.
    let server = Server::start(&["--header-timeout", "1", "--max-connections", "2"]);
    let t0 = Instant::now();
    let mut idle: Vec<TcpStream> = (0..2)
        .map(|_| {
            let mut s = server.connect(Duration::from_secs(8));
            s.write_all(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n\x00\x00\x00\x04\x00\x00\x00\x00\x00")
                .unwrap();
            s
        })
        .collect();
    for (i, s) in idle.iter_mut().enumerate() {
        read_until_closed(s)
            .unwrap_or_else(|e| panic!("idle HTTP/2 connection {i} still open after 8 s: {e}"));
    }
    assert!(t0.elapsed() < Duration::from_secs(8), "{:?}", t0.elapsed());
    let (status, _, _) = server.post(NORMAL);
    assert_eq!(status, 200, "a slot is free again");
}

#[test]
fn regression_request_bodies_held_at_once_are_bounded() {
    // Every request's body was buffered up to --max-request-bytes with no bound over all
    // of them: 256 connections x 8 streams x 64 MiB.
    let server = Server::start(&[
        "--max-request-bytes",
        "1048576",
        "--max-buffered-bytes",
        "2097152",
        "--body-timeout",
        "3",
    ]);
    let mut stalled: Vec<TcpStream> = (0..2)
        .map(|_| {
            let mut s = server.connect(Duration::from_secs(10));
            s.write_all(
                b"POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1048576\r\n\r\n{",
            )
            .unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(500));
    let (status, head, body) = server.post(NORMAL);
    assert_eq!(status, 503, "{head}{body}");
    assert!(body.contains("request bodies"), "{body}");
    assert!(head.to_ascii_lowercase().contains("retry-after"), "{head}");
    // Their body timeout ends the two stalled requests and gives their share back.
    for s in &mut stalled {
        let got = read_until_closed(s).unwrap_or_default();
        assert!(got.starts_with("HTTP/1.1 408"), "{got}");
    }
    let (status, _, _) = server.post(NORMAL);
    assert_eq!(status, 200);
}

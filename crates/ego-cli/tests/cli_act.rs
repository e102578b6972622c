//! CLI contract of `egoactor act` against a local server inside the test.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

/// Answers each request with the next (status, body), sending what it got.
fn serve(
    replies: Vec<(u16, String)>,
) -> (String, mpsc::Receiver<(Option<String>, serde_json::Value)>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let port = server.server_addr().to_ip().unwrap().port();
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        for (status, body) in replies {
            let Ok(Some(mut req)) = server.recv_timeout(Duration::from_secs(20)) else {
                return;
            };
            let mut got = String::new();
            req.as_reader().read_to_string(&mut got).unwrap();
            let auth = req
                .headers()
                .iter()
                .find(|h| h.field.equiv("Authorization"))
                .map(|h| h.value.to_string());
            let _ = tx.send((auth, serde_json::from_str(&got).unwrap_or_default()));
            let _ = req.respond(tiny_http::Response::from_string(body).with_status_code(status));
        }
    });
    (format!("http://127.0.0.1:{port}/v1"), rx)
}

fn completion(text: &str) -> String {
    serde_json::json!({"model": "served-model", "choices": [{"message": {"role": "assistant", "content": text}, "finish_reason": "stop"}]})
        .to_string()
}

fn sample(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("egoactor-cli-act-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    image::RgbImage::from_fn(848, 480, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, 90])
    })
    .save(dir.join("f.png"))
    .unwrap();
    let p = dir.join("sample.json");
    std::fs::write(
        &p,
        r#"{"instruction":"Say hi to the boy","recent":[{"image":"f.png","t":0,"actions":null}]}"#,
    )
    .unwrap();
    p
}

fn act(sample: &Path, url: &str, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args([
            "act",
            "--sample",
            sample.to_str().unwrap(),
            "--endpoint",
            url,
            "--model",
            "egoactor-4b",
        ])
        .args(extra)
        .env("EGO_TEST_API_KEY", "sk-cli")
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8(b.to_vec()).unwrap()
}

#[test]
fn prints_canonical_actions() {
    let (url, rx) = serve(vec![(
        200,
        completion("turn left 30deg; Say hi to the boy."),
    )]);
    let o = act(
        &sample("text"),
        &url,
        &["--api-key-env", "EGO_TEST_API_KEY"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        text(&o.stdout),
        "Turn left 30.0 degrees\nSay hi to the boy\n"
    );
    let (auth, body) = rx.recv().unwrap();
    assert_eq!(auth.as_deref(), Some("Bearer sk-cli"));
    assert_eq!(body["model"], "egoactor-4b");
    assert_eq!(body["temperature"], 0.2);
    let parts = body["messages"][0]["content"].as_array().unwrap();
    assert_eq!(parts.iter().filter(|p| p["type"] == "image_url").count(), 1);
}

#[test]
fn json_prints_the_whole_decision() {
    let (url, _rx) = serve(vec![(200, completion("Move forward 0.5 meters"))]);
    let o = act(&sample("json"), &url, &["--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["model"], "served-model");
    assert_eq!(v["raw"], "Move forward 0.5 meters");
    assert_eq!(v["actions"][0]["type"], "move");
    assert_eq!(v["actions"][0]["text"], "Move forward 0.50 meters");
    assert!(v["parse_error"].is_null());
    assert_eq!(v["attempts"], 1);
    for k in ["build_ms", "model_ms", "parse_ms", "total_ms"] {
        assert!(v["timings"][k].is_number(), "{k}");
    }
}

#[test]
fn unparsable_answer_exits_2_with_the_raw_text() {
    let (url, _rx) = serve(vec![
        (200, completion("Turn left")),
        (200, completion("Turn left")),
    ]);
    let s = sample("parse");
    let o = act(&s, &url, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("\"Turn left\""),
        "{}",
        text(&o.stderr)
    );
    let o = act(&s, &url, &["--json"]);
    assert_eq!(o.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["parse_error"].as_str().unwrap().contains("Turn left"));
}

#[test]
fn server_errors_exit_3() {
    let (url, _rx) = serve(vec![(404, "no such model".into())]);
    let o = act(&sample("404"), &url, &[]);
    assert_eq!(o.status.code(), Some(3));
    assert!(
        text(&o.stderr).contains("HTTP 404") && text(&o.stderr).contains("no such model"),
        "{}",
        text(&o.stderr)
    );
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let o = act(
        &sample("refused"),
        &format!("http://127.0.0.1:{port}/v1"),
        &["--retries", "0"],
    );
    assert_eq!(o.status.code(), Some(3));
    assert!(
        text(&o.stderr).contains("cannot reach"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn bad_input_exits_1_before_sending() {
    let (url, rx) = serve(vec![(200, completion("x"))]);
    let p = sample("bad").with_file_name("broken.json");
    std::fs::write(
        &p,
        r#"{"instruction":"x","recent":[{"image":"nope.png","t":0,"actions":null}]}"#,
    )
    .unwrap();
    let o = act(&p, &url, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("nope.png"));
    assert!(rx.recv_timeout(Duration::from_millis(100)).is_err());
    let o = act(&sample("badurl"), "localhost:8000", &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("http://"), "{}", text(&o.stderr));
}

#[test]
fn regression_options_out_of_range_are_usage_errors_not_panics() {
    // `--timeout 1e19` became a Duration that overflowed `Instant + Duration`: a panic.
    let s = sample("ranges");
    for (option, value) in [
        ("--timeout", "1e19"),
        ("--timeout", "0"),
        ("--timeout", "NaN"),
        ("--connect-timeout", "1e19"),
        ("--temperature", "3"),
        ("--retries", "1000000"),
        ("--max-tokens", "0"),
    ] {
        let o = act(&s, "http://127.0.0.1:9/v1", &[option, value]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{option} {value}: {}",
            text(&o.stderr)
        );
        let e = text(&o.stderr);
        assert!(
            e.contains(option) && !e.contains("panicked"),
            "{option} {value}: {e}"
        );
    }
}

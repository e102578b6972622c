//! The HTTP backend against local servers inside the test: the request is
//! checked field by field, and bad servers (hanging, closing, 4xx, 5xx,
//! no text) give clear errors within the time budget.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::Read;
use std::net::TcpListener;
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

use base64::Engine as _;
use ego_context::{EpisodeMemory, Sample};
use ego_policy::{Error, HttpConfig, HttpPolicy, Policy};
use image::{Rgb, RgbImage};

struct Got {
    method: String,
    url: String,
    headers: Vec<(String, String)>,
    body: String,
}

impl Got {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

enum Reply {
    Answer(u16, String),
    Bytes(u16, Vec<u8>),
    Hang(Duration),
    /// A status with `Retry-After: seconds`.
    Busy(u16, u64),
}

/// Serves one reply per request, in order, then stops. Returns the base URL
/// and a channel of what each request carried.
fn serve(replies: Vec<Reply>) -> (String, mpsc::Receiver<Got>) {
    let server = tiny_http::Server::http("127.0.0.1:0").unwrap();
    let port = server.server_addr().to_ip().unwrap().port();
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        for reply in replies {
            let Ok(Some(mut req)) = server.recv_timeout(Duration::from_secs(20)) else {
                return;
            };
            // Frames are binary: the body as text, lossily.
            let mut bytes = Vec::new();
            req.as_reader().read_to_end(&mut bytes).unwrap();
            let body = String::from_utf8_lossy(&bytes).into_owned();
            let headers = req
                .headers()
                .iter()
                .map(|h| (h.field.to_string(), h.value.to_string()))
                .collect();
            let _ = tx.send(Got {
                method: req.method().to_string(),
                url: req.url().to_string(),
                headers,
                body,
            });
            match reply {
                Reply::Answer(status, text) => {
                    let ct =
                        tiny_http::Header::from_bytes("Content-Type", "application/json").unwrap();
                    let _ = req.respond(
                        tiny_http::Response::from_string(text)
                            .with_status_code(status)
                            .with_header(ct),
                    );
                }
                Reply::Bytes(status, bytes) => {
                    let _ =
                        req.respond(tiny_http::Response::from_data(bytes).with_status_code(status));
                }
                Reply::Busy(status, s) => {
                    let h = tiny_http::Header::from_bytes("Retry-After", s.to_string()).unwrap();
                    let _ = req.respond(
                        tiny_http::Response::from_string("busy")
                            .with_status_code(status)
                            .with_header(h),
                    );
                }
                Reply::Hang(d) => {
                    thread::sleep(d);
                    drop(req);
                }
            }
        }
    });
    (format!("http://127.0.0.1:{port}/v1"), rx)
}

fn completion(text: &str) -> String {
    serde_json::json!({
        "id": "cmpl-1", "object": "chat.completion", "model": "egoactor-served",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": 1000, "completion_tokens": 12, "total_tokens": 1012}
    })
    .to_string()
}

fn frame(i: u32) -> RgbImage {
    RgbImage::from_fn(640, 480, |x, y| {
        Rgb([
            ((x + 3 * i) % 256) as u8,
            ((2 * y + i) % 256) as u8,
            (((x / 16 + y / 16) % 2) * 200) as u8,
        ])
    })
}

fn sample(frames: u32) -> Sample {
    let mut m = EpisodeMemory::new("Approach the person with a grey sweater");
    for i in 0..frames {
        m.push_frame(f64::from(i) * 0.5, frame(i)).unwrap();
        m.sample().unwrap();
        m.record_action_text(format!("Turn left {}.0 degrees", 10 + i))
            .unwrap();
    }
    m.sample().unwrap()
}

fn config(url: &str) -> HttpConfig {
    HttpConfig {
        api_key_env: None,
        backoff: Duration::from_millis(20),
        timeout: Duration::from_secs(10),
        ..HttpConfig::new(url, "egoactor-8b")
    }
}

fn jpeg_size(url: &str) -> (u32, u32) {
    let b64 = url
        .strip_prefix("data:image/jpeg;base64,")
        .expect("a JPEG data: URL");
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg).unwrap();
    (img.width(), img.height())
}

#[test]
fn request_is_well_formed_field_by_field() {
    let (url, rx) = serve(vec![Reply::Answer(
        200,
        completion("Turn left 30 degrees; move forward 0.5 m"),
    )]);
    let mut policy = HttpPolicy::new(config(&url))
        .unwrap()
        .with_api_key(Some("sk-test".into()));
    let d = policy.decide(&sample(14)).unwrap();

    let got = rx.recv().unwrap();
    assert_eq!(got.method, "POST");
    assert_eq!(got.url, "/v1/chat/completions");
    assert_eq!(got.header("Content-Type"), Some("application/json"));
    assert_eq!(got.header("Authorization"), Some("Bearer sk-test"));
    let body: serde_json::Value = serde_json::from_str(&got.body).unwrap();
    let obj = body.as_object().unwrap();
    let mut keys: Vec<_> = obj.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["max_tokens", "messages", "model", "temperature"]);
    assert_eq!(body["model"], "egoactor-8b");
    assert_eq!(body["temperature"], 0.2);
    assert_eq!(body["max_tokens"], 128);
    let messages = body["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 1);
    assert_eq!(messages[0]["role"], "user");
    let parts = messages[0]["content"].as_array().unwrap();
    let mut sizes = Vec::new();
    let mut text = String::new();
    for p in parts {
        match p["type"].as_str().unwrap() {
            "text" => {
                assert_eq!(p.as_object().unwrap().len(), 2);
                text.push_str(p["text"].as_str().unwrap());
            }
            "image_url" => {
                assert_eq!(p["image_url"].as_object().unwrap().len(), 1);
                sizes.push(jpeg_size(p["image_url"]["url"].as_str().unwrap()));
                text.push_str("<image>");
            }
            other => panic!("unexpected part type {other}"),
        }
    }
    assert_eq!(sizes.len(), 13);
    assert!(sizes[..10].iter().all(|&s| s == (320, 240)), "{sizes:?}");
    assert!(sizes[10..].iter().all(|&s| s == (640, 480)), "{sizes:?}");
    assert!(text.starts_with("You are a Vision Language Model"));
    assert!(text.contains("Your task is:\nApproach the person with a grey sweater\n"));
    assert!(text.contains("<image>\nNext action:\nTurn left 21.0 degrees\n\n<image>\nNext action:\nTurn left 22.0 degrees\n\n<image>\nNext action:"));
    assert!(text.ends_with("<image>\nNext action:"));

    assert_eq!(d.model, "egoactor-served");
    assert_eq!(d.raw, "Turn left 30 degrees; move forward 0.5 m");
    assert_eq!(
        ego_action::print(d.actions().unwrap()),
        "Turn left 30.0 degrees; Move forward 0.50 meters"
    );
    assert_eq!(d.attempts, 1);
    assert!(d.timings.model > Duration::ZERO);
}

#[test]
fn first_step_with_one_image_is_well_formed() {
    let (url, rx) = serve(vec![Reply::Answer(200, completion("Stop and no action"))]);
    let d = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(1))
        .unwrap();
    let body: serde_json::Value = serde_json::from_str(&rx.recv().unwrap().body).unwrap();
    let parts = body["messages"][0]["content"].as_array().unwrap();
    assert_eq!(parts.iter().filter(|p| p["type"] == "image_url").count(), 1);
    assert_eq!(
        rx.recv_timeout(Duration::from_millis(50))
            .ok()
            .map(|g| g.url),
        None
    );
    assert_eq!(d.actions().unwrap()[0].to_string(), "Stop and no action");
}

#[test]
fn retries_a_500_then_succeeds() {
    let (url, rx) = serve(vec![
        Reply::Answer(500, "overloaded".into()),
        Reply::Answer(200, completion("Look up 10 degrees")),
    ]);
    let d = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(2))
        .unwrap();
    assert_eq!(d.attempts, 2);
    assert_eq!(d.actions().unwrap()[0].to_string(), "Look up 10.0 degrees");
    assert_eq!(rx.try_iter().count(), 2);
}

#[test]
fn gives_up_after_the_retries_on_5xx() {
    let (url, rx) = serve((0..3).map(|_| Reply::Answer(503, "busy".into())).collect());
    let e = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::Status {
                status: 503,
                attempts: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("busy"));
    assert_eq!(rx.try_iter().count(), 3);
}

#[test]
fn a_server_that_says_when_to_come_back_is_waited_for() {
    for status in [503, 429] {
        let (url, rx) = serve(vec![
            Reply::Busy(status, 1),
            Reply::Answer(200, completion("Look up 10 degrees")),
        ]);
        let t0 = std::time::Instant::now();
        let d = HttpPolicy::new(config(&url))
            .unwrap()
            .decide(&sample(1))
            .unwrap();
        assert_eq!(d.attempts, 2, "{status}");
        assert!(
            t0.elapsed() >= Duration::from_secs(1),
            "{status}: {:?}",
            t0.elapsed()
        );
        assert_eq!(rx.try_iter().count(), 2);
    }
}

#[test]
fn a_wait_past_the_budget_ends_the_decision_at_once() {
    let (url, rx) = serve(vec![
        Reply::Busy(503, 120),
        Reply::Answer(200, completion("x")),
    ]);
    let t0 = std::time::Instant::now();
    let e = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::Status {
                status: 503,
                attempts: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert_eq!(rx.try_iter().count(), 1);
}

#[test]
fn never_retries_a_4xx() {
    let (url, rx) = serve(vec![
        Reply::Answer(400, r#"{"error":"bad model"}"#.into()),
        Reply::Answer(200, completion("x")),
    ]);
    let e = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::Status {
                status: 400,
                attempts: 1,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("bad model"), "{e}");
    thread::sleep(Duration::from_millis(100));
    assert_eq!(rx.try_iter().count(), 1);
}

#[test]
fn answer_without_text_is_a_clear_error() {
    let body =
        r#"{"choices":[{"message":{"role":"assistant","content":null},"finish_reason":"length"}]}"#;
    let (url, _rx) = serve(vec![Reply::Answer(200, body.into())]);
    let e = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    assert!(matches!(e, Error::NoText { .. }), "{e}");
    assert!(e.to_string().contains("finish_reason: length"), "{e}");
}

#[test]
fn unparsable_answer_is_returned_not_hidden() {
    let (url, _rx) = serve(vec![Reply::Answer(200, completion("Turn left"))]);
    let d = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&sample(1))
        .unwrap();
    assert_eq!(d.raw, "Turn left");
    assert!(matches!(d.actions(), Err(Error::Parse { .. })));
}

#[test]
fn hanging_server_times_out_within_the_budget() {
    let (url, _rx) = serve(vec![Reply::Hang(Duration::from_secs(5))]);
    let cfg = HttpConfig {
        timeout: Duration::from_millis(500),
        ..config(&url)
    };
    let start = Instant::now();
    let e = HttpPolicy::new(cfg)
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    let took = start.elapsed();
    assert!(matches!(e, Error::Timeout { attempts: 1, .. }), "{e}");
    assert!(took < Duration::from_secs(2), "took {took:?}");
}

#[test]
fn closed_connections_are_retried_then_reported() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        for _ in 0..3 {
            let Ok((mut s, _)) = listener.accept() else {
                return;
            };
            let mut buf = [0u8; 512];
            let _ = s.read(&mut buf);
            drop(s); // close without answering
            let _ = tx.send(());
        }
    });
    let e = HttpPolicy::new(config(&format!("http://127.0.0.1:{port}/v1")))
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    assert!(matches!(e, Error::Connect { attempts: 3, .. }), "{e}");
    for _ in 0..3 {
        rx.recv_timeout(Duration::from_secs(5)).unwrap();
    }
}

#[test]
fn refused_connection_is_a_connect_error() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let cfg = HttpConfig {
        retries: 1,
        ..config(&format!("http://127.0.0.1:{port}/v1"))
    };
    let e = HttpPolicy::new(cfg)
        .unwrap()
        .decide(&sample(1))
        .unwrap_err();
    assert!(matches!(e, Error::Connect { attempts: 2, .. }), "{e}");
    assert!(e.to_string().contains(&format!("127.0.0.1:{port}")), "{e}");
}

#[test]
fn missing_image_fails_before_any_request() {
    let (url, rx) = serve(vec![Reply::Answer(200, completion("x"))]);
    let s = Sample::from_json(
        r#"{"instruction":"x","recent":[{"image":"missing.jpg","t":0,"actions":null}]}"#,
    )
    .unwrap()
    .with_base_dir("/nonexistent");
    let e = HttpPolicy::new(config(&url))
        .unwrap()
        .decide(&s)
        .unwrap_err();
    assert!(
        matches!(e, Error::Context(ego_context::Error::Io { .. })),
        "{e}"
    );
    thread::sleep(Duration::from_millis(50));
    assert_eq!(rx.try_iter().count(), 0);
}

#[test]
fn an_episode_sends_one_derived_seed_per_step_and_a_one_off_request_none() {
    use ego_policy::Policy;
    let answers = (0..5)
        .map(|_| Reply::Answer(200, completion("Stop and no action")))
        .collect();
    let (url, rx) = serve(answers);
    let mut p = HttpPolicy::new(config(&url)).unwrap();
    let seed_of = |rx: &mpsc::Receiver<Got>| {
        let g = rx.recv().unwrap();
        let body: serde_json::Value = serde_json::from_str(&g.body).unwrap();
        body.get("seed").and_then(serde_json::Value::as_u64)
    };
    p.decide(&sample(1)).unwrap();
    assert_eq!(
        seed_of(&rx),
        None,
        "no episode, no seed: the server decides"
    );
    p.begin_episode(9);
    p.decide(&sample(1)).unwrap();
    p.decide(&sample(2)).unwrap();
    let (a, b) = (seed_of(&rx).unwrap(), seed_of(&rx).unwrap());
    assert_ne!(a, b, "each step has its own seed");
    p.begin_episode(9);
    p.decide(&sample(1)).unwrap();
    assert_eq!(
        seed_of(&rx),
        Some(a),
        "a rerun of the episode repeats its seeds"
    );
}

#[test]
fn a_well_formed_answer_that_cannot_be_read_is_said_as_it_is_and_not_retried() {
    // Regression: a 200 over the size limit or not UTF-8 was "cannot reach ... after 3 attempts".
    let cases = [
        (b"{\"choices\": \"\xff\xfe\"}".to_vec(), "not UTF-8"),
        (vec![b' '; (16 << 20) + 10], "longer than the limit"),
    ];
    for (body, said) in cases {
        let (url, rx) = serve(vec![
            Reply::Bytes(200, body),
            Reply::Answer(200, completion("Stop and no action")),
        ]);
        let e = HttpPolicy::new(config(&url))
            .unwrap()
            .decide(&sample(1))
            .unwrap_err();
        assert!(matches!(e, Error::BadResponse { .. }), "{e}");
        assert!(e.to_string().contains(said), "{e}");
        rx.recv().unwrap();
        assert!(
            rx.recv_timeout(Duration::from_millis(300)).is_err(),
            "a well-formed answer was retried"
        );
    }
}

/// An episode's first frame, for a session policy.
fn first_step() -> ego_policy::FrameStep {
    ego_policy::FrameStep {
        instruction: "Find the door".into(),
        index: 0,
        t: 0.0,
        image: ego_policy::CameraImage::Pixels(std::sync::Arc::new(frame(0))),
        executed: None,
    }
}

#[test]
fn regression_a_session_id_that_is_not_one_plain_path_segment_is_refused() {
    // The id goes into the step URLs as it is: `../x` sent the frame to another path.
    for id in ["../chat", "a/b", "x?y=1", "s p", "s#1", ""] {
        let (url, rx) = serve(vec![Reply::Answer(
            201,
            serde_json::json!({"id": id, "expires_in": 300}).to_string(),
        )]);
        let mut policy = ego_policy::SessionPolicy::new(config(&url)).unwrap();
        let e = policy.decide_frame(&first_step()).unwrap_err().to_string();
        assert!(e.contains("session `id`"), "{id:?}: {e}");
        let got: Vec<Got> = rx.try_iter().collect();
        assert_eq!(got.len(), 1, "{id:?}: only the open was sent");
        assert_eq!(got[0].method, "POST");
    }
}

#[test]
fn regression_an_answer_for_another_frame_is_refused_and_the_frame_index_is_sent() {
    // A server answering for a context other than the one sent (a frame counted twice)
    // must not move the robot.
    let (url, rx) = serve(vec![
        Reply::Answer(
            201,
            serde_json::json!({"id": "sess-1", "expires_in": 300}).to_string(),
        ),
        Reply::Answer(
            200,
            serde_json::json!({"step": 1, "frame": 1, "text": "Move forward 1 m"}).to_string(),
        ),
    ]);
    let mut policy = ego_policy::SessionPolicy::new(config(&url)).unwrap();
    let e = policy.decide_frame(&first_step()).unwrap_err().to_string();
    assert!(e.contains("for frame Some(1) of the session, not 0"), "{e}");
    let got: Vec<Got> = rx.try_iter().collect();
    assert_eq!(
        got[1].header("X-Frame-Index"),
        Some("0"),
        "{:?}",
        got[1].headers
    );
}

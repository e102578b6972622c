//! `--policy session` against a real `egoactor serve` (tiny fixture): the session
//! client decides as the stateless HTTP client does from the same frames and actions,
//! sends a camera's JPEG untouched, sends far fewer bytes, and reopens a session the
//! server lost (a restart) with the frames the selection rule still needs (the older
//! ones as their history images).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::Cursor;
use std::sync::Arc;

use ego_context::{EpisodeMemory, Prompt};
use ego_policy::{CameraImage, FrameStep, HttpConfig, HttpPolicy, Policy, SessionPolicy};

mod support;
use support::serve::Server;

const INSTRUCTION: &str = "Walk to the red door and say hi";
const EXECUTED: &[&str] = &[
    "Move forward 0.30 meters",
    "Turn left 15.0 degrees",
    "",
    "Move forward 0.25 meters; Look down 10.0 degrees",
];

fn pixels(k: u64) -> image::RgbImage {
    image::RgbImage::from_fn(320, 240, |x, y| {
        let k = k as u32;
        image::Rgb([
            ((x * 3 + k * 17) % 256) as u8,
            ((y * 2 + k * 29) % 256) as u8,
            (((x ^ y) + k * 7) % 256) as u8,
        ])
    })
}

fn jpeg(img: &image::RgbImage) -> Arc<[u8]> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Jpeg).unwrap();
    out.into_inner().into()
}

/// A decision's text, or "(no text)" for an answer without any (the tiny random model
/// writes some); every other failure fails the test.
fn said(d: ego_policy::Result<ego_policy::Decision>) -> String {
    match d {
        Ok(d) => d.raw,
        Err(ego_policy::Error::NoText { .. }) => "(no text)".into(),
        Err(e) => panic!("{e}"),
    }
}

fn config(server: &Server) -> HttpConfig {
    HttpConfig {
        temperature: 0.0,
        max_tokens: 6,
        api_key_env: None,
        ..HttpConfig::new(server.url.clone(), "tiny")
    }
}

/// A loopback address no server listens on yet, for one that restarts on it.
fn free_addr() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("127.0.0.1:{port}")
}

/// One step of both clients from frame `k`: even frames are a simulator's pixels, odd
/// ones a camera's JPEG (the stateless client then sees its decoding, as the agent's
/// memory does). Returns (stateless text, session text, stateless body bytes).
fn step_both(
    k: u64,
    memory: &mut EpisodeMemory,
    http: &mut HttpPolicy,
    session: &mut SessionPolicy,
) -> (String, String, usize) {
    let executed = (k > 0).then(|| EXECUTED[(k as usize - 1) % EXECUTED.len()].to_string());
    let img = pixels(k);
    let image = if k % 2 == 1 {
        let bytes = jpeg(&img);
        let decoded = image::load_from_memory(&bytes).unwrap().to_rgb8();
        (CameraImage::Jpeg(bytes), decoded)
    } else {
        (CameraImage::Pixels(Arc::new(img.clone())), img)
    };
    let t = k as f64 * 1.5;
    if let Some(e) = &executed {
        memory.record_action_text(e.clone()).unwrap();
    }
    memory.push_frame(t, image.1).unwrap();
    let sample = memory.sample().unwrap();
    let body = Prompt::default()
        .render_openai(
            &sample,
            &ego_context::ImageOptions::default(),
            &ego_context::ChatOptions::new("tiny"),
        )
        .unwrap()
        .to_json()
        .unwrap()
        .len();
    let stateless = said(http.decide(&sample));
    let step = FrameStep {
        instruction: INSTRUCTION.into(),
        index: k,
        t,
        image: image.0,
        executed,
    };
    let stateful = said(session.decide_frame(&step));
    (stateless, stateful, body)
}

#[test]
fn the_session_policy_decides_as_the_http_policy_over_15_steps() {
    let server = Server::start(&[]);
    let mut http = HttpPolicy::new(config(&server)).unwrap();
    let mut session = SessionPolicy::new(config(&server)).unwrap();
    http.begin_episode(3);
    session.begin_episode(3);
    assert!(session.wants_frames() && !http.wants_frames());
    let mut memory = EpisodeMemory::new(INSTRUCTION);
    let mut stateless_bytes = 0;
    let mut before = 0;
    for k in 0..15 {
        let (a, b, body) = step_both(k, &mut memory, &mut http, &mut session);
        assert_eq!(a, b, "step {k}");
        stateless_bytes += body;
        eprintln!(
            "step {k}: stateless {body} bytes, session {} bytes",
            session.bytes_sent() - before
        );
        before = session.bytes_sent();
    }
    eprintln!(
        "15 steps: stateless {stateless_bytes} bytes, session {} bytes",
        session.bytes_sent()
    );
    assert!(session.bytes_sent() * 2 < stateless_bytes as u64);
    let id = session.session_id().unwrap().to_string();
    drop(session);
    // Dropping the policy closed its session on the server.
    let (status, _, _) = server.raw(
        format!("GET /v1/egoacting/sessions/{id} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            .as_bytes(),
    );
    assert_eq!(status, 404);
}

#[test]
fn a_session_lost_in_a_server_restart_is_reopened_with_the_kept_frames() {
    let addr = free_addr();
    let first = Server::start_on(&addr, &[]);
    let mut http = HttpPolicy::new(config(&first)).unwrap();
    let mut session = SessionPolicy::new(config(&first)).unwrap();
    session.begin_episode(1);
    let mut memory = EpisodeMemory::new(INSTRUCTION);
    for k in 0..8 {
        let (a, b, _) = step_both(k, &mut memory, &mut http, &mut session);
        assert_eq!(a, b, "step {k}");
    }
    // Frames older than the recent window are kept as their history images only.
    let (whole, history, _) = session.kept_frames();
    assert_eq!((whole, history), (3, 5));
    let lost = session.session_id().unwrap().to_string();
    drop(first);
    let second = Server::start_on(&addr, &[]);
    for k in 8..12 {
        let (a, b, _) = step_both(k, &mut memory, &mut http, &mut session);
        assert_eq!(a, b, "step {k}, after the restart");
    }
    let id = session.session_id().unwrap().to_string();
    assert_ne!(id, lost);
    assert_eq!(session.kept_frames().0, 3);
    assert_eq!(session.kept_frames().1, 9);
    let (status, _, body) = second.raw(
        format!("GET /v1/egoacting/sessions/{id} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            .as_bytes(),
    );
    assert_eq!(status, 200, "{body}");
    let state: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(state["frames"], 12, "{state}");
    assert_eq!(
        state["steps"], 4,
        "only the decided steps count as steps: {state}"
    );
}

#[test]
fn regression_a_reopen_that_fails_midway_leaves_no_session_behind() {
    // The half-filled session stayed the client's: the next step's X-Frame-Index
    // matched what it held, and it decided on a context missing frames.
    let addr = free_addr();
    let first = Server::start_on(&addr, &[]);
    let mut session = SessionPolicy::new(config(&first)).unwrap();
    session.begin_episode(1);
    let mut http = HttpPolicy::new(config(&first)).unwrap();
    let mut memory = EpisodeMemory::new(INSTRUCTION);
    for k in 0..8 {
        step_both(k, &mut memory, &mut http, &mut session);
    }
    drop(first);
    // Room for 4 frames of one session, and for one session.
    let second = Server::start_on(&addr, &["--max-session-frames", "4", "--max-sessions", "1"]);
    for k in 8..10 {
        let step = FrameStep {
            instruction: INSTRUCTION.into(),
            index: k,
            t: k as f64 * 1.5,
            image: CameraImage::Pixels(Arc::new(pixels(k))),
            executed: Some(String::new()),
        };
        let e = session.decide_frame(&step).unwrap_err().to_string();
        // Each time the 5th frame is refused; never "sessions are open" (a leaked one).
        assert!(
            e.contains("413") && !e.contains("max-sessions"),
            "step {k}: {e}"
        );
        assert_eq!(session.session_id(), None, "step {k}");
    }
    drop(second);
}

#[test]
fn act_decides_one_sample_through_a_session_and_closes_it() {
    // One session at most: a second `act` finds room only if the first closed its own.
    let server = Server::start(&["--max-sessions", "1"]);
    let dir = tempfile::tempdir().unwrap();
    for k in 0..5u64 {
        pixels(k)
            .save(dir.path().join(format!("f{k}.png")))
            .unwrap();
    }
    let sample = serde_json::json!({
        "instruction": INSTRUCTION,
        "history": [{"image": "f0.png", "t": 0.0}, {"image": "f1.png", "t": 1.5}],
        "recent": [
            {"image": "f2.png", "t": 3.0, "actions": "Move forward 0.30 meters"},
            {"image": "f3.png", "t": 4.5, "actions": "Turn left 15.0 degrees"},
            {"image": "f4.png", "t": 6.0, "actions": null},
        ],
    });
    let path = dir.path().join("sample.json");
    std::fs::write(&path, sample.to_string()).unwrap();
    for _ in 0..2 {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_egoactor"))
            .args([
                "act",
                "--session",
                "--json",
                "--temperature",
                "0",
                "--sample",
            ])
            .arg(&path)
            .args(["--endpoint", &server.url, "--model", "tiny"])
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        let stderr = String::from_utf8_lossy(&o.stderr);
        // 0 when the tiny model's text parses, 2 when it does not (the decision is printed
        // either way); 3 would be a transport failure or a refusal.
        assert!(matches!(o.status.code(), Some(0 | 2)), "{stderr}");
        let decision: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(decision["model"], "tiny", "{decision}");
    }
}

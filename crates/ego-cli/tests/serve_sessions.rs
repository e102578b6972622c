//! EgoActing sessions on a real `egoactor serve` (tiny fixture): a session step decides
//! as the stateless chat request built from the same frames and actions does, sends
//! each frame once, and refuses bad steps without touching the session.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::fmt::Write as _;
use std::io::Cursor;

use ego_context::{ChatOptions, EpisodeMemory, ImageOptions, Prompt};
use serde_json::{Value, json};

mod support;
use support::serve::Server;

/// Executed actions after each step, the same on both paths.
const EXECUTED: &[&str] = &[
    "Move forward 0.30 meters",
    "Turn left 15.0 degrees",
    "Move forward 0.25 meters; Look down 10.0 degrees",
    "",
    "Left sidewalk 0.20 meters",
];

fn frame_png(k: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(320, 240, |x, y| {
        image::Rgb([
            ((x * 3 + k * 17) % 256) as u8,
            ((y * 2 + k * 29) % 256) as u8,
            (((x ^ y) + k * 7) % 256) as u8,
        ])
    });
    let mut png = Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png).unwrap();
    png.into_inner()
}

fn percent(text: &str) -> String {
    text.bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() || b == b'.' {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect()
}

fn http(
    server: &Server,
    method: &str,
    path: &str,
    headers: &[(&str, String)],
    body: &[u8],
) -> (u16, Value) {
    let mut request = format!(
        "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        write!(request, "{k}: {v}\r\n").unwrap();
    }
    request.push_str("\r\n");
    let mut bytes = request.into_bytes();
    bytes.extend_from_slice(body);
    let (status, _, body) = server.raw(&bytes);
    let v = serde_json::from_str(&body).unwrap_or(Value::Null);
    (status, v)
}

fn open(server: &Server, instruction: &str) -> String {
    open_answer(server, instruction)["id"]
        .as_str()
        .unwrap()
        .to_string()
}

/// Opens a greedy session and returns the server's whole answer (201).
fn open_answer(server: &Server, instruction: &str) -> Value {
    let body = json!({"instruction": instruction, "options": {"temperature": 0, "max_tokens": 6}});
    let (status, v) = http(
        server,
        "POST",
        "/v1/egoacting/sessions",
        &[("Content-Type", "application/json".into())],
        body.to_string().as_bytes(),
    );
    assert_eq!(status, 201, "{v}");
    v
}

/// `GET` a session's state: (status, body).
fn state(server: &Server, id: &str) -> (u16, Value) {
    http(
        server,
        "GET",
        &format!("/v1/egoacting/sessions/{id}"),
        &[],
        b"",
    )
}

/// `DELETE` a session: (status, body).
fn close(server: &Server, id: &str) -> (u16, Value) {
    http(
        server,
        "DELETE",
        &format!("/v1/egoacting/sessions/{id}"),
        &[],
        b"",
    )
}

fn step(server: &Server, id: &str, png: &[u8], t: f64, executed: Option<&str>) -> (u16, Value) {
    let frame = Frame {
        body: png,
        content_type: "image/png",
        t,
        executed,
        role: None,
    };
    post(server, id, "steps", &frame)
}

/// One frame as a step or frame request carries it.
struct Frame<'a> {
    body: &'a [u8],
    content_type: &'a str,
    t: f64,
    executed: Option<&'a str>,
    /// `X-Frame-Role`.
    role: Option<&'a str>,
}

/// Posts `frame` to `…/{id}/{route}` (`steps` or `frames`).
fn post(server: &Server, id: &str, route: &str, frame: &Frame<'_>) -> (u16, Value) {
    let mut headers = vec![
        ("Content-Type", frame.content_type.to_string()),
        ("X-Frame-Time", frame.t.to_string()),
    ];
    if let Some(e) = frame.executed {
        headers.push(("X-Executed-Actions", percent(e)));
    }
    if let Some(r) = frame.role {
        headers.push(("X-Frame-Role", r.to_string()));
    }
    http(
        server,
        "POST",
        &format!("/v1/egoacting/sessions/{id}/{route}"),
        &headers,
        frame.body,
    )
}

#[test]
fn a_session_decides_as_the_stateless_requests_over_15_steps() {
    let server = Server::start(&[]);
    let instruction = "Walk to the red door and say hi";
    let id = open(&server, instruction);
    let mut memory = EpisodeMemory::new(instruction);
    let prompt = Prompt::default();
    let chat = ChatOptions {
        temperature: 0.0,
        max_tokens: 6,
        ..ChatOptions::new("tiny")
    };
    let mut encoded_steady = Vec::new();
    for k in 0..15u32 {
        let png = frame_png(k);
        let t = f64::from(k) * 1.5;
        let executed = (k > 0).then(|| EXECUTED[(k as usize - 1) % EXECUTED.len()]);
        // Stateless: the client's own memory, and the body `prompt --format openai` makes.
        if let Some(e) = executed {
            memory.record_action_text(e).unwrap();
        }
        let pixels = image::load_from_memory(&png).unwrap().to_rgb8();
        memory.push_frame(t, pixels).unwrap();
        let body = prompt
            .render_openai(&memory.sample().unwrap(), &ImageOptions::default(), &chat)
            .unwrap()
            .to_json()
            .unwrap();
        let (status, _, answer) = server.post(std::str::from_utf8(&body).unwrap());
        assert_eq!(status, 200, "{answer}");
        let stateless: Value = serde_json::from_str(&answer).unwrap();

        let (status, session) = step(&server, &id, &png, t, executed);
        assert_eq!(status, 200, "step {k}: {session}");
        assert_eq!(
            session["usage"]["prompt_tokens"], stateless["usage"]["prompt_tokens"],
            "step {k}"
        );
        assert_eq!(
            session["text"], stateless["choices"][0]["message"]["content"],
            "step {k}"
        );
        assert_eq!(session["frame"], k);
        let images = memory.selection().history.len() + memory.selection().recent.len();
        let v = &session["vision"];
        assert_eq!(
            v["encoded"].as_u64().unwrap() + v["cached"].as_u64().unwrap(),
            images as u64
        );
        eprintln!(
            "step {k}: stateless body {} bytes, session frame {} bytes; vision encoded {} cached {}",
            body.len(),
            png.len(),
            v["encoded"],
            v["cached"]
        );
        if k >= 13 {
            encoded_steady.push(v["encoded"].as_u64().unwrap());
        }
    }
    // In the steady state the vision tower sees the new frame at 480p, the frame that
    // left the recent window, and the history frames the rule newly picks: never all 13.
    assert!(encoded_steady.iter().all(|&e| e < 13), "{encoded_steady:?}");
    let (status, state) = state(&server, &id);
    assert_eq!(status, 200);
    assert_eq!(state["frames"], 15);
    assert_eq!(state["frames_with_pixels"], 3, "{state}");
    let (status, _) = close(&server, &id);
    assert_eq!(status, 204);
    let (status, _) = step(&server, &id, &frame_png(99), 99.0, Some(""));
    assert_eq!(status, 404);
}

/// (what, headers, body, status, a word the refusal names).
type Case = (
    &'static str,
    Vec<(&'static str, String)>,
    Vec<u8>,
    u16,
    &'static str,
);

fn frame_headers(
    content_type: &str,
    time: Option<&str>,
    executed: Option<&str>,
) -> Vec<(&'static str, String)> {
    let mut h = vec![("Content-Type", content_type.to_string())];
    if let Some(t) = time {
        h.push(("X-Frame-Time", t.to_string()));
    }
    if let Some(e) = executed {
        h.push(("X-Executed-Actions", percent(e)));
    }
    h
}

#[test]
fn bad_steps_are_refused_and_leave_the_session_as_it_was() {
    // A frame may decode to one image's share of the prompt's pixels: 2 x 310,000, and
    // room for rounding, 671,000.
    let server = Server::start(&["--max-image-pixels", "310000", "--max-images", "2"]);
    let id = open(&server, "Find the kitchen");
    let (status, first) = step(&server, &id, &frame_png(0), 0.0, None);
    assert_eq!(status, 200, "{first}");
    let big = {
        let img = image::RgbImage::new(1200, 700);
        let mut png = Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png).unwrap();
        png.into_inner()
    };
    let png = |t: &str| frame_headers("image/png", Some(t), None);
    let cases: Vec<Case> = vec![
        (
            "not an image",
            png("1"),
            b"not a png".to_vec(),
            400,
            "frame",
        ),
        (
            "a wrong type",
            frame_headers("text/plain", Some("1"), None),
            frame_png(1),
            415,
            "image/jpeg",
        ),
        (
            "no time",
            frame_headers("image/png", None, None),
            frame_png(1),
            400,
            "X-Frame-Time",
        ),
        (
            "a time of NaN",
            png("NaN"),
            frame_png(1),
            400,
            "X-Frame-Time",
        ),
        (
            "a time before the episode",
            png("-1"),
            frame_png(1),
            400,
            "X-Frame-Time",
        ),
        (
            "actions that are not actions",
            frame_headers("image/png", Some("1"), Some("Turn left")),
            frame_png(1),
            400,
            "X-Executed-Actions",
        ),
        (
            "a frame over --max-image-pixels",
            png("1"),
            big,
            400,
            "--max-image-pixels",
        ),
    ];
    for (what, headers, body, status, named) in &cases {
        let (got, v) = http(
            &server,
            "POST",
            &format!("/v1/egoacting/sessions/{id}/steps"),
            headers,
            body,
        );
        assert_eq!(got, *status, "{what}: {v}");
        assert!(v.to_string().contains(named), "{what}: {v}");
    }
    let (_, state) = state(&server, &id);
    assert_eq!(
        state["frames"], 1,
        "refused steps left the session as it was: {state}"
    );
    assert_eq!(state["steps"], 1);
    let (status, next) = step(
        &server,
        &id,
        &frame_png(1),
        1.5,
        Some("Move forward 0.30 meters"),
    );
    assert_eq!(status, 200, "{next}");
    assert_eq!(next["frame"], 1);
    let (status, v) = step(&server, "sess-nope", &frame_png(1), 1.5, None);
    assert_eq!(status, 404, "{v}");
}

#[test]
fn regression_a_camera_frame_larger_than_the_model_sees_is_scaled_not_refused() {
    // A 1080p frame was held to --max-image-pixels, the limit after the resize to 480p:
    // a 1080p camera failed every step of a session and none of a stateless request.
    let server = Server::start(&[]);
    let id = open(&server, "Find the kitchen");
    let hd = {
        let img = image::RgbImage::from_fn(1920, 1080, |x, y| {
            image::Rgb([(x % 251) as u8, (y % 241) as u8, 90])
        });
        let mut png = Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png).unwrap();
        png.into_inner()
    };
    let (status, v) = step(&server, &id, &hd, 0.0, None);
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["frame"], 0, "{v}");
}

#[test]
fn regression_frames_recorded_without_a_decision_are_compacted() {
    // Only a decided step freed old frames: a session fed through `/frames` kept
    // every full frame, up to --max-session-frames of them.
    let server = Server::start(&[]);
    let id = open(&server, "Find the kitchen");
    for k in 0..30 {
        let (status, v) = http(
            &server,
            "POST",
            &format!("/v1/egoacting/sessions/{id}/frames"),
            &frame_headers(
                "image/png",
                Some(&format!("{}", f64::from(k) * 0.5)),
                (k > 0).then_some("Move forward 0.10 meters"),
            ),
            &frame_png(k),
        );
        assert_eq!(status, 204, "frame {k}: {v}");
    }
    let (_, recorded) = state(&server, &id);
    assert_eq!(recorded["frames"], 30, "{recorded}");
    assert_eq!(
        recorded["frames_with_pixels"], 3,
        "the recent window only: {recorded}"
    );
    // The compacted frames still make the same decision as ever: one step decides.
    let (status, v) = step(
        &server,
        &id,
        &frame_png(30),
        15.0,
        Some("Move forward 0.10 meters"),
    );
    assert_eq!(status, 200, "{v}");
    assert_eq!(v["frame"], 30);
}

#[test]
fn a_step_racing_another_on_one_session_gets_409() {
    let server = Server::start(&[]);
    let id = open(&server, "Find the kitchen");
    // Two steps racing: the first holds the session while its body arrives.
    let mut slow = server.connect(std::time::Duration::from_secs(10));
    std::io::Write::write_all(
        &mut slow,
        format!("POST /v1/egoacting/sessions/{id}/steps HTTP/1.1\r\nHost: x\r\nContent-Type: image/png\r\nX-Frame-Time: 1\r\nContent-Length: 100000\r\n\r\nPNG").as_bytes(),
    )
    .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let (status, v) = step(&server, &id, &frame_png(1), 1.0, None);
    assert_eq!(status, 409, "{v}");
    drop(slow);
    std::thread::sleep(std::time::Duration::from_millis(300));
    let (_, state) = state(&server, &id);
    assert_eq!(state["frames"], 0, "{state}");
    let (status, v) = step(&server, &id, &frame_png(1), 1.0, None);
    assert_eq!(status, 200, "{v}");
}

#[test]
fn idle_sessions_expire_to_410_and_the_count_is_bounded() {
    let server = Server::start(&["--session-ttl", "1", "--max-sessions", "2"]);
    let a = open(&server, "one");
    let _b = open(&server, "two");
    let body = json!({"instruction": "three"}).to_string();
    let (status, v) = http(
        &server,
        "POST",
        "/v1/egoacting/sessions",
        &[("Content-Type", "application/json".into())],
        body.as_bytes(),
    );
    assert_eq!(status, 503, "{v}");
    assert!(v.to_string().contains("--max-sessions"), "{v}");
    std::thread::sleep(std::time::Duration::from_millis(2500));
    let (status, v) = step(&server, &a, &frame_png(0), 0.0, None);
    assert_eq!(status, 410, "{v}");
    assert!(v.to_string().contains("--session-ttl"), "{v}");
    let _c = open(&server, "three, now there is room");
}

#[test]
fn eight_sessions_stepping_at_once_each_see_only_their_frames() {
    let server = Server::start(&["--max-queue", "16"]);
    let ids: Vec<String> = (0..8)
        .map(|i| open(&server, &format!("episode {i}")))
        .collect();
    let run = |i: usize, id: &str| -> Vec<Value> {
        (0..4u32)
            .map(|k| {
                let png = frame_png(k + 100 * i as u32);
                let executed = (k > 0).then_some("Move forward 0.30 meters");
                let (status, v) = step(&server, id, &png, f64::from(k), executed);
                assert_eq!(status, 200, "session {i} step {k}: {v}");
                assert_eq!(v["frame"], k);
                v["text"].clone()
            })
            .collect()
    };
    let together: Vec<Vec<Value>> = std::thread::scope(|scope| {
        let handles: Vec<_> = ids
            .iter()
            .enumerate()
            .map(|(i, id)| scope.spawn(move || run(i, id)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for id in &ids {
        let (_, state) = state(&server, id);
        assert_eq!(state["frames"], 4, "{state}");
    }
    // Each alone, afterwards: the same answers, so no session saw another's frames.
    for (i, id) in ids.iter().enumerate() {
        let (status, _) = close(&server, id);
        assert_eq!(status, 204);
        let alone = open(&server, &format!("episode {i}"));
        assert_eq!(run(i, &alone), together[i], "session {i}");
        close(&server, &alone);
    }
    assert!(server.peak_rss() < 1 << 30);
}

#[test]
fn regression_a_step_sent_again_gets_its_answer_again_and_is_not_added_twice() {
    // A retry after a lost answer committed its frame a second time, and the robot then
    // acted on a context other than the one it had sent.
    let server = Server::start(&[]);
    let id = open(&server, "Find the kitchen");
    let post = |index: u64, t: f64, executed: Option<&str>, k: u32| {
        let mut headers = frame_headers("image/png", Some(&t.to_string()), executed);
        headers.push(("X-Frame-Index", index.to_string()));
        http(
            &server,
            "POST",
            &format!("/v1/egoacting/sessions/{id}/steps"),
            &headers,
            &frame_png(k),
        )
    };
    let (status, first) = post(0, 0.0, None, 0);
    assert_eq!(status, 200, "{first}");
    let (status, again) = post(0, 0.0, None, 0);
    assert_eq!(status, 200, "{again}");
    assert_eq!(again, first, "the same answer, timings and all");
    assert_eq!(state(&server, &id).1["frames"], 1, "added once");
    for (index, why) in [
        (0, "not the frame just answered"),
        (2, "past the next"),
        (u64::MAX, "the largest"),
    ] {
        let (status, v) = post(index, 1.5, Some("Move forward 0.30 meters"), 1);
        assert_eq!(status, 409, "{why}: {v}");
        assert!(v.to_string().contains("the next one is 1"), "{v}");
    }
    let (status, next) = post(1, 1.5, Some("Move forward 0.30 meters"), 1);
    assert_eq!(status, 200, "{next}");
    assert_eq!(next["frame"], 1);
    let (status, v) = http(
        &server,
        "POST",
        &format!("/v1/egoacting/sessions/{id}/steps"),
        &[
            ("Content-Type", "image/png".into()),
            ("X-Frame-Time", "2".into()),
            ("X-Frame-Index", "two".into()),
        ],
        &frame_png(2),
    );
    assert_eq!(status, 400, "{v}");
    assert!(v.to_string().contains("X-Frame-Index"), "{v}");
}

/// Frame `k` at 640x480, so that its history image is a resized copy.
fn large_frame_png(k: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(640, 480, |x, y| {
        image::Rgb([
            ((x * 5 + k * 13) % 256) as u8,
            ((y * 3 + k * 31) % 256) as u8,
            (((x / 3) ^ y) + k * 11) as u8,
        ])
    });
    let mut png = Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png).unwrap();
    png.into_inner()
}

fn post_frame(
    server: &Server,
    id: &str,
    route: &str,
    body: &[u8],
    content_type: &str,
    k: u32,
    role: Option<&str>,
) -> (u16, Value) {
    let frame = Frame {
        body,
        content_type,
        t: f64::from(k),
        executed: (k > 0).then(|| EXECUTED[k as usize % 5]),
        role,
    };
    post(server, id, route, &frame)
}

#[test]
fn a_session_sent_history_images_of_its_older_frames_holds_what_one_sent_whole_frames_does() {
    // How a client reopens a lost session: the frames older than the recent window as
    // the history images it kept of them (`ego_context::history_image`).
    let server = Server::start(&[]);
    let instruction = "Walk to the red door and say hi";
    let first = open_answer(&server, instruction);
    assert_eq!(
        first["history_image"],
        json!({"height": 240, "jpeg_quality": 90})
    );
    let whole = first["id"].as_str().unwrap().to_string();
    let reopened = open(&server, instruction);
    let options = ImageOptions::default();
    for k in 0..8 {
        let png = large_frame_png(k);
        let (status, v) = post_frame(&server, &whole, "frames", &png, "image/png", k, None);
        assert_eq!(status, 204, "{v}");
        let (status, v) = if k < 5 {
            let jpeg = ego_context::history_image(&png, &options).unwrap();
            assert_eq!((jpeg.width(), jpeg.height()), (320, 240));
            post_frame(
                &server,
                &reopened,
                "frames",
                jpeg.jpeg(),
                "image/jpeg",
                k,
                Some("history"),
            )
        } else {
            post_frame(&server, &reopened, "frames", &png, "image/png", k, None)
        };
        assert_eq!(status, 204, "frame {k}: {v}");
    }
    for k in 8..14 {
        let png = large_frame_png(k);
        let (sa, a) = post_frame(&server, &whole, "steps", &png, "image/png", k, None);
        let (sb, b) = post_frame(&server, &reopened, "steps", &png, "image/png", k, None);
        assert_eq!((sa, sb), (200, 200), "step {k}: {a} {b}");
        assert_eq!(a["text"], b["text"], "step {k}");
        let (a, b) = (state(&server, &whole).1, state(&server, &reopened).1);
        assert_eq!(a["bytes_held"], b["bytes_held"], "step {k}: {a} {b}");
        assert_eq!(a["frames_with_pixels"], b["frames_with_pixels"]);
    }
}

#[test]
fn a_history_image_is_refused_as_the_newest_frame_or_when_it_is_not_a_history_jpeg() {
    let server = Server::start(&[]);
    let id = open(&server, "Walk to the red door and say hi");
    let (status, v) = post_frame(
        &server,
        &id,
        "frames",
        &large_frame_png(0),
        "image/png",
        0,
        None,
    );
    assert_eq!(status, 204, "{v}");
    let options = ImageOptions::default();
    // A history image is never the newest frame, is a JPEG, and has the history size.
    let jpeg = ego_context::history_image(&large_frame_png(1), &options).unwrap();
    let (status, v) = post_frame(
        &server,
        &id,
        "steps",
        jpeg.jpeg(),
        "image/jpeg",
        1,
        Some("history"),
    );
    assert_eq!(status, 400, "{v}");
    assert!(v.to_string().contains("X-Frame-Role"), "{v}");
    let png = large_frame_png(1);
    let (status, _) = post_frame(
        &server,
        &id,
        "frames",
        &png,
        "image/png",
        1,
        Some("history"),
    );
    assert_eq!(status, 415);
    let mut big = Cursor::new(Vec::new());
    image::RgbImage::new(640, 480)
        .write_to(&mut big, image::ImageFormat::Jpeg)
        .unwrap();
    let big = big.into_inner();
    let (status, v) = post_frame(
        &server,
        &id,
        "frames",
        &big,
        "image/jpeg",
        1,
        Some("history"),
    );
    assert_eq!(status, 400, "{v}");
    assert!(v.to_string().contains("640x480 history image"), "{v}");
    let (status, _) = post_frame(&server, &id, "frames", &png, "image/png", 1, Some("thumb"));
    assert_eq!(status, 400);
    assert_eq!(
        state(&server, &id).1["frames"],
        1,
        "nothing refused was added"
    );
}

//! The camera against a pyzmq PUB stand-in of the G1 image server.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{Peer, have_python};
use ego_g1::ImageServerCamera;
use ego_runtime::{Camera, SystemClock};

/// A camera on an image-server stand-in sending `image` (id-prefixed) `count` times
/// at `rate` per second; `None` without Python's zmq.
fn camera_on(
    image: &image::RgbImage,
    count: u64,
    rate: u32,
    max_age_s: f64,
) -> Option<(Peer, ImageServerCamera, tempfile::TempDir)> {
    if !have_python("zmq", "g1_camera") {
        return None;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame.jpg");
    image.save(&path).unwrap();
    let (count, rate) = (count.to_string(), rate.to_string());
    let args = [
        "--jpeg",
        path.to_str().unwrap(),
        "--prefix",
        "--count",
        &count,
        "--rate",
        &rate,
    ];
    let peer = Peer::start("g1_image_standin.py", &args);
    let endpoint = format!("tcp://127.0.0.1:{}", peer.port());
    let clock = Arc::new(SystemClock::new());
    let cam = ImageServerCamera::connect(&endpoint, clock, max_age_s, 5.0).unwrap();
    Some((peer, cam, dir))
}

#[test]
fn frames_arrive_with_ids_and_a_silent_server_goes_stale() {
    let image =
        image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([x as u8 * 4, y as u8 * 5, 128]));
    let Some((peer, mut cam, _dir)) = camera_on(&image, 30, 30, 0.3) else {
        return;
    };
    let f = cam.capture().unwrap();
    assert_eq!((f.image.width(), f.image.height()), (64, 48));
    assert!(f.id >= 1000, "the server's frame id: {}", f.id);
    // The server sends 30 frames in 1 s and exits: the camera goes stale.
    let t = Instant::now();
    let err = loop {
        match cam.capture() {
            Ok(_) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => break ego_runtime::error_chain(&e),
        }
        assert!(t.elapsed() < Duration::from_secs(5), "never went stale");
    };
    assert!(err.contains("stale"), "{err}");
    assert!(cam.received() >= 2);
    drop(peer);
}

#[test]
fn regression_frames_queued_while_one_decodes_are_skipped_for_the_newest() {
    // Each queued message was decoded in turn and stamped with the time it was taken
    // out: behind a slow decoder the robot acted on frames seconds old, stamped fresh.
    let image = image::RgbImage::from_fn(1920, 1080, |x, y| {
        image::Rgb([(x / 8) as u8, (y / 5) as u8, ((x + y) / 12) as u8])
    });
    let count: u64 = 300;
    let Some((peer, mut cam, _dir)) = camera_on(&image, count, 1000, 10.0) else {
        return;
    };
    cam.capture().unwrap();
    // Wait until the camera has taken in everything it will.
    let mut last = (cam.received(), Instant::now());
    while last.1.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(100));
        if cam.received() != last.0 {
            last = (cam.received(), Instant::now());
        }
    }
    let f = cam.capture().unwrap();
    assert_eq!(f.id, 1000 + count - 1, "the newest frame");
    assert!(
        cam.received() < count / 2,
        "{} of {count} frames decoded one by one",
        cam.received()
    );
    drop(peer);
}

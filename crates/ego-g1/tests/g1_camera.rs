//! The camera against a pyzmq PUB stand-in of the G1 image server.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{Peer, have_python};
use ego_g1::ImageServerCamera;
use ego_runtime::{Camera, SystemClock};

#[test]
fn frames_arrive_with_ids_and_a_silent_server_goes_stale() {
    if !have_python("zmq", "g1_camera") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame.jpg");
    image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([x as u8 * 4, y as u8 * 5, 128]))
        .save(&path)
        .unwrap();
    let peer = Peer::start(
        "g1_image_standin.py",
        &[
            "--jpeg",
            path.to_str().unwrap(),
            "--prefix",
            "--count",
            "30",
            "--rate",
            "30",
        ],
    );
    let p = peer.port();
    let clock = Arc::new(SystemClock::new());
    let mut cam =
        ImageServerCamera::connect(&format!("tcp://127.0.0.1:{p}"), clock, 0.3, 5.0).unwrap();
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

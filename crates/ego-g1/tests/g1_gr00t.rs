//! The GR00T client against a pyzmq/msgpack/numpy stand-in of the N1.5
//! inference server (`scripts/gr00t_standin.py`), `unitree_g1` data config.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

mod common;

use std::sync::Arc;

use common::{Peer, have_python};
use ego_g1::{
    G1DataConfig, G1Skills, Gr00tClient, Gr00tManipulator, Mute, PresetTable, Recorder,
    RecordingArm,
};
use ego_runtime::{Camera, Frame, ManualClock, Skills};

struct StillCamera(u64);
impl Camera for StillCamera {
    fn capture(&mut self) -> ego_runtime::Result<Frame> {
        self.0 += 1;
        Ok(Frame {
            id: self.0,
            t: 0.0,
            image: Arc::new(image::RgbImage::new(64, 48)),
            jpeg: None,
        })
    }
}

fn server(delay_first: &str) -> Option<(Peer, String)> {
    if !have_python("zmq, msgpack, numpy", "g1_gr00t") {
        return None;
    }
    let peer = Peer::start("gr00t_standin.py", &["--delay-first", delay_first]);
    let ep = format!("tcp://127.0.0.1:{}", peer.port());
    Some((peer, ep))
}

/// A manipulator of `chunks` chunks on a recording arm, asking the server at `ep` (pinged
/// first with `ping`).
fn manipulator(ep: &str, chunks: usize, ping: bool) -> Gr00tManipulator<RecordingArm> {
    let mut client = Gr00tClient::new(ep, 5.0).unwrap();
    if ping {
        client.ping().unwrap();
    }
    let arm = RecordingArm {
        finished: 0,
        state: vec![vec![0.0; 7]; 4],
        chunks: Vec::new(),
    };
    Gr00tManipulator::new(
        client,
        G1DataConfig::default(),
        Box::new(StillCamera(0)),
        arm,
        chunks,
    )
}

#[test]
fn manipulation_sends_the_g1_observation_and_executes_16_row_chunks() {
    let Some((peer, ep)) = server("0") else {
        return;
    };
    let m = manipulator(&ep, 2, true);
    let mut skills = G1Skills::new(
        Arc::new(Recorder::new()),
        Arc::new(ManualClock::new()),
        Box::new(Mute),
        PresetTable::default(),
        0.5,
        ego_g1::Arming::always(),
        ego_runtime::StopHandle::new(),
    )
    .with_manipulator(Box::new(m));
    let o = skills
        .manipulate(&manipulation("Pick up the water bottle"))
        .unwrap();
    assert!(o.success, "{o:?}");
    let log = peer.wait_entries(3);
    assert_eq!(log[0]["endpoint"], "ping");
    for e in &log[1..3] {
        assert_eq!(e["endpoint"], "get_action");
        assert!(e["error"].is_null(), "{e}");
        assert_eq!(e["task"], "Pick up the water bottle");
        assert_eq!(e["video_shape"], serde_json::json!([1, 48, 64, 3]));
    }
}

#[test]
fn chunks_are_checked_and_errors_come_back_as_errors() {
    let Some((_peer, ep)) = server("0.0") else {
        return;
    };
    let mut client = Gr00tClient::new(&ep, 5.0).unwrap();
    let config = G1DataConfig::default();
    let obs = ego_g1::Observation {
        image: image::RgbImage::new(32, 24),
        state: vec![vec![0.1; 7]; 4],
        task: "Grab the red apple".into(),
    };
    let chunk = client.get_action(&config, &obs).unwrap();
    assert_eq!(chunk.parts.len(), 4);
    let (rows, cols, data) = &chunk.parts["action.left_arm"];
    assert_eq!((*rows, *cols, data.len()), (16, 7, 112));
    assert!(
        (data[1] - (1.0 + 0.01)).abs() < 1e-6,
        "values survive .npy: {}",
        data[1]
    );
    // A wrong width is refused by the server, which answers {"error": ...}.
    let bad = ego_g1::Observation {
        state: vec![vec![0.1; 6]; 4],
        ..obs
    };
    let wide = G1DataConfig {
        state: config.state.iter().map(|(k, _)| (k.clone(), 6)).collect(),
        ..config.clone()
    };
    let e = client.get_action(&wide, &bad).unwrap_err().to_string();
    assert!(
        e.contains("server error") && e.contains("state.left_arm"),
        "{e}"
    );
    // And a reply with a different horizon is refused by the client.
    let long = G1DataConfig {
        horizon: 8,
        ..config
    };
    let obs = ego_g1::Observation {
        image: image::RgbImage::new(32, 24),
        state: vec![vec![0.1; 7]; 4],
        task: "Grab the red apple".into(),
    };
    let e = client.get_action(&long, &obs).unwrap_err().to_string();
    assert!(e.contains("expected [8, 7]"), "{e}");
}

#[test]
fn a_timeout_recreates_the_socket_and_the_next_call_works() {
    let Some((_peer, ep)) = server("1.5") else {
        return;
    };
    let mut client = Gr00tClient::new(&ep, 0.5).unwrap();
    let e = client.ping().unwrap_err().to_string();
    assert!(e.contains("no reply within"), "{e}");
    assert_eq!(client.recreated(), 1);
    let mut ok = false;
    for _ in 0..10 {
        if client.ping().is_ok() {
            ok = true;
            break;
        }
    }
    assert!(ok, "a fresh REQ socket gets answers again");
}

fn manipulation(text: &str) -> ego_action::Manipulation {
    match ego_action::parse(text).unwrap().remove(0) {
        ego_action::Action::Manipulation(m) => m,
        other => panic!("{text:?} is {other:?}"),
    }
}

#[test]
fn a_raised_stop_ends_a_manipulation_before_its_next_chunk_and_releases_the_arms() {
    let Some((peer, ep)) = server("0") else {
        return;
    };
    let stop = ego_runtime::StopHandle::new();
    let mut m = manipulator(&ep, 3, true).with_stop(stop.clone());
    stop.raise(ego_runtime::StopCause::Requested("operator".into()));
    let e = ego_g1::Manipulator::run(&mut m, "Pick up the cup")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("stopped after 0 of 3 chunks") && e.contains("operator"),
        "{e}"
    );
    assert_eq!(m.arm().finished, 1, "the arms are released");
    assert!(m.arm().chunks.is_empty(), "no chunk ran");
    let log = peer.wait_entries(1);
    assert!(
        log.iter().all(|e| e["endpoint"] != "get_action"),
        "no action asked for: {log:?}"
    );
}

#[test]
fn a_stop_raised_while_the_server_thinks_keeps_its_chunk_from_playing() {
    // The stop was read only before each request: a chunk asked for before it still
    // played all its rows.
    let Some((_peer, ep)) = server("1.0") else {
        return;
    };
    let stop = ego_runtime::StopHandle::new();
    // Not pinged: the first request, the one the stand-in delays, is the first chunk's.
    let mut m = manipulator(&ep, 3, false).with_stop(stop.clone());
    let raiser = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(300));
        stop.raise(ego_runtime::StopCause::Requested("operator".into()));
    });
    let e = ego_g1::Manipulator::run(&mut m, "Pick up the cup")
        .unwrap_err()
        .to_string();
    raiser.join().unwrap();
    assert!(e.contains("stopped after 0 of 3 chunks"), "{e}");
    assert!(m.arm().chunks.is_empty(), "the answered chunk did not play");
    assert_eq!(m.arm().finished, 1);
}

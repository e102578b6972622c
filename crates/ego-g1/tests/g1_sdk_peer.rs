//! The driver against a G1 stand-in built on Unitree's own Python SDK as published
//! (`unitree-sdk2py-dimos` 1.0.3; scripts/g1_sdk_standin.py): the SDK's RPC server,
//! channels, IDL classes and CRC, and every request compared with the one the SDK's
//! own client sends for the same values. Nothing on the peer's side of the wire was
//! typed by this project.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::doc_markdown,
    missing_docs
)]

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{Peer, chunk, ci_body, dds_isolated, have_python};
use ego_g1::{
    ArmConfig, ArmHand, DdsNetwork, DdsRpc, G1ArmHand, Loco, LowStatePosture, Rpc, Speaker,
    VoiceService, arm_action, call_ok,
};
use ego_runtime::{Body, Segment, StopCause, SystemClock};
use serde_json::{Value, json};

fn sdk_peer(domain: u16, test: &str) -> Option<Peer> {
    if !dds_isolated(test) || !have_python("cyclonedds, unitree_sdk2py", test) {
        return None;
    }
    Some(Peer::start(
        "g1_sdk_standin.py",
        &["--domain", &domain.to_string()],
    ))
}

fn participant(domain: u16) -> ego_g1::DomainParticipant {
    let mut network = DdsNetwork::domain(domain);
    if let Ok(name) = std::env::var("EGO_G1_DDS_INTERFACE") {
        network = network.on_interface(name);
    }
    network.participant().unwrap()
}

/// Entries of the peer's log, once the last one satisfies `done` (or 5 s passed).
fn entries_until(peer: &Peer, done: impl Fn(&[Value]) -> bool) -> Vec<Value> {
    let t = Instant::now();
    loop {
        let e = peer.entries();
        if done(&e) || t.elapsed() > Duration::from_secs(5) {
            return e;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn walking_presets_and_speech_reach_the_sdks_services_in_the_sdks_own_form() {
    let test = "walking_presets_and_speech_reach_the_sdks_services_in_the_sdks_own_form";
    let Some(peer) = sdk_peer(38, test) else {
        return;
    };
    let participant = participant(38);
    let rpc = Arc::new(DdsRpc::new(&participant, &["sport", "arm", "voice"]).unwrap());
    let t = Instant::now();
    while rpc.call(&Loco::default().get_fsm(), 0.3).is_err() {
        assert!(
            t.elapsed() < Duration::from_secs(15),
            "SDK peer not discovered"
        );
    }
    let mut body = ci_body(Arc::clone(&rpc) as Arc<dyn Rpc>)
        .with_posture(Box::new(LowStatePosture::new(&participant).unwrap()));
    let tilt = body.wait_for_posture(10.0).unwrap().unwrap();
    assert!(
        tilt.deg < 0.01,
        "the SDK's LowState_ reads upright: {tilt:?}"
    );
    body.enable().unwrap();
    let walk = Segment {
        vx: 0.2,
        wz: 0.1,
        duration: 0.35,
        ..Segment::default()
    };
    body.command(&walk).unwrap();
    body.stop(&StopCause::PlanDone).unwrap();
    call_ok(rpc.as_ref(), &arm_action(26), 1.0).unwrap();
    VoiceService::new(Arc::clone(&rpc) as Arc<dyn Rpc>, 0, 1.0)
        .say("hello")
        .unwrap();

    let log = entries_until(&peer, |e| e.iter().any(|r| r["api_id"] == 1001));
    let errors: Vec<_> = log.iter().filter(|r| !r["error"].is_null()).collect();
    assert!(
        errors.is_empty(),
        "requests the SDK's clients would not send: {errors:?}"
    );
    let api = |id: i64| log.iter().filter(move |r| r["api_id"] == id);
    assert!(api(7105).count() >= 5, "four slices and StopMove: {log:?}");
    assert!(
        api(7105).any(|r| r["parameter"]["velocity"] == json!([0.2, 0.0, 0.1])),
        "{log:?}"
    );
    let preset: Vec<_> = api(7106).collect();
    assert_eq!(preset.len(), 1, "{log:?}");
    // The SDK's ExecuteAction sends `data`; `action_id` (the C++ client's) is extra.
    assert_eq!(preset[0]["extra"], json!(["action_id"]));
    assert_eq!(preset[0]["parameter"]["data"], 26);
    assert_eq!(api(1001).next().unwrap()["parameter"]["text"], "hello");
}

#[test]
fn arm_commands_pass_the_sdks_own_crc_and_hands_read_its_hand_states() {
    let test = "arm_commands_pass_the_sdks_own_crc_and_hands_read_its_hand_states";
    let Some(peer) = sdk_peer(39, test) else {
        return;
    };
    let config = ArmConfig {
        release_s: 0.5,
        // Generous for a loaded 2-core CI machine; the robot default is 0.25 s.
        max_state_age_s: 1.0,
        ..ArmConfig::default()
    };
    let mut arms = G1ArmHand::new(&participant(39), config, Arc::new(SystemClock::new())).unwrap();
    arms.wait_for_state(15.0).unwrap();
    let start = arms.state().unwrap();
    let mut target = start.clone();
    target[0][3] += 0.2; // the left elbow
    arms.execute(&chunk(&start, &target), None).unwrap();
    arms.finish().unwrap();
    let log = entries_until(&peer, |e| {
        e.iter()
            .rev()
            .find(|r| r["topic"] == "rt/arm_sdk")
            .is_some_and(|r| r["weight"] == 0.0)
    });
    let arm_sdk: Vec<_> = log.iter().filter(|r| r["topic"] == "rt/arm_sdk").collect();
    assert!(arm_sdk.len() > 20, "{} arm_sdk commands", arm_sdk.len());
    assert!(
        arm_sdk.iter().filter(|r| r["crc_checked"] == true).count() >= 20,
        "the SDK checked the CRC of at least 20"
    );
    let bad: Vec<_> = log.iter().filter(|r| !r["error"].is_null()).collect();
    assert!(bad.is_empty(), "refused by the SDK peer: {bad:?}");
    assert!(
        log.iter().any(|r| r["topic"] == "rt/dex3/left/cmd"),
        "the hands were commanded"
    );
}

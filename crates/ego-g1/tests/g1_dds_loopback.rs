//! The G1 body against a CycloneDDS stand-in of the robot's sport/arm
//! services (scripts/g1_standin.py): real DDS discovery and CDR between
//! rustdds and CycloneDDS 0.10.2 on this machine.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::doc_markdown,
    missing_docs
)]

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::{Peer, ci_body, dds_isolated, have_python};
use ego_g1::{
    DdsNetwork, DdsRpc, G1Body, Loco, LowStatePosture, Rpc, Speaker, VoiceService, arm_action,
    call_ok, g1_executor_config,
};
use ego_runtime::{Body, Drive, Executor, Segment, SkillOutcome, Skills, StopCause};
use serde_json::json;

/// Joins `domain` and waits until a GetFsmId is answered (discovery done).
/// Inside scripts/test-in-netns.sh the participant is limited to the
/// namespace's veth interface by name (`EGO_G1_DDS_INTERFACE`), as `--interface`
/// limits it on a robot's computer.
fn connect(domain: u16, services: &[&str]) -> Arc<DdsRpc> {
    let mut network = DdsNetwork::domain(domain);
    if let Ok(name) = std::env::var("EGO_G1_DDS_INTERFACE") {
        network = network.on_interface(name);
    }
    let participant = network.participant().unwrap();
    let rpc = DdsRpc::new(&participant, services).unwrap();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(15) {
        if rpc.call(&Loco::default().get_fsm(), 0.3).is_ok() {
            return Arc::new(rpc);
        }
    }
    panic!("the stand-in on domain {domain} was not discovered in 15 s");
}

fn standin(domain: u16, extra: &[&str]) -> Option<Peer> {
    if !dds_isolated("g1_dds_loopback") || !have_python("cyclonedds", "g1_dds_loopback") {
        return None;
    }
    let d = domain.to_string();
    let mut args = vec!["--domain", d.as_str()];
    args.extend_from_slice(extra);
    Some(Peer::start("g1_standin.py", &args))
}

fn body(rpc: Arc<DdsRpc>) -> G1Body {
    ci_body(rpc)
}

struct NoSkills;
impl Skills for NoSkills {
    fn speak(&mut self, _: &ego_action::Speech) -> ego_runtime::Result<SkillOutcome> {
        Ok(SkillOutcome::failed("none"))
    }
    fn interact(&mut self, _: &ego_action::Interaction) -> ego_runtime::Result<SkillOutcome> {
        Ok(SkillOutcome::failed("none"))
    }
    fn manipulate(&mut self, _: &ego_action::Manipulation) -> ego_runtime::Result<SkillOutcome> {
        Ok(SkillOutcome::failed("none"))
    }
}

#[test]
fn every_request_reaches_the_standin_well_formed_and_is_answered() {
    let Some(peer) = standin(21, &["--services", "sport,arm,voice"]) else {
        return;
    };
    let rpc = connect(21, &["sport", "arm", "voice"]);
    let mut b = body(Arc::clone(&rpc));
    b.enable().unwrap();
    // A plan through the executor with the G1 profile: sliced SetVelocity, then StopMove.
    let mut ex = Executor::new(g1_executor_config(0.3, 0.3)).unwrap();
    let watchdog = ex.watchdog(b.stop_handle());
    let actions = ego_action::parse("Turn left 5.0 degrees; Move forward 0.10 meters").unwrap();
    let report = ex
        .execute(
            &actions,
            &mut Drive {
                body: &mut b,
                skills: &mut NoSkills,
                watchdog: &watchdog,
            },
        )
        .unwrap();
    assert!(report.preempted.is_none(), "{report:?}");
    // The arm topics may match a moment after the sport ones.
    let t = Instant::now();
    while let Err(e) = call_ok(rpc.as_ref(), &arm_action(26), 0.3) {
        assert!(t.elapsed() < Duration::from_secs(10), "arm: {e}");
    }
    let mut voice = VoiceService::new(Arc::clone(&rpc) as Arc<dyn Rpc>, 0, 0.3);
    let t = Instant::now();
    while let Err(e) = voice.say("Where is the kitchen?") {
        assert!(t.elapsed() < Duration::from_secs(10), "voice: {e}");
    }
    // The continuous mode is refused by the stand-in (and never sent by the body).
    let e = call_ok(
        rpc.as_ref(),
        &Loco::default().set_velocity(0.1, 0.0, 0.0, 864_000.0),
        0.5,
    )
    .unwrap_err();
    assert!(e.to_string().contains("3204"), "{e}");

    let log = peer.wait_entries(report.commands + 5);
    let (good, bad): (Vec<_>, Vec<_>) = log.iter().partition(|e| e["error"].is_null());
    assert_eq!(
        bad.len(),
        1,
        "only the continuous-mode request is malformed: {bad:?}"
    );
    assert!(
        good.iter()
            .all(|e| e["answered"] == json!(true) && e["type"] == "Request_")
    );
    let velocities: Vec<_> = good.iter().filter(|e| e["api_id"] == 7105).collect();
    assert!(
        velocities.len() > report.commands / 2,
        "{} of {}",
        velocities.len(),
        report.commands
    );
    for v in &velocities {
        assert_eq!(v["topic"], "rt/api/sport/request");
        let d = v["parameter"]["duration"].as_f64().unwrap();
        let vx = v["parameter"]["velocity"][0].as_f64().unwrap();
        let moving = v["parameter"]["velocity"] != json!([0.0, 0.0, 0.0]);
        assert!(
            d > 0.0 && (!moving || d <= 0.31),
            "a short finite slice: {d}"
        );
        assert!(vx.abs() <= 0.3 + 1e-9);
    }
    let stop = velocities.last().unwrap();
    assert_eq!(
        stop["parameter"],
        json!({"velocity": [0.0, 0.0, 0.0], "duration": 1.0})
    );
    let arm = good.iter().find(|e| e["service"] == "arm").unwrap();
    assert_eq!(arm["topic"], "rt/api/arm/request");
    assert_eq!(
        (arm["api_id"].as_i64(), &arm["parameter"]),
        (Some(7106), &json!({"action_id": 26, "data": 26}))
    );
    let tts = good.iter().find(|e| e["service"] == "voice").unwrap();
    assert_eq!(tts["topic"], "rt/api/voice/request");
    assert_eq!(tts["api_id"], 1001);
    assert_eq!(tts["parameter"]["text"], "Where is the kitchen?");
    let mut ids: Vec<_> = log.iter().map(|e| e["id"].as_i64().unwrap()).collect();
    ids.dedup();
    assert_eq!(ids.len(), log.len(), "request ids are unique");
}

fn walk_until_error(b: &mut G1Body) -> ego_runtime::Error {
    b.enable().unwrap();
    let seg = Segment {
        vx: 0.2,
        duration: 3.0,
        ..Segment::default()
    };
    b.command(&seg).unwrap_err()
}

#[test]
fn a_silent_standin_stops_the_body_and_reports() {
    // Answers the discovery probe, enable and one slice, then nothing.
    let Some(peer) = standin(22, &["--services", "sport", "--silent-after", "3"]) else {
        return;
    };
    let mut b = body(connect(22, &["sport"]));
    let e = ego_runtime::error_chain(&walk_until_error(&mut b));
    assert!(e.contains("no reply within"), "{e}");
    let log = peer.wait_entries(5);
    let last = log.last().unwrap();
    assert_eq!(
        last["parameter"]["velocity"],
        json!([0.0, 0.0, 0.0]),
        "StopMove after the timeout"
    );
}

#[test]
fn a_failing_standin_stops_the_body_and_reports() {
    let Some(peer) = standin(
        23,
        &[
            "--services",
            "sport",
            "--fail-after",
            "3",
            "--fail-code",
            "7302",
        ],
    ) else {
        return;
    };
    let mut b = body(connect(23, &["sport"]));
    let e = ego_runtime::error_chain(&walk_until_error(&mut b));
    assert!(e.contains("code 7302"), "{e}");
    let log = peer.wait_entries(5);
    assert_eq!(
        log.last().unwrap()["parameter"]["velocity"],
        json!([0.0, 0.0, 0.0])
    );
    b.stop(&StopCause::Fault(e)).unwrap_err();
}

#[test]
fn arm_presets_are_accepted_by_services_that_read_either_key() {
    // Unitree's C++ arm client sends {"action_id": id}, its Python SDK {"data": id}; a
    // firmware reads its own key. The driver's request carries both.
    for (domain, key, other) in [(24u16, "action_id", "data"), (25, "data", "action_id")] {
        let Some(peer) = standin(domain, &["--services", "sport,arm", "--arm-reads", key]) else {
            return;
        };
        let rpc = connect(domain, &["sport", "arm"]);
        let t = Instant::now();
        while let Err(e) = call_ok(rpc.as_ref(), &arm_action(26), 0.3) {
            assert!(t.elapsed() < Duration::from_secs(10), "{key}: {e}");
        }
        // The other firmware's form alone is refused by this one (3204, bad parameter).
        let only_other = ego_g1::RpcRequest::new("arm", 7106, json!({ other: 26 }));
        let e = call_ok(rpc.as_ref(), &only_other, 1.0).unwrap_err();
        assert!(e.to_string().contains("3204"), "{key}: {e}");
        let log = peer.wait_entries(3);
        let arm: Vec<_> = log.iter().filter(|e| e["service"] == "arm").collect();
        assert!(
            arm.iter()
                .any(|e| e["error"].is_null() && e["parameter"][key] == 26),
            "{key}: {arm:?}"
        );
    }
}

#[test]
fn the_loco_service_name_is_found_by_probing() {
    // Firmware with ai_sport 8.2 and later answers on `sport`, older firmware on `loco`.
    for (domain, served) in [(27u16, "loco"), (28, "sport")] {
        let services = format!("{served},arm");
        let Some(_peer) = standin(domain, &["--services", &services]) else {
            return;
        };
        let mut network = DdsNetwork::domain(domain);
        if let Ok(name) = std::env::var("EGO_G1_DDS_INTERFACE") {
            network = network.on_interface(name);
        }
        let participant = network.participant().unwrap();
        let rpc = DdsRpc::new(&participant, &["sport", "loco", "arm"]).unwrap();
        let found = ego_g1::probe_loco_service(&rpc, &ego_g1::LOCO_SERVICES, 0.3, 15.0).unwrap();
        assert_eq!(found, served);
    }
    // Nothing answers on a name no robot serves: a clear error naming what was tried.
    let participant = DdsNetwork::domain(29).participant().unwrap();
    let rpc = DdsRpc::new(&participant, &["nobody"]).unwrap();
    let e = ego_g1::probe_loco_service(&rpc, &["nobody"], 0.2, 0.5)
        .unwrap_err()
        .to_string();
    assert!(e.contains("nobody") && e.contains("GetFsmId"), "{e}");
}

#[test]
fn a_body_that_tips_over_stops_and_disarms_from_its_lowstate_imu() {
    // The stand-in's IMU leans 2° for its first 7 s (discovery on a loaded machine takes
    // a few), then 40°.
    let Some(peer) = standin(36, &["--services", "sport", "--tip-over-after", "7"]) else {
        return;
    };
    let mut network = DdsNetwork::domain(36);
    if let Ok(name) = std::env::var("EGO_G1_DDS_INTERFACE") {
        network = network.on_interface(name);
    }
    let participant = network.participant().unwrap();
    let rpc = Arc::new(DdsRpc::new(&participant, &["sport"]).unwrap());
    let t = Instant::now();
    while rpc.call(&Loco::default().get_fsm(), 0.3).is_err() {
        assert!(
            t.elapsed() < Duration::from_secs(15),
            "stand-in not discovered"
        );
    }
    let mut b = body(rpc).with_posture(Box::new(LowStatePosture::new(&participant).unwrap()));
    let first = b.wait_for_posture(5.0).unwrap().unwrap();
    assert!((first.deg - 2.0).abs() < 0.01, "{first:?}");
    b.enable().unwrap();
    let long_walk = Segment {
        vx: 0.2,
        duration: 20.0,
        ..Segment::default()
    };
    let e = ego_runtime::error_chain(&b.command(&long_walk).unwrap_err());
    assert!(
        e.contains("leans 40.0° from upright (limit 25.0°, rt/lowstate)"),
        "{e}"
    );
    assert!(!b.is_armed(), "a fall disarms");
    let odo = b.odometry().unwrap();
    assert!((odo.tilt_deg.unwrap() - 40.0).abs() < 0.01, "{odo:?}");
    // StopMove is sent without waiting for its reply: give it time to arrive.
    let stop_move = |e: &serde_json::Value| e["parameter"]["velocity"] == json!([0.0, 0.0, 0.0]);
    let t = Instant::now();
    let mut log = peer.entries();
    while !log.last().is_some_and(stop_move) && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
        log = peer.entries();
    }
    assert!(
        log.last().is_some_and(stop_move),
        "StopMove after the tilt: {:?}",
        log.last()
    );
    let walked = log.iter().filter(|r| r["api_id"] == 7105).count();
    assert!(
        walked >= 2,
        "it walked before it tipped: {walked} SetVelocity"
    );
}

//! The arm/hand driver against a CycloneDDS stand-in of the G1's arms and
//! Dex3-1 hands (scripts/g1_lowlevel_standin.py): real DDS and CDR between
//! rustdds and CycloneDDS 0.10.2, every `rt/arm_sdk` command's CRC checked by
//! the stand-in with unitree_sdk2's own loop, joints that move.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::doc_markdown,
    clippy::float_cmp, // the released weight is exactly 0
    missing_docs
)]

mod common;

use std::sync::Arc;

use common::{Peer, chunk, dds_isolated, have_python};
use ego_g1::{ArmConfig, ArmHand, DdsNetwork, G1ArmHand};
use ego_runtime::SystemClock;
use serde_json::Value;

fn standin(domain: u16, extra: &[&str]) -> Option<Peer> {
    if !dds_isolated("g1_arm_loopback") || !have_python("cyclonedds", "g1_arm_loopback") {
        return None;
    }
    let d = domain.to_string();
    let mut args = vec!["--domain", d.as_str()];
    args.extend_from_slice(extra);
    Some(Peer::start("g1_lowlevel_standin.py", &args))
}

/// Generous for a loaded 2-core CI machine running three Python stand-ins;
/// the robot default is 0.25 s.
const STATE_AGE_S: f64 = 1.0;

fn arms(domain: u16, config: ArmConfig) -> G1ArmHand {
    let mut network = DdsNetwork::domain(domain);
    if let Ok(name) = std::env::var("EGO_G1_DDS_INTERFACE") {
        network = network.on_interface(name);
    }
    let participant = network.participant().unwrap();
    let arms = G1ArmHand::new(&participant, config, Arc::new(SystemClock::new())).unwrap();
    arms.wait_for_state(15.0).unwrap();
    arms
}

fn goal() -> Vec<Vec<f64>> {
    vec![
        vec![0.8, 0.4, 0.1, 1.3, 0.1, 0.2, -0.1],
        vec![0.8, -0.4, -0.1, 1.3, -0.1, 0.2, 0.1],
        vec![0.2, 0.3, 0.8, -0.9, -0.9, -0.9, -0.9],
        vec![-0.2, -0.3, -0.8, 0.9, 0.9, 0.9, 0.9],
    ]
}

fn arm_sdk(entries: &[Value]) -> Vec<&Value> {
    entries
        .iter()
        .filter(|e| e["topic"] == "rt/arm_sdk")
        .collect()
}

#[test]
fn chunks_move_the_arms_and_hands_then_hand_them_back() {
    let Some(peer) = standin(19, &[]) else { return };
    let config = ArmConfig {
        release_s: 0.5,
        max_state_age_s: STATE_AGE_S,
        ..ArmConfig::default()
    };
    let (max_speed, dt) = (config.arm_max_speed, 1.0 / config.command_hz);
    let mut arms = arms(19, config);
    let start = arms.state().unwrap();
    assert_eq!(start.len(), 4);
    assert!(
        (start[0][3] - 0.9).abs() < 0.05,
        "walking pose elbow: {start:?}"
    );
    // The first row already asks for a 0.5 rad move: the driver must spread it.
    let target = goal();
    let first = chunk(&start, &target);
    arms.execute(&first, None).unwrap();
    arms.execute(&chunk(&target, &target), None).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let reached = arms.state().unwrap();
    for (k, (got, want)) in reached.iter().zip(&target).enumerate() {
        for (j, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() < 0.05, "key {k} joint {j}: {g} vs {w}");
        }
    }
    arms.finish().unwrap();
    assert_eq!(arms.weight(), 0.0);
    // The weight-0 command may still be on its way; then nothing more comes.
    std::thread::sleep(std::time::Duration::from_millis(200));
    let sent = arm_sdk(&peer.entries()).len();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let entries = peer.entries();
    let commands = arm_sdk(&entries);
    assert_eq!(commands.len(), sent, "nothing is sent once released");

    for e in &entries {
        assert!(e["error"].is_null(), "the stand-in refused: {e}");
    }
    let weights: Vec<f64> = commands
        .iter()
        .map(|e| e["weight"].as_f64().unwrap())
        .collect();
    let top = weights
        .iter()
        .position(|&w| w >= 1.0)
        .expect("the weight reached 1");
    assert!(
        weights[..=top].windows(2).all(|w| w[1] >= w[0]),
        "ramped up"
    );
    assert!(
        weights[top..].windows(2).all(|w| w[1] <= w[0]),
        "ramped down"
    );
    assert!(weights[0] < 0.1 && *weights.last().unwrap() == 0.0);
    // Consecutive commands move no joint faster than the limit (best-effort
    // delivery may drop a message, hence the factor 3).
    let mut largest = 0.0_f64;
    for w in commands.windows(2) {
        let (a, b) = (
            w[0]["arm"].as_array().unwrap(),
            w[1]["arm"].as_array().unwrap(),
        );
        for (x, y) in a.iter().zip(b) {
            largest = largest.max((x.as_f64().unwrap() - y.as_f64().unwrap()).abs());
        }
    }
    assert!(
        largest > 0.0 && largest <= 3.0 * max_speed * dt + 1e-4,
        "step {largest}"
    );
    let last_hand = entries
        .iter()
        .rev()
        .find(|e| e["topic"] == "rt/dex3/right/cmd")
        .unwrap();
    let q: Vec<f64> = last_hand["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (g, w) in q.iter().zip(&target[3]) {
        assert!((g - w).abs() < 1e-3, "right hand {q:?}");
    }
}

#[test]
fn a_stop_raised_mid_chunk_holds_the_arms_where_they_are_within_a_row() {
    // The stop was read only between chunks: at 2 rows/s a 16-row chunk played for 8 s
    // after it.
    let Some(peer) = standin(23, &[]) else { return };
    let mut arms = arms(
        23,
        ArmConfig {
            action_hz: 2.0,
            release_s: 0.5,
            max_state_age_s: STATE_AGE_S,
            ..ArmConfig::default()
        },
    );
    let start = arms.state().unwrap();
    let stop = ego_runtime::StopHandle::new();
    let raiser = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            // The 1 s engagement, then two rows.
            std::thread::sleep(std::time::Duration::from_secs(2));
            stop.raise(ego_runtime::StopCause::Requested("operator".into()));
        })
    };
    let t = std::time::Instant::now();
    let err = arms
        .execute(&chunk(&start, &goal()), Some(&stop))
        .unwrap_err()
        .to_string();
    let took = t.elapsed().as_secs_f64();
    raiser.join().unwrap();
    assert!(
        err.contains("rows into the chunk") && err.contains("operator"),
        "{err}"
    );
    assert!(took < 3.0, "the chunk went on for {took:.2} s");
    // Held: what is sent from now on does not move (a command may still be on its way).
    std::thread::sleep(std::time::Duration::from_millis(200));
    let before = arm_sdk(&peer.entries()).len();
    std::thread::sleep(std::time::Duration::from_millis(400));
    let entries = peer.entries();
    let held: Vec<&Value> = arm_sdk(&entries)[before..].to_vec();
    assert!(held.len() > 10, "the arms are still commanded while held");
    assert!(
        held.windows(2).all(|w| w[0]["arm"] == w[1]["arm"]),
        "the held commands do not move"
    );
    let elbow = held[0]["arm"].as_array().unwrap()[3].as_f64().unwrap();
    assert!(
        (elbow - goal()[0][3]).abs() > 0.1,
        "stopped short of the chunk's end: elbow {elbow}"
    );
    // A raised stop plays no new chunk, and the arms are handed back.
    let again = arms.execute(&chunk(&start, &goal()), Some(&stop));
    assert!(again.is_err());
    arms.finish().unwrap();
    assert_eq!(arms.weight(), 0.0);
}

#[test]
fn a_silent_robot_is_a_fault_and_the_arms_are_released() {
    let Some(_peer) = standin(20, &["--silent-after", "4.0"]) else {
        return;
    };
    let config = ArmConfig {
        release_s: 0.5,
        max_state_age_s: STATE_AGE_S,
        ..ArmConfig::default()
    };
    let mut arms = arms(20, config);
    let hold = arms.state().unwrap();
    let mut err = None;
    let t = std::time::Instant::now();
    while t.elapsed().as_secs_f64() < 20.0 {
        if let Err(e) = arms.execute(&chunk(&hold, &hold), None) {
            err = Some(e.to_string());
            break;
        }
    }
    let err = err.expect("the silent robot was noticed");
    assert!(
        err.contains("old") || err.contains("no body state"),
        "{err}"
    );
    std::thread::sleep(std::time::Duration::from_millis(1500));
    assert_eq!(arms.weight(), 0.0, "released after the fault");
    assert!(arms.state().is_err(), "no fresh state to give GR00T");
}

#[test]
fn a_stuck_elbow_is_a_tracking_fault() {
    // Body motor 25 is the right elbow.
    let Some(_peer) = standin(21, &["--stuck", "25"]) else {
        return;
    };
    let mut arms = arms(
        21,
        ArmConfig {
            release_s: 0.5,
            max_state_age_s: STATE_AGE_S,
            ..ArmConfig::default()
        },
    );
    let start = arms.state().unwrap();
    let mut bent = start.clone();
    bent[1][3] = 1.9;
    let mut err = None;
    for _ in 0..6 {
        if let Err(e) = arms.execute(&chunk(&start, &bent), None) {
            err = Some(e.to_string());
            break;
        }
    }
    let err = err.expect("the stuck elbow was noticed");
    assert!(err.contains("right elbow"), "{err}");
}

#[test]
fn hand_states_on_the_low_frequency_topics_are_read_too() {
    // Unitree's C++ Dex3 example reads rt/lf/dex3/<side>/state; a robot that publishes
    // only there must not look like one without hands.
    let Some(_peer) = standin(26, &["--dex3-state-prefix", "rt/lf/dex3"]) else {
        return;
    };
    let mut arms = arms(
        26,
        ArmConfig {
            max_state_age_s: STATE_AGE_S,
            ..ArmConfig::default()
        },
    );
    let state = arms.state().unwrap();
    assert_eq!(state.len(), 4);
    assert_eq!(state[2].len(), 7, "left hand");
    assert_eq!(state[3].len(), 7, "right hand");
}

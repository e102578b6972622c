//! CLI contract of `egoactor run --robot g1 --dry-run --actions TEXT`: one
//! JSON object per line, `{service, topic, api_id, parameter}`, no network.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::process::{Command, Output};

use serde_json::{Value, json};

fn egoactor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .output()
        .unwrap()
}

fn dry_run(actions: &str, extra: &[&str]) -> Vec<Value> {
    let mut args = vec!["run", "--robot", "g1", "--dry-run", "--actions", actions];
    args.extend_from_slice(extra);
    let out = egoactor(&args);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn dry_run_prints_each_request_as_one_json_object() {
    let lines = dry_run(
        "Turn left 30.0 degrees; Move forward 0.30 meters; Say hi to the boy",
        &[],
    );
    for l in &lines {
        let o = l.as_object().unwrap();
        let mut keys: Vec<_> = o.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["api_id", "parameter", "service", "topic"]);
        let service = o["service"].as_str().unwrap();
        assert_eq!(o["topic"], format!("rt/api/{service}/request"));
        assert!(o["parameter"].is_object());
    }
    assert_eq!(lines[0]["api_id"], 7001, "enable reads the FSM mode first");
    let moving: Vec<_> = lines
        .iter()
        .filter(|l| l["api_id"] == 7105 && l["parameter"]["velocity"] != json!([0.0, 0.0, 0.0]))
        .collect();
    assert!(moving.len() > 5);
    for m in &moving {
        let d = m["parameter"]["duration"].as_f64().unwrap();
        assert!(d > 0.0 && d <= 0.3 + 1e-9, "finite short slices: {d}");
        let v = &m["parameter"]["velocity"];
        assert!(v[0].as_f64().unwrap() <= 0.3 && v[2].as_f64().unwrap() <= 0.3 + 1e-9);
    }
    let stop = json!({"velocity": [0.0, 0.0, 0.0], "duration": 1.0});
    let wave = lines.iter().position(|l| l["service"] == "arm").unwrap();
    assert_eq!(lines[wave]["parameter"], json!({"action_id": 26}));
    assert_eq!(
        lines[wave - 1]["parameter"],
        stop,
        "the body is stopped before the wave"
    );
    assert_eq!(
        lines.last().unwrap()["parameter"],
        stop,
        "StopMove ends the plan"
    );
}

#[test]
fn dry_run_speech_through_the_voice_service_and_shake_hands() {
    let lines = dry_run(
        "Ask \"Where is the kitchen?\"; Shake hands with him",
        &["--speech", "voice"],
    );
    let voice = lines.iter().find(|l| l["service"] == "voice").unwrap();
    assert_eq!(voice["api_id"], 1001);
    assert_eq!(voice["parameter"]["text"], "Where is the kitchen?");
    let arm: Vec<_> = lines
        .iter()
        .filter(|l| l["service"] == "arm")
        .map(|l| l["parameter"]["action_id"].as_i64().unwrap())
        .collect();
    assert_eq!(arm, [27, 99]);
}

#[test]
fn the_sim_path_still_needs_its_suite_and_the_robot_path_its_inputs() {
    let out = egoactor(&["run", "--policy", "stop"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--suite"));
    let out = egoactor(&["run", "--robot", "g1", "--dry-run"]);
    assert!(!out.status.success(), "--dry-run needs --actions");
    let out = egoactor(&["run", "--robot", "g1", "--policy", "stop"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--instruction"));
    let out = egoactor(&[
        "run",
        "--robot",
        "h1",
        "--dry-run",
        "--actions",
        "Stop and no action",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown --robot"));
}

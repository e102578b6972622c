//! CLI contract of `egoactor sim render|replay|episodes` and `egoactor plan`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::process::{Command, Output};

fn egoactor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("egoactor-cli-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn plan_prints_segments_with_the_contract_keys() {
    let v = json(&egoactor(&[
        "plan",
        "--actions",
        "Turn left 20.0 degrees; Move forward 0.60 meters",
        "--json",
    ]));
    let segs = v.as_array().unwrap();
    assert_eq!(segs.len(), 1, "merged by default");
    for k in ["vx", "vy", "wz", "vz", "pitch_rate", "duration"] {
        assert!(segs[0].get(k).is_some(), "{k}");
    }
    assert!((segs[0]["duration"].as_f64().unwrap() - 1.2).abs() < 1e-9);
    let v = json(&egoactor(&[
        "plan",
        "--actions",
        "Turn left 20.0 degrees; Move forward 0.60 meters",
        "--motion",
        "sequential",
        "--forward-factor",
        "1.2",
        "--json",
    ]));
    let segs = v.as_array().unwrap();
    assert_eq!(segs.len(), 2);
    assert!(
        (segs[1]["vx"].as_f64().unwrap() * segs[1]["duration"].as_f64().unwrap() - 0.72).abs()
            < 1e-9
    );
    let bad = egoactor(&["plan", "--actions", "", "--motion", "zigzag"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("zigzag"));
}

#[test]
fn replay_prints_the_final_state() {
    let scene = tmp("empty.json");
    std::fs::write(
        &scene,
        r#"{"version": 1, "floor": {"min": [0, 0], "max": [10, 10]}}"#,
    )
    .unwrap();
    let s = scene.to_str().unwrap();
    let v = json(&egoactor(&[
        "sim",
        "replay",
        "--scene",
        s,
        "--start",
        "2,2,90",
        "--actions",
        "Move forward 1.00 meters; Turn right 90.0 degrees",
        "--json",
    ]));
    assert!((v["x"].as_f64().unwrap() - 2.0).abs() < 1e-6);
    assert!((v["y"].as_f64().unwrap() - 3.0).abs() < 1e-6);
    assert!(v["yaw_deg"].as_f64().unwrap().abs() < 1e-6);
    for k in ["pitch_deg", "height", "collisions", "events"] {
        assert!(v.get(k).is_some(), "{k}");
    }
    // Walking into the floor's edge collides; a greeting with no one there fails.
    let v = json(&egoactor(&[
        "sim",
        "replay",
        "--scene",
        s,
        "--start",
        "2,2,180",
        "--actions",
        "Move forward 5.00 meters; Say hi to the boy",
        "--json",
    ]));
    assert_eq!(v["collisions"], 1);
    assert!((v["x"].as_f64().unwrap() - 0.25).abs() < 1e-3);
    assert_eq!(v["events"][0]["ok"], false);
}

#[test]
fn replay_on_a_generated_traversal_with_forward_collides() {
    let v = json(&egoactor(&[
        "sim",
        "replay",
        "--scene",
        "gen:traverse:5",
        "--actions",
        "Move forward 5.00 meters",
        "--json",
    ]));
    assert!(v["collisions"].as_u64().unwrap() >= 1);
}

#[test]
fn episodes_lists_instructions_goals_and_rules() {
    let v = json(&egoactor(&[
        "sim",
        "episodes",
        "--suite",
        "hri-single",
        "--seed",
        "3",
        "--count",
        "4",
        "--json",
    ]));
    let list = v.as_array().unwrap();
    assert_eq!(list.len(), 4);
    for e in list {
        for k in [
            "id",
            "instruction",
            "start",
            "goal",
            "reference_nla",
            "rule",
            "scene_summary",
        ] {
            assert!(e.get(k).is_some(), "{k}");
        }
        assert!(
            e["instruction"]
                .as_str()
                .unwrap()
                .starts_with("Approach the person")
        );
    }
    let again = json(&egoactor(&[
        "sim",
        "episodes",
        "--suite",
        "hri-single",
        "--seed",
        "3",
        "--count",
        "4",
        "--json",
    ]));
    assert_eq!(v, again, "deterministic");
    let bad = egoactor(&["sim", "episodes", "--suite", "nope"]);
    assert!(!bad.status.success());
}

#[test]
fn render_writes_a_png_of_the_requested_size() {
    let out = tmp("frame.png");
    let o = egoactor(&[
        "sim",
        "render",
        "--scene",
        "gen:manip:2",
        "--pose",
        "1,1,45,-10",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "160x120",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (160, 120));
}

#[test]
fn a_bad_scene_file_names_the_file_and_field() {
    let scene = tmp("bad.json");
    std::fs::write(
        &scene,
        r#"{"version": 1, "floor": {"min": [0, 0], "max": [10, 10], "colour": "red"}}"#,
    )
    .unwrap();
    let o = egoactor(&[
        "sim",
        "render",
        "--scene",
        scene.to_str().unwrap(),
        "--pose",
        "1,1,0",
        "--out",
        tmp("x.png").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.json") && err.contains("colour"), "{err}");
}

#[test]
fn geodesic_prints_the_any_angle_distance_and_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("door.json");
    std::fs::write(
        &scene,
        r#"{"version": 1, "floor": {"min": [0, 0], "max": [8, 6]},
            "walls": [{"from": [4, 0], "to": [4, 6], "openings": [{"offset": 2.5, "width": 1.0}]}]}"#,
    )
    .unwrap();
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_egoactor"))
            .args(["sim", "geodesic", "--scene"])
            .arg(&scene)
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--from", "1,3", "--to", "7,3"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d: f64 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
    assert!((d - 6.0).abs() < 0.01, "straight through the doorway: {d}");
    let o = run(&["--from", "1,0.8", "--to", "7,0.8", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["distance"].as_f64().unwrap() > 7.0, "{v}");
    assert!((v["euclidean"].as_f64().unwrap() - 6.0).abs() < 1e-9);
    let path = v["path"].as_array().unwrap();
    assert!(path.len() >= 3, "turns at the jamb: {v}");
    assert_eq!(path[0], serde_json::json!([1.0, 0.8]));
    // A point that is not one: exit 1, naming the option.
    let o = run(&["--from", "1,1", "--to", "nope"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--to"));
}

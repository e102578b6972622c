//! The EgoTaskQA source on a three-action fixture video (actions at frames
//! [70, 80), [85, 95), [100, 110), frames 10..114, poses at 24 fps).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{data, shard_json};
use ego_data::{EgoTaskQaConfig, NoProgress, build_egotaskqa};
use serde_json::json;

fn config(poses: bool) -> EgoTaskQaConfig {
    EgoTaskQaConfig::new(
        data("egotaskqa/per_act_intervals.json"),
        data("egotaskqa"),
        poses.then(|| data("egotaskqa/poses")),
    )
}

const FULL: &str = "Get tank from table, and next open tank, continue to put tank to shelf";

fn img(f: usize, h: u32) -> String {
    format!("images/v1-P1/{f:06}-{h}.jpg")
}

fn summary(s: &serde_json::Value) -> (u64, String, String) {
    (
        s["meta"]["frame"].as_u64().unwrap(),
        s["meta"]["variant"].as_str().unwrap().to_string(),
        s["target"].as_str().unwrap().to_string(),
    )
}

#[test]
fn without_poses_only_manipulation_and_stop_targets() {
    let out = tempfile::tempdir().unwrap();
    let m = build_egotaskqa(
        out.path(),
        &config(false),
        16,
        ego_data::Shard::WHOLE,
        &NoProgress,
    )
    .unwrap();
    assert_eq!(m.skipped.get("movement_without_poses"), Some(&14));
    let samples = shard_json(out.path());
    let got: Vec<_> = samples.iter().map(summary).collect();
    let want = [
        (70, "manipulation", "Get tank from table"),
        (80, "stop", "Stop and no action"),
        (85, "manipulation", "Open tank"),
        (95, "stop", "Stop and no action"),
        (100, "manipulation", "Put tank to shelf"),
        (110, "stop", "Stop and no action"),
    ];
    let want: Vec<_> = want
        .iter()
        .map(|(f, v, t)| (*f, v.to_string(), t.to_string()))
        .collect();
    assert_eq!(got, want);
    // the stop variant after the first action cuts the instruction after it
    let instructions: Vec<_> = samples
        .iter()
        .map(|s| s["instruction"].as_str().unwrap())
        .collect();
    assert_eq!(
        instructions,
        [
            FULL,
            "Get tank from table",
            FULL,
            "Get tank from table, and next open tank",
            FULL,
            FULL
        ]
    );
    // the first manipulation sample in full: start S = 70 - 60 = 10, recent 60/65/70
    // (motion unknown without poses), history ten frames of [10, 60)
    let history: Vec<_> = [10, 15, 21, 26, 32, 37, 43, 48, 54, 59]
        .iter()
        .map(|&f| json!({"image": img(f, 240), "t": (f - 10) as f64 / 24.0}))
        .collect();
    let want = json!({
        "instruction": FULL,
        "history": history,
        "recent": [
            {"image": img(60, 480), "t": 50.0 / 24.0, "actions": null},
            {"image": img(65, 480), "t": 55.0 / 24.0, "actions": null},
            {"image": img(70, 480), "t": 60.0 / 24.0, "actions": null},
        ],
        "target": "Get tank from table",
        "meta": {"source": "egotaskqa", "video": "v1", "person": "P1", "instruction_index": 0, "frame": 70, "variant": "manipulation"},
    });
    assert_eq!(samples[0], want);
    // recent labels: the manipulation at its start, then the stop after the last one
    assert_eq!(samples[1]["recent"][0]["actions"], "Get tank from table");
    assert_eq!(samples[5]["recent"][0]["actions"], "Put tank to shelf");
}

#[test]
fn with_poses_movement_targets_come_from_the_trajectory() {
    let out = tempfile::tempdir().unwrap();
    let m = build_egotaskqa(
        out.path(),
        &config(true),
        16,
        ego_data::Shard::WHOLE,
        &NoProgress,
    )
    .unwrap();
    assert!(m.skipped.is_empty(), "{:?}", m.skipped);
    let samples = shard_json(out.path());
    let got: Vec<_> = samples.iter().map(summary).collect();
    let mut want: Vec<(u64, String, String)> = (10..=65)
        .step_by(5)
        .map(|f| (f, "movement".into(), "Move forward 0.25 meters".into()))
        .collect();
    let rest = [
        (70, "manipulation", "Get tank from table"),
        (80, "movement", "Turn left 10.0 degrees"),
        (80, "stop", "Stop and no action"),
        (85, "manipulation", "Open tank"),
        (95, "movement", "Move forward 0.15 meters"),
        (95, "stop", "Stop and no action"),
        (100, "manipulation", "Put tank to shelf"),
        (110, "stop", "Stop and no action"),
    ];
    want.extend(
        rest.iter()
            .map(|(f, v, t)| (*f, v.to_string(), t.to_string())),
    );
    assert_eq!(got, want);
    // recent actions walk back with stride 5; a still frame inside an action is `null`
    let s = &samples[14]; // the turn at frame 80
    assert_eq!(
        s["recent"],
        json!([
            {"image": img(70, 480), "t": 60.0 / 24.0, "actions": "Get tank from table"},
            {"image": img(75, 480), "t": 65.0 / 24.0, "actions": null},
            {"image": img(80, 480), "t": 70.0 / 24.0, "actions": null},
        ])
    );
    assert_eq!(
        samples[1]["recent"][0]["actions"],
        "Move forward 0.25 meters"
    );
}

#[test]
fn an_interval_ending_before_its_start_names_file_and_line() {
    let mut c = config(false);
    c.intervals = data("egotaskqa/end_before_start.json");
    let out = tempfile::tempdir().unwrap();
    let e = build_egotaskqa(out.path(), &c, 16, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`Close [tank]` ends at frame 100, before its start 120"),
        "{e}"
    );
    assert!(
        e.contains("line 16") && e.ends_with("end_before_start.json"),
        "{e}"
    );
}

/// The fixture's frames of video v1 copied into a new root (`videos/v1/fpv1`), but for
/// `leave_out`: the root and the frames' folder.
fn frames_copy(leave_out: Option<&str>) -> (tempfile::TempDir, std::path::PathBuf) {
    let root = tempfile::tempdir().unwrap();
    let dst = root.path().join("videos/v1/fpv1");
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(data("egotaskqa/videos/v1/fpv1")).unwrap() {
        let p = e.unwrap().path();
        if leave_out.is_none_or(|name| !p.ends_with(name)) {
            std::fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
        }
    }
    (root, dst)
}

#[test]
fn a_missing_frame_names_the_intervals_line_and_the_file() {
    let (root, _) = frames_copy(Some("img_00066.jpg"));
    let mut c = config(false);
    c.frames = root.path().to_path_buf();
    let out = tempfile::tempdir().unwrap();
    let e = build_egotaskqa(out.path(), &c, 16, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frame 65 of video `v1` P1 is missing") && e.contains("img_00066.jpg"),
        "{e}"
    );
    assert!(e.ends_with("per_act_intervals.json:3"), "{e}");
}

#[test]
fn template_names_are_cleaned() {
    assert_eq!(
        ego_data::clean_action_name("Put [juicer] to [juicer-base] using [hand]"),
        "Put juicer to juicer-base"
    );
    assert_eq!(ego_data::clean_action_name("open  [fridge]"), "Open fridge");
}

/// Builds the fixture (frames under `frames`, or the fixture's own) with `intervals` as
/// the intervals file.
fn build_with_intervals(
    intervals: &str,
    frames: Option<&std::path::Path>,
) -> ego_data::Result<ego_data::Manifest> {
    let root = tempfile::tempdir().unwrap();
    let path = root.path().join("intervals.json");
    std::fs::write(&path, intervals).unwrap();
    let mut c = config(false);
    c.intervals = path;
    if let Some(f) = frames {
        c.frames = f.to_path_buf();
    }
    let out = tempfile::tempdir().unwrap();
    build_egotaskqa(out.path(), &c, 16, ego_data::Shard::WHOLE, &NoProgress)
}

#[test]
fn a_video_name_that_is_not_one_plain_folder_name_is_refused() {
    // The name becomes `{poses}/{video}/fpvN.tum` and `{frames}/videos/{video}/…`.
    for video in ["../../home", "/etc", "a/b", ".", ".."] {
        let intervals =
            format!(r#"{{"{video}": {{"P1": [["Open [tank] using [hand]", 0, 5, "t"]]}}}}"#);
        let e = build_with_intervals(&intervals, None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("intervals.json") && e.contains("not one plain folder name"),
            "{video}: {e}"
        );
    }
}

#[test]
fn regression_actions_beyond_the_last_frame_are_skipped_not_walked() {
    // An interval [0, 1e13] looped over 2e12 frames; an action at frame 1e10 allocated 1.6 GB.
    let t = std::time::Instant::now();
    let m = build_with_intervals(
        r#"{"v1": {"P1": [["Open [tank] using [hand]", 0, 10000000000000, "t"],
                          ["Get [tank] from [table] using [hand]", 10000000000, 10000000010, "t"]]}}"#,
        None,
    )
    .unwrap();
    assert!(t.elapsed() < std::time::Duration::from_secs(20));
    assert_eq!(m.samples, 0);
    assert_eq!(
        m.skipped.get("action_beyond_last_frame"),
        Some(&2),
        "{:?}",
        m.skipped
    );
}

#[test]
fn regression_a_stray_frame_number_does_not_make_the_video_that_long() {
    // One stray `img_99999999999999.jpg` made the video 1e14 frames long, and an interval
    // near its end a loop over all of them (3 GB, then out of memory).
    let (root, dst) = frames_copy(None);
    std::fs::write(dst.join("img_99999999999999.jpg"), b"").unwrap();
    let intervals = r#"{"v1": {"P1": [["Open [tank] using [hand]", 70, 80, "t"],
                          ["Get [tank] from [table] using [hand]", 99999999999990, 99999999999999, "t"]]}}"#;
    let e = build_with_intervals(intervals, Some(root.path()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("of video `v1` P1 is missing"), "{e}");
    // Without the stray frame the same far interval is beyond the video, and skipped.
    std::fs::remove_file(dst.join("img_99999999999999.jpg")).unwrap();
    let m = build_with_intervals(intervals, Some(root.path())).unwrap();
    assert_eq!(
        m.skipped.get("action_beyond_last_frame"),
        Some(&1),
        "{:?}",
        m.skipped
    );
    assert!(m.samples > 0);
}

#[test]
fn an_empty_action_at_the_last_frame_is_skipped_as_before() {
    let m = build_with_intervals(
        r#"{"v1": {"P1": [["Open [tank] using [hand]", 70, 80, "t"],
                          ["Close [tank] using [hand]", 115, 115, "t"]]}}"#,
        None,
    )
    .unwrap();
    assert_eq!(
        m.skipped.get("action_beyond_last_frame"),
        Some(&1),
        "{:?}",
        m.skipped
    );
}

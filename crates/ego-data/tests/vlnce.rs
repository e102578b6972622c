//! The VLN-CE source on a 10-action R2R episode (9 moves and the stop).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{data, shard_json};
use ego_data::{NoProgress, VlnceConfig, build_vlnce};
use serde_json::json;

fn config() -> VlnceConfig {
    VlnceConfig::new(
        data("vlnce/R2R.json.gz"),
        data("vlnce/R2R_gt.json.gz"),
        data("vlnce/frames"),
    )
}

fn img(f: usize, h: u32) -> String {
    format!("images/ep7/{f:04}-{h}.jpg")
}

#[test]
fn pairs_merge_with_seeded_perturbations_and_a_final_stop() {
    let out = tempfile::tempdir().unwrap();
    let m = build_vlnce(
        out.path(),
        &config(),
        64,
        ego_data::Shard::WHOLE,
        &NoProgress,
    )
    .unwrap();
    // actions 1 1 | 2 1 | 3 2 (cancels) | 1 1 | 3 || 0
    assert_eq!(m.skipped.get("cancelled_pair"), Some(&1));
    let samples = shard_json(out.path());
    let got: Vec<_> = samples
        .iter()
        .map(|s| {
            (
                s["meta"]["step"].as_u64().unwrap(),
                s["target"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            (0, "Move forward 0.51 meters"),
            (2, "Turn left 15.1 degrees; Move forward 0.25 meters"),
            (6, "Move forward 0.50 meters"),
            (8, "Turn right 15.8 degrees"),
            (9, "Stop and no action"),
        ]
    );
    // the stop sample in full: recent frames 6, 8, 9, history all frames before 6
    let history: Vec<_> = (0..6)
        .map(|f| json!({"image": img(f, 240), "t": f as f64}))
        .collect();
    assert_eq!(
        samples[4],
        json!({
            "instruction": "Walk past the sofa and stop at the door.",
            "history": history,
            "recent": [
                {"image": img(6, 480), "t": 6.0, "actions": "Move forward 0.50 meters"},
                {"image": img(8, 480), "t": 8.0, "actions": "Turn right 15.8 degrees"},
                {"image": img(9, 480), "t": 9.0, "actions": null},
            ],
            "target": "Stop and no action",
            "meta": {"source": "vlnce", "episode_id": "7", "scene_id": "mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb", "step": 9},
        })
    );
    // the cancelled pair is no action in the context
    assert_eq!(samples[2]["recent"][1]["actions"], serde_json::Value::Null);
    // another seed perturbs differently
    let mut c = config();
    c.seed = 1;
    let other = tempfile::tempdir().unwrap();
    build_vlnce(other.path(), &c, 64, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_ne!(shard_json(other.path())[0]["target"], samples[0]["target"]);
}

#[test]
fn too_few_frames_name_the_episode_folder() {
    let frames = tempfile::tempdir().unwrap();
    let dst = frames.path().join("7");
    std::fs::create_dir_all(&dst).unwrap();
    for i in 0..9 {
        let name = format!("{i:04}.jpg");
        std::fs::copy(data("vlnce/frames/7").join(&name), dst.join(&name)).unwrap();
    }
    let mut c = config();
    c.frames = frames.path().to_path_buf();
    let out = tempfile::tempdir().unwrap();
    let e = build_vlnce(out.path(), &c, 64, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("needs 10 frames") && e.contains("found 9"),
        "{e}"
    );
    assert!(e.ends_with("/7"), "{e}");
}

//! `data movement --from poses`: the target executes into the pair's relative
//! pose on the runtime's planner and executor (the simulator's body), and a
//! real recording (TUM `fr2_desk` with tracking gaps) gives pairs drawn as the
//! crate docs state.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::fmt::Write as _;

use common::{data, shard, tree};
use ego_action::{Axis, MotionDelta, Thresholds};
use ego_data::{
    MAX_DISTANCE_M, MAX_SPAN_S, MAX_TURN_DEG, MotionFrame, MovementPosesConfig, NoProgress,
    PoseFormat, TrajectorySource, build_movement_poses, mean_down, motion_between, movement_text,
    read_trajectory,
};
use ego_rng::Rng;
use ego_runtime::{Executor, ExecutorConfig, Pose};
use ego_sim::{Scene, SimIo, World, WorldOptions};

/// Where `text`, executed from the origin facing +x on an empty floor, leaves the body.
fn executed(text: &str) -> Pose {
    let actions = ego_action::parse(text).unwrap();
    let scene = Scene::empty([-20.0, -20.0], [20.0, 20.0]);
    let world = World::new(scene, Pose::new(0.0, 0.0, 0.0), WorldOptions::default()).unwrap();
    let mut io = SimIo::new(world);
    let mut executor = Executor::new(ExecutorConfig::default()).unwrap();
    io.execute(&mut executor, &actions).unwrap();
    io.into_world().pose_in_world()
}

fn delta(yaw_deg: f64, forward: f64, left: f64) -> MotionDelta {
    let mut d = MotionDelta::default();
    d.add(Axis::Yaw, yaw_deg);
    d.add(Axis::Forward, forward);
    d.add(Axis::Lateral, left);
    d
}

/// Per axis in the first view's heading, turn first: the reading the target replaces.
fn naive_text(d: &MotionDelta) -> String {
    let m = d.to_motions(&Thresholds::NONE);
    ego_action::print(&m.into_iter().map(Into::into).collect::<Vec<_>>())
}

#[test]
fn the_target_executes_into_the_relative_pose() {
    let mut rng = Rng::new(11);
    let (mut worst, mut naive) = (0.0f64, Vec::new());
    for _ in 0..60 {
        let d = delta(
            rng.range(-MAX_TURN_DEG, MAX_TURN_DEG),
            rng.range(-1.0, MAX_DISTANCE_M),
            rng.range(-1.0, 1.0),
        );
        let text = movement_text(&d, &Thresholds::NONE);
        let end = executed(&text);
        let off = end.distance_to(d.get(Axis::Forward), d.get(Axis::Lateral));
        let heading = ego_sim::wrap_angle(end.yaw - d.get(Axis::Yaw).to_radians());
        assert!(
            off < 0.012,
            "{text}: ends {off:.4} m from the pose ({end:?}, {d:?})"
        );
        assert!(heading.abs() < 0.002, "{text}: heading off by {heading}");
        worst = worst.max(off);
        let n = executed(&naive_text(&d));
        naive.push(n.distance_to(d.get(Axis::Forward), d.get(Axis::Lateral)));
    }
    naive.sort_by(f64::total_cmp);
    eprintln!(
        "target within {:.1} mm; the per-axis reading misses by median {:.2} m, max {:.2} m",
        1000.0 * worst,
        naive[naive.len() / 2],
        naive[naive.len() - 1]
    );
    assert!(
        naive[naive.len() / 2] > 0.1,
        "the per-axis reading is not the same"
    );
}

#[test]
fn the_target_keeps_the_thresholds_and_the_planner_forms() {
    let t = Thresholds::default();
    // Below every threshold: nothing to say.
    assert_eq!(movement_text(&delta(3.0, 0.05, -0.04), &t), "");
    // Straight ahead, no turn: the forward step as it is.
    assert_eq!(
        movement_text(&delta(2.0, 1.0, 0.0), &t),
        "Move forward 1.00 meters"
    );
    // A quarter arc to the left ending 1 m ahead and 1 m left: arc length π/2.
    assert_eq!(
        movement_text(&delta(90.0, 1.0, 1.0), &t),
        "Turn left 90.0 degrees; Move forward 1.57 meters"
    );
    // Behind after the turn: turn in place, then back up (backward never merges).
    let back = movement_text(&delta(-40.0, -0.8, 0.0), &t);
    assert!(
        back.starts_with("Turn right 40.0 degrees; Move backward"),
        "{back}"
    );
    // Sideways only.
    assert_eq!(
        movement_text(&delta(0.0, 0.02, -0.5), &t),
        "Right sidewalk 0.50 meters"
    );
    // A wide turn with a forward part is still one arc, a long one (0.46 m ahead
    // after the turn: an arc of 0.46 · 2.618 / 0.5 m), and it ends at the pose.
    let wide = delta(150.0, -0.3, 0.4);
    let text = movement_text(&wide, &Thresholds::NONE);
    assert!(
        text.starts_with("Turn left 150.0 degrees; Move forward 2.4"),
        "{text}"
    );
    let end = executed(&text);
    assert!(end.distance_to(-0.3, 0.4) < 0.012, "{text}: {end:?}");
    // Pitch and height after the step, where they do not split the arc.
    let mut d = delta(30.0, 1.0, 0.27);
    d.add(Axis::Pitch, -12.0);
    let text = movement_text(&d, &t);
    assert!(
        text.starts_with("Turn left 30.0 degrees; Move forward"),
        "{text}"
    );
    assert!(text.ends_with("Look down 12.0 degrees"), "{text}");
}

/// The `fr2_desk` excerpt with one blank frame per pose line.
fn fr2_desk() -> (tempfile::TempDir, MovementPosesConfig) {
    let text = std::fs::read_to_string(data("tum_fr2_desk/groundtruth_excerpt.txt")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    for i in 0..lines.count() {
        image::RgbImage::new(8, 6)
            .save(frames.join(format!("{i:05}.jpg")))
            .unwrap();
    }
    let traj = dir.path().join("fr2_desk.tum");
    std::fs::write(&traj, &text).unwrap();
    let mut c = MovementPosesConfig::new(TrajectorySource::new(traj, frames), 40, 5);
    c.frame = MotionFrame::Gravity;
    (dir, c)
}

#[test]
fn a_real_recording_gives_pairs_within_its_runs_and_ranges() {
    let (dir, config) = fr2_desk();
    let out = dir.path().join("ds");
    let m = build_movement_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert!(m.complete);
    assert_eq!(m.skipped.get("tracking_gap"), Some(&4), "{:?}", m.skipped);
    // the same source keys as a poses build's manifest, beside this builder's own
    for key in [
        "trajectory",
        "frames",
        "frames_list",
        "max_time_diff",
        "format",
        "kitti_fps",
        "frame_order",
    ] {
        assert!(m.params.get(key).is_some(), "{key} missing: {}", m.params);
    }
    assert_eq!(m.params["from"], "poses");
    assert_eq!(m.params["frame_order"], "numbers-by-value");
    let moving = m.samples + m.skipped.get("no_moving_pair").copied().unwrap_or(0);
    assert_eq!(
        moving, 40,
        "every pair is a sample or skipped: {:?}",
        m.skipped
    );
    assert!(m.samples >= 30, "{} samples, {:?}", m.samples, m.skipped);
    eprintln!("fr2_desk: {} samples, skipped {:?}", m.samples, m.skipped);

    let poses = read_trajectory(&config.source.trajectory, PoseFormat::Tum).unwrap();
    let down = mean_down(&poses);
    for line in shard(&out) {
        let s: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(s["meta"]["source"], "movement");
        assert_eq!(s["meta"]["from"], "poses");
        assert_eq!(s["history"].as_array().unwrap().len(), 0);
        let recent = s["recent"].as_array().unwrap();
        assert_eq!(recent.len(), 2);
        assert!(recent.iter().all(|r| r["actions"].is_null()));
        let frame = |k: usize| -> usize {
            s["meta"]["frames"][k]
                .as_str()
                .unwrap()
                .trim_end_matches(".jpg")
                .parse()
                .unwrap()
        };
        let (i, j) = (frame(0), frame(1));
        let (a, b) = (&poses[i], &poses[j]);
        assert!(j > i && b.t - a.t <= MAX_SPAN_S, "{i} -> {j}");
        // No pair spans a tracking gap (a step over 0.3 s).
        assert!(
            poses[i..=j].windows(2).all(|w| w[1].t - w[0].t <= 0.3),
            "{i} -> {j} spans a gap"
        );
        let d = motion_between(a, b, MotionFrame::Gravity, down);
        assert!(d.get(Axis::Yaw).abs() <= MAX_TURN_DEG);
        assert!(d.get(Axis::Forward).hypot(d.get(Axis::Lateral)) <= MAX_DISTANCE_M);
        let target = s["target"].as_str().unwrap();
        assert_eq!(
            target,
            movement_text(&d, &Thresholds::default()),
            "{i} -> {j}"
        );
        assert!(!target.is_empty());
        ego_action::parse(target).unwrap();
    }
}

#[test]
fn a_rebuild_is_the_same_dataset_and_the_seed_draws_the_pairs() {
    let (dir, config) = fr2_desk();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    build_movement_poses(&one, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    build_movement_poses(&two, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(tree(&one), tree(&two));
    let mut other = config.clone();
    other.seed += 1;
    let three = dir.path().join("three");
    build_movement_poses(&three, &other, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_ne!(shard(&one), shard(&three), "the seed draws the pairs");
}

#[test]
fn a_still_recording_gives_no_pairs() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let mut text = String::new();
    for i in 0..300 {
        // A camera that never moves (a tripod), 30 Hz.
        let _ = writeln!(text, "{} 1 2 0 0 0 0 1", f64::from(i) / 30.0);
        image::RgbImage::new(8, 6)
            .save(frames.join(format!("{i:05}.jpg")))
            .unwrap();
    }
    let traj = dir.path().join("tripod.tum");
    std::fs::write(&traj, text).unwrap();
    let config = MovementPosesConfig::new(TrajectorySource::new(traj, frames), 500, 1);
    let m = build_movement_poses(
        &dir.path().join("ds"),
        &config,
        ego_data::Shard::WHOLE,
        &NoProgress,
    )
    .unwrap();
    assert_eq!(m.samples, 0);
    assert_eq!(
        m.skipped.get("no_moving_pair"),
        Some(&500),
        "{:?}",
        m.skipped
    );
}

#[test]
fn settings_out_of_range_are_refused_by_name() {
    let (dir, config) = fr2_desk();
    let out = dir.path().join("ds");
    for (change, says) in [
        (
            &(|c: &mut MovementPosesConfig| c.pairs = 0) as &dyn Fn(&mut MovementPosesConfig),
            "--pairs",
        ),
        (
            &|c: &mut MovementPosesConfig| c.pairs = ego_data::MAX_PAIRS + 1,
            "--pairs",
        ),
        (&|c: &mut MovementPosesConfig| c.max_gap = 0.0, "--max-gap"),
        (
            &|c: &mut MovementPosesConfig| c.max_gap = f64::NAN,
            "--max-gap",
        ),
        (
            &|c: &mut MovementPosesConfig| c.source.kitti_fps = 0.0,
            "--kitti-fps",
        ),
    ] {
        let mut c = config.clone();
        change(&mut c);
        let e = build_movement_poses(&out, &c, ego_data::Shard::WHOLE, &NoProgress)
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{e}");
    }
    // A trajectory with one frame fewer than poses names the pose line.
    let mut c = config.clone();
    let frames = &c.source.frames;
    let mut names: Vec<_> = std::fs::read_dir(frames)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    std::fs::remove_file(names.last().unwrap()).unwrap();
    c.pairs = 3;
    let e = build_movement_poses(&out, &c, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no frame for this pose"), "{e}");
    assert!(!out.join("manifest.json").exists(), "nothing was built");
}

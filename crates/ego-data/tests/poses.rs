//! The camera-pose source on the fixture trajectory: a 30 degree left turn in
//! place for 1.5 s, then 1 m straight ahead for 1.5 s, at 10 Hz.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::fmt::Write as _;

use common::{data, shard, tree};
use ego_action::Thresholds;
use ego_data::{
    MotionFrame, NoProgress, PoseFormat, PosesConfig, build_poses, decisions, read_trajectory,
};

fn config() -> PosesConfig {
    PosesConfig::new(
        data("poses/turn_then_forward.tum"),
        data("poses/frames"),
        data("poses/annotations.json"),
    )
}

const INSTRUCTION: &str = "Turn left and walk to the red chair, then pick up the cup";

#[test]
fn turn_then_forward_gives_the_exact_samples() {
    let out = tempfile::tempdir().unwrap();
    let m = build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert!(m.complete);
    assert_eq!(m.samples, 3);
    let i = INSTRUCTION;
    let img = |f: &str| format!("images/turn_then_forward/{f}-480.jpg");
    let expected = [
        format!(
            r#"{{"instruction":"{i}","history":[],"recent":[{{"image":"{}","t":0.0,"actions":null}}],"target":"Turn left 30.0 degrees","meta":{{"frame":"0000.jpg","source":"poses","step":0,"video":"turn_then_forward"}}}}"#,
            img("0000")
        ),
        format!(
            r#"{{"instruction":"{i}","history":[],"recent":[{{"image":"{}","t":0.0,"actions":"Turn left 30.0 degrees"}},{{"image":"{}","t":1.5,"actions":null}}],"target":"Move forward 1.00 meters","meta":{{"frame":"0015.jpg","source":"poses","step":1,"video":"turn_then_forward"}}}}"#,
            img("0000"),
            img("0015")
        ),
        format!(
            r#"{{"instruction":"{i}","history":[],"recent":[{{"image":"{}","t":0.0,"actions":"Turn left 30.0 degrees"}},{{"image":"{}","t":1.5,"actions":"Move forward 1.00 meters"}},{{"image":"{}","t":3.0,"actions":null}}],"target":"Pick up the cup","meta":{{"frame":"0030.jpg","source":"poses","step":2,"video":"turn_then_forward"}}}}"#,
            img("0000"),
            img("0015"),
            img("0030")
        ),
    ];
    assert_eq!(shard(out.path()), expected);
    // images at the recent resolution: 32x24 frames become 640x480 JPEGs
    let jpeg = std::fs::read(out.path().join(img("0015"))).unwrap();
    let decoded = image::load_from_memory(&jpeg).unwrap();
    assert_eq!((decoded.width(), decoded.height()), (640, 480));
    assert_eq!(m.counts.get("turn"), Some(&1));
    assert_eq!(m.counts.get("manipulation"), Some(&1));
}

#[test]
fn kitti_and_gravity_frames_read_the_same_motion() {
    let poses = read_trajectory(
        &data("poses/turn_then_forward.kitti"),
        PoseFormat::Kitti { fps: 10.0 },
    )
    .unwrap();
    for frame in [MotionFrame::Camera, MotionFrame::Gravity] {
        let (frames, actions, still) = decisions(&poses, 1.5, frame, &Thresholds::default());
        assert_eq!(frames, [0, 15, 30]);
        assert_eq!(
            actions,
            ["Turn left 30.0 degrees", "Move forward 1.00 meters"]
        );
        assert_eq!(still, 0);
    }
    // auto-detected from the 12 numbers a line
    let mut c = config();
    c.source.trajectory = data("poses/turn_then_forward.kitti");
    c.frame = MotionFrame::Gravity;
    let out = tempfile::tempdir().unwrap();
    let m = build_poses(out.path(), &c, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(m.samples, 3);
    // The manifest says how the file was read, so the build can be repeated from it.
    assert_eq!(m.params["kitti_fps"], 10.0);
    assert!(m.params["format"].is_null(), "{}", m.params);
    assert_eq!(m.params["frame_order"], "numbers-by-value");
    assert!(
        m.params["trajectory"]
            .as_str()
            .is_some_and(|t| t.ends_with("turn_then_forward.kitti")),
        "{}",
        m.params
    );
}

#[test]
fn regression_the_manifest_records_the_kitti_rate_and_format() {
    // A poses dataset's manifest had neither: one read at 20 Hz looked like 10 Hz.
    let mut c = config();
    c.source.trajectory = data("poses/turn_then_forward.kitti");
    c.source.kitti_fps = 20.0;
    c.source.format = Some(PoseFormat::Kitti { fps: 20.0 });
    c.interval = 0.75;
    let out = tempfile::tempdir().unwrap();
    let m = build_poses(out.path(), &c, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(m.samples, 3);
    assert_eq!(m.params["kitti_fps"], 20.0);
    assert_eq!(m.params["format"], "Kitti { fps: 20.0 }");
    assert_eq!(m.params["interval"], 0.75);
}

#[test]
fn a_still_interval_extends_to_the_next_key() {
    // a 3 degree turn per interval passes the 5 degree threshold only after two
    let mut text = String::new();
    for i in 0..=30 {
        let yaw = (2.0f64 * f64::from(i) / 10.0).to_radians() / 2.0;
        let t = f64::from(i) / 10.0;
        writeln!(text, "{t} 0 0 0 0 {} 0 {}", -yaw.sin(), yaw.cos()).unwrap();
    }
    let poses =
        ego_data::parse_trajectory(&text, std::path::Path::new("t.tum"), PoseFormat::Tum).unwrap();
    let (frames, actions, still) =
        decisions(&poses, 1.5, MotionFrame::Camera, &Thresholds::default());
    assert_eq!((frames, still), (vec![0, 30], 1));
    assert_eq!(actions, ["Turn left 6.0 degrees"]);
}

#[test]
fn a_pose_line_with_seven_numbers_names_file_and_line() {
    let mut c = config();
    c.source.trajectory = data("poses/seven_numbers.tum");
    let out = tempfile::tempdir().unwrap();
    let e = build_poses(out.path(), &c, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("8 numbers") && e.contains("found 7"), "{e}");
    assert!(e.ends_with("seven_numbers.tum:6"), "{e}");
}

#[test]
fn a_missing_frame_names_the_pose_line() {
    let frames = tempfile::tempdir().unwrap();
    for i in 0..30 {
        let name = format!("{i:04}.jpg");
        std::fs::copy(data("poses/frames").join(&name), frames.path().join(&name)).unwrap();
    }
    let mut c = config();
    c.source.frames = frames.path().to_path_buf();
    let out = tempfile::tempdir().unwrap();
    let e = build_poses(out.path(), &c, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    // pose 31 is on line 32 (after the comment line)
    assert!(
        e.contains("no frame for this pose") && e.contains("30 images for 31 poses"),
        "{e}"
    );
    assert!(e.ends_with("turn_then_forward.tum:32"), "{e}");
}

#[test]
fn a_rerun_writes_the_same_bytes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    build_poses(a.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    build_poses(b.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    let before = tree(a.path());
    assert_eq!(before, tree(b.path()));
    build_poses(a.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(before, tree(a.path()));
    // other arguments into the same folder are refused
    let mut c = config();
    c.interval = 1.0;
    let e = build_poses(a.path(), &c, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("other arguments"), "{e}");
}

#[test]
fn regression_extreme_timestamps_and_rates_end_or_are_refused() {
    // A float key counter stopped advancing at 2^53: `-1e300, 1, 2…` looped for ever.
    let text = "-1e300 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n";
    let poses =
        ego_data::parse_trajectory(text, std::path::Path::new("t.tum"), PoseFormat::Tum).unwrap();
    let t = std::time::Instant::now();
    let (frames, _, _) = decisions(&poses, 1.5, MotionFrame::Camera, &Thresholds::default());
    assert!(t.elapsed() < std::time::Duration::from_secs(5));
    assert_eq!(frames.first(), Some(&0));
    let out = tempfile::tempdir().unwrap();
    for (interval, fps, named) in [
        (1e-300, 10.0, "--interval"),
        (1.5, 1e-300, "--kitti-fps"),
        (1.5, 0.0, "--kitti-fps"),
    ] {
        let mut c = config();
        c.interval = interval;
        c.source.kitti_fps = fps;
        let e = build_poses(out.path(), &c, ego_data::Shard::WHOLE, &NoProgress)
            .unwrap_err()
            .to_string();
        assert!(e.contains(named) && e.contains("must be in ["), "{e}");
    }
}

/// A [`ego_data::Progress`] that keeps the notes.
#[derive(Default)]
struct Notes(std::sync::Mutex<Vec<String>>);

impl ego_data::Progress for Notes {
    fn note(&self, message: &str) {
        self.0.lock().unwrap().push(message.to_string());
    }
}

#[test]
fn regression_a_corrupt_listed_shard_is_rebuilt_on_resume() {
    // A rerun trusted any listed shard whose file was there: one cut short or
    // changed passed as complete.
    let out = tempfile::tempdir().unwrap();
    build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    let good = tree(out.path());
    let shard = out.path().join("shard-00000.jsonl");
    let bytes = std::fs::read(&shard).unwrap();
    let mut flipped = bytes.clone();
    let at = flipped.iter().position(|&b| b == b'T').unwrap();
    flipped[at] = b'X';
    for (corrupt, says) in [
        (
            bytes[..bytes.len() / 2].to_vec(),
            "bytes, the manifest lists",
        ),
        (flipped, "SHA-256 is"),
        (Vec::new(), "bytes, the manifest lists"),
    ] {
        std::fs::write(&shard, corrupt).unwrap();
        let notes = Notes::default();
        build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &notes).unwrap();
        assert_eq!(tree(out.path()), good, "rebuilt to the same bytes");
        let notes = notes.0.into_inner().unwrap();
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(
            notes[0].starts_with("rebuilding ")
                && notes[0].contains("shard-00000.jsonl")
                && notes[0].contains(says),
            "{notes:?}"
        );
    }
    // a removed shard is rebuilt too, and an intact one is kept without a note
    std::fs::remove_file(&shard).unwrap();
    build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(tree(out.path()), good);
    let notes = Notes::default();
    build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &notes).unwrap();
    assert!(notes.0.into_inner().unwrap().is_empty());
}

#[test]
fn a_v1_manifest_resumes_by_rebuilding_its_shards() {
    // `egoacting-dataset/1` listed no checksums: its shards are rebuilt, not trusted.
    let out = tempfile::tempdir().unwrap();
    build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &NoProgress).unwrap();
    let good = tree(out.path());
    let manifest = std::str::from_utf8(&good["manifest.json"]).unwrap();
    assert!(manifest.contains("\"format\": \"egoacting-dataset/2\""));
    let mut m: serde_json::Value = serde_json::from_str(manifest).unwrap();
    m["format"] = "egoacting-dataset/1".into();
    for s in m["shards"].as_array_mut().unwrap() {
        let s = s.as_object_mut().unwrap();
        assert_eq!(s["bytes"], good["shard-00000.jsonl"].len());
        assert_eq!(s["sha256"].as_str().unwrap().len(), 64);
        s.remove("bytes");
        s.remove("sha256");
    }
    let path = out.path().join("manifest.json");
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    std::fs::write(out.path().join("shard-00000.jsonl"), b"{}\n").unwrap();
    let notes = Notes::default();
    build_poses(out.path(), &config(), ego_data::Shard::WHOLE, &notes).unwrap();
    assert_eq!(
        tree(out.path()),
        good,
        "rebuilt, and the manifest is /2 now"
    );
    let notes = notes.0.into_inner().unwrap();
    assert!(
        notes.len() == 1
            && notes[0].contains("egoacting-dataset/1 manifest lists no shard checksums"),
        "{notes:?}"
    );
}

/// The fixture trajectory with its time stamps rewritten by `stamp` (the
/// seconds as written, e.g. `0.1`).
fn restamped(stamp: impl Fn(&str) -> String) -> String {
    let text = std::fs::read_to_string(data("poses/turn_then_forward.tum")).unwrap();
    text.lines()
        .map(|l| {
            if l.starts_with('#') {
                return l.to_string();
            }
            let (t, rest) = l.split_once(' ').unwrap();
            format!("{} {rest}", stamp(t))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn nanos(t: &str, base: i64) -> String {
    let ns = (t.parse::<f64>().unwrap() * 1e9).round() as i64;
    (base + ns).to_string()
}

#[test]
fn regression_nanosecond_tum_stamps_are_read_as_nanoseconds() {
    // 1311868164363181000 was read as seconds: every 0.1 s step looked like 3 years.
    let path = std::path::Path::new("ns.tum");
    let seconds = ego_data::parse_trajectory(
        &restamped(|t| format!("{}", 1_311_868_164.363_181 + t.parse::<f64>().unwrap())),
        path,
        PoseFormat::Tum,
    )
    .unwrap();
    let since_epoch = restamped(|t| nanos(t, 1_311_868_164_363_181_000));
    let from_zero = restamped(|t| nanos(t, 0));
    for text in [since_epoch, from_zero] {
        let poses = ego_data::parse_trajectory(&text, path, PoseFormat::Tum).unwrap();
        let (frames, actions, _) =
            decisions(&poses, 1.5, MotionFrame::Camera, &Thresholds::default());
        assert_eq!(frames, [0, 15, 30], "{}", &text[..200]);
        assert_eq!(
            actions,
            ["Turn left 30.0 degrees", "Move forward 1.00 meters"]
        );
        let dt = poses[1].t - poses[0].t;
        assert!((dt - 0.1).abs() < 1e-6, "{dt}");
    }
    assert!((seconds[0].t - 1_311_868_164.363_181).abs() < 1e-6);
    let ns = ego_data::parse_trajectory(
        &restamped(|t| nanos(t, 1_311_868_164_363_181_000)),
        path,
        PoseFormat::Tum,
    )
    .unwrap();
    assert!(
        (ns[0].t - seconds[0].t).abs() < 1e-6,
        "{} {}",
        ns[0].t,
        seconds[0].t
    );
}

#[test]
fn seconds_tum_stamps_stay_seconds_and_ambiguous_ones_are_refused() {
    let path = std::path::Path::new("t.tum");
    // fractional seconds, integer seconds at 1 Hz, integer Unix seconds
    for (stamp, dt) in [
        (
            Box::new(|t: &str| t.to_string()) as Box<dyn Fn(&str) -> String>,
            0.1,
        ),
        (
            Box::new(|t: &str| format!("{}", (t.parse::<f64>().unwrap() * 10.0).round() as i64)),
            1.0,
        ),
        (
            Box::new(|t: &str| {
                format!(
                    "{}",
                    1_311_868_164 + (t.parse::<f64>().unwrap() * 10.0).round() as i64
                )
            }),
            1.0,
        ),
    ] {
        let poses = ego_data::parse_trajectory(&restamped(stamp), path, PoseFormat::Tum).unwrap();
        assert!(((poses[1].t - poses[0].t) - dt).abs() < 1e-9);
    }
    // milliseconds since 1970: neither seconds nor nanoseconds
    let e = ego_data::parse_trajectory(
        &restamped(|t| {
            format!(
                "{}",
                1_311_868_164_363 + (t.parse::<f64>().unwrap() * 1e3) as i64
            )
        }),
        path,
        PoseFormat::Tum,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("neither seconds") && e.contains("1311868164363"),
        "{e}"
    );
    assert!(e.ends_with("t.tum:2"), "{e}");
    // Milliseconds and microseconds from the recording's start were read as seconds:
    // a 0.1 s step became 100 s or 27 hours.
    for per_second in [1_000.0, 1_000_000.0] {
        let e = ego_data::parse_trajectory(
            &restamped(|t| {
                format!(
                    "{}",
                    (t.parse::<f64>().unwrap() * per_second).round() as i64
                )
            }),
            path,
            PoseFormat::Tum,
        )
        .unwrap_err()
        .to_string();
        let step = (0.1 * per_second) as i64;
        assert!(
            e.contains(&format!("integers {step} apart")) && e.ends_with("t.tum:2"),
            "{e}"
        );
    }
}

/// A trajectory folder: TUM text, one 8x6 JPEG per pose, the fixture's annotations.
fn recording(times_and_x: &[(f64, f64, f64)]) -> (tempfile::TempDir, PosesConfig) {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let mut text = String::new();
    for (i, (t, x, yaw)) in times_and_x.iter().enumerate() {
        // Camera axes as the fixture's: looking along +x; yaw about the vertical.
        let (s, c) = ((yaw / 2.0).sin(), (yaw / 2.0).cos());
        let _ = writeln!(text, "{t} {x} 0 0 0 {s} 0 {c}");
        image::RgbImage::new(8, 6)
            .save(frames.join(format!("{i:05}.jpg")))
            .unwrap();
    }
    let traj = dir.path().join("walk.tum");
    std::fs::write(&traj, text).unwrap();
    let config = PosesConfig::new(traj, frames, data("poses/annotations.json"));
    (dir, config)
}

#[test]
fn regression_a_trajectory_stem_is_cleaned_to_a_unit_id() {
    // The unit was the file's raw stem: `...tum` (stem `..`) wrote its images to
    // `images/../`, outside the images folder, and `my walk.tum` gave a unit name that
    // `data merge` refused.
    let (dir, mut config) = recording(&[(0.0, 0.0, 0.0), (1.5, 0.0, 0.5), (3.0, 1.0, 0.5)]);
    for (file, unit) in [("...tum", "__"), ("my walk.tum", "my_walk")] {
        let traj = dir.path().join(file);
        std::fs::copy(&config.source.trajectory, &traj).unwrap();
        config.source.trajectory = traj;
        let out = dir.path().join(format!("out-{unit}"));
        let m = build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
        assert_eq!(m.shards[0].units, [unit], "{file}");
        assert!(out.join("images").join(unit).is_dir(), "{file}");
        let entries: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(
            !entries
                .iter()
                .any(|n| n.to_string_lossy().ends_with(".jpg")),
            "{file}: {entries:?}"
        );
    }
}

#[test]
fn tracking_gaps_split_the_trajectory_and_no_interval_spans_one() {
    // One pose, a 2 s gap; 6 s walking at 10 Hz; a 3 s gap; 4 s walking; a 5 s gap;
    // one last pose: gaps at the start, in the middle and at the end.
    let mut poses = vec![(0.0, 0.0, 0.0)];
    for k in 0..=60 {
        poses.push((2.0 + f64::from(k) * 0.1, f64::from(k) * 0.02, 0.0));
    }
    for k in 0..=40 {
        poses.push((11.0 + f64::from(k) * 0.1, 1.2 + f64::from(k) * 0.02, 0.0));
    }
    poses.push((20.0, 5.0, 0.0));
    let (dir, config) = recording(&poses);
    let out = dir.path().join("ds");
    let m = build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert_eq!(m.skipped.get("tracking_gap"), Some(&3), "{:?}", m.skipped);
    // The lone first pose, and the last frame of each walking run, would be labelled
    // across a gap: left out.
    assert_eq!(
        m.skipped.get("interval_across_gap"),
        Some(&3),
        "{:?}",
        m.skipped
    );
    let samples: Vec<serde_json::Value> = shard(&out)
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let time_of = |frame: &str| poses[frame.trim_end_matches(".jpg").parse::<usize>().unwrap()].0;
    for s in &samples {
        let t = time_of(s["meta"]["frame"].as_str().unwrap());
        let target = s["target"].as_str().unwrap();
        // 0.2 m/s: a labelled interval of 1.5 s moves 0.30 m. One across the 3 s gap
        // would have moved 1.2 + 0.3 m, one across the last gap 3 m.
        if target.starts_with("Move forward") {
            assert!(
                target == "Move forward 0.30 meters" || target == "Move forward 0.20 meters",
                "{t}: {target}"
            );
        }
        assert!(
            t.abs() > 1e-9 && (t - 8.0).abs() > 1e-9 && (t - 15.0).abs() > 1e-9,
            "frame at {t}: {target}"
        );
    }
    let last = samples.last().unwrap();
    assert_eq!(last["target"], "Pick up the cup");
    assert!((time_of(last["meta"]["frame"].as_str().unwrap()) - 20.0).abs() < 1e-9);
    // Samples say which run they come from, and their history stays inside it.
    assert!(samples.iter().all(|s| s["meta"]["segment"].is_u64()));
    assert_eq!(m.params["max_gap"], 0.3);
}

/// A camera's y and z axes in the world, from a TUM quaternion (qx qy qz qw).
fn axes(q: [f64; 4]) -> ([f64; 3], [f64; 3]) {
    let [x, y, z, w] = q;
    let ay = [
        2.0 * (x * y - z * w),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z + x * w),
    ];
    let az = [
        2.0 * (x * z + y * w),
        2.0 * (y * z - x * w),
        1.0 - 2.0 * (x * x + y * y),
    ];
    (ay, az)
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The `fr2_desk` excerpt (`tests/data/tum_fr2_desk/README.md`): its text and its rows
/// `t x y z qx qy qz qw`.
fn excerpt() -> (String, Vec<[f64; 8]>) {
    let text = std::fs::read_to_string(data("tum_fr2_desk/groundtruth_excerpt.txt")).unwrap();
    let rows = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            v.try_into().unwrap()
        })
        .collect();
    (text, rows)
}

/// Up, independently of the builder: minus the mean camera y axis.
fn up_axis(rows: &[[f64; 8]]) -> [f64; 3] {
    let mut d = [0.0; 3];
    for r in rows {
        let (y, _) = axes([r[4], r[5], r[6], r[7]]);
        d = [d[0] + y[0], d[1] + y[1], d[2] + y[2]];
    }
    let n = dot3(d, d).sqrt();
    [-d[0] / n, -d[1] / n, -d[2] / n]
}

/// The camera's heading about `up`, degrees, against a fixed horizontal reference.
fn heading_deg(r: &[f64; 8], up: [f64; 3]) -> f64 {
    let (_, f) = axes([r[4], r[5], r[6], r[7]]);
    let (h, refx) = (flat(f, up), flat([1.0, 0.0, 0.0], up));
    dot3(cross3(refx, h), up).atan2(dot3(refx, h)).to_degrees()
}

/// Prints the agreement of the labelled turns with the independent ones and requires
/// it within 1 degree.
fn turns_agree(what: &str, samples: usize, m: &ego_data::Manifest, mut diffs: Vec<f64>) {
    diffs.sort_by(f64::total_cmp);
    eprintln!(
        "{what}: {samples} samples, {:?} skipped; {} clear turns, |label - independent| median {:.2} deg, max {:.2} deg",
        m.skipped,
        diffs.len(),
        diffs.get(diffs.len() / 2).copied().unwrap_or(0.0),
        diffs.last().copied().unwrap_or(0.0)
    );
    assert!(!diffs.is_empty());
    assert!(diffs.iter().all(|&d| d <= 1.0), "{diffs:?}");
}

/// Degrees of turn in a label (left positive).
fn label_yaw(text: &str) -> f64 {
    label_along(text, ego_action::Axis::Yaw)
}

/// The signed amount a label gives along `axis` (turn left, move forward, left
/// sidewalk, rise up positive).
fn label_along(text: &str, axis: ego_action::Axis) -> f64 {
    ego_action::parse(text)
        .unwrap()
        .iter()
        .map(|a| match a {
            ego_action::Action::Motion(m) if m.axis() == axis => m.signed(),
            _ => 0.0,
        })
        .sum()
}

/// The horizontal unit vector of `v` about `up`.
fn flat(v: [f64; 3], up: [f64; 3]) -> [f64; 3] {
    let h = [
        v[0] - up[0] * dot3(v, up),
        v[1] - up[1] * dot3(v, up),
        v[2] - up[2] * dot3(v, up),
    ];
    let l = dot3(h, h).sqrt();
    [h[0] / l, h[1] / l, h[2] / l]
}

/// Forward, leftward and upward metres of a walk through `points` (camera centre,
/// horizontal heading): each step's displacement read in the heading it starts from,
/// summed, as a body that turns while it walks would count it.
fn walked(points: &[([f64; 3], [f64; 3])], up: [f64; 3]) -> [f64; 3] {
    let mut sum = [0.0; 3];
    for w in points.windows(2) {
        let ((c0, h), (c1, _)) = (w[0], w[1]);
        let d = [c1[0] - c0[0], c1[1] - c0[1], c1[2] - c0[2]];
        sum[0] += dot3(d, h);
        sum[1] += dot3(d, cross3(up, h));
        sum[2] += dot3(d, up);
    }
    sum
}

/// The moves a label gives against the independent walk: within 2 cm where the label
/// names the axis, and under the 0.1 m threshold (plus the 2 cm) where it leaves it
/// out. Returns the labelled axes' differences.
fn moves_agree(what: &str, label: &str, truth: [f64; 3]) -> Vec<f64> {
    use ego_action::Axis;
    let mut diffs = Vec::new();
    for (axis, t) in [Axis::Forward, Axis::Lateral, Axis::Height]
        .into_iter()
        .zip(truth)
    {
        let got = label_along(label, axis);
        if got == 0.0 {
            assert!(
                t.abs() < 0.12,
                "{what}: `{label}` leaves out {axis:?} {t:.3} m"
            );
        } else {
            assert!(
                (got - t).abs() <= 0.02,
                "{what}: `{label}` gives {axis:?} {got} m, the poses {t:.3} m"
            );
            diffs.push((got - t).abs());
        }
    }
    diffs
}

/// Prints the move differences (centimetres) and requires some.
fn report_moves(what: &str, mut diffs: Vec<f64>) {
    diffs.sort_by(f64::total_cmp);
    eprintln!(
        "{what}: {} labelled moves, |label - independent| median {:.2} cm, max {:.2} cm",
        diffs.len(),
        100.0 * diffs.get(diffs.len() / 2).copied().unwrap_or(0.0),
        100.0 * diffs.last().copied().unwrap_or(0.0)
    );
    assert!(!diffs.is_empty());
}

#[test]
fn a_real_recording_with_tracking_gaps_is_labelled_only_between_them() {
    // TUM RGB-D fr2_desk ground truth, 14-30 s (tests/data/tum_fr2_desk/README.md).
    let (text, rows) = excerpt();
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    for i in 0..rows.len() {
        image::RgbImage::new(8, 6)
            .save(frames.join(format!("{i:05}.jpg")))
            .unwrap();
    }
    let traj = dir.path().join("fr2_desk.tum");
    std::fs::write(&traj, &text).unwrap();
    let mut config = PosesConfig::new(traj, frames, data("poses/annotations.json"));
    config.frame = MotionFrame::Gravity;
    let out = dir.path().join("ds");
    let m = build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();

    // Gaps, counted here from the stamps: steps over a fifth of the 1.5 s interval.
    let gaps: Vec<usize> = (1..rows.len())
        .filter(|&i| rows[i][0] - rows[i - 1][0] > 0.3)
        .collect();
    assert_eq!(gaps.len(), 4, "the excerpt's tracking losses (README)");
    assert_eq!(
        m.skipped.get("tracking_gap"),
        Some(&(gaps.len() as u64)),
        "{:?}",
        m.skipped
    );
    let samples: Vec<serde_json::Value> = shard(&out)
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let index = |s: &serde_json::Value| -> usize {
        s["meta"]["frame"]
            .as_str()
            .unwrap()
            .trim_end_matches(".jpg")
            .parse()
            .unwrap()
    };
    let up = up_axis(&rows);
    let heading = |i: usize| flat(axes([rows[i][4], rows[i][5], rows[i][6], rows[i][7]]).1, up);
    let centre = |i: usize| [rows[i][1], rows[i][2], rows[i][3]];
    let (mut diffs, mut moves) = (Vec::new(), Vec::new());
    for pair in samples.windows(2) {
        let (a, b) = (index(&pair[0]), index(&pair[1]));
        if pair[0]["meta"]["segment"] != pair[1]["meta"]["segment"] {
            continue;
        }
        // No labelled interval spans a gap.
        assert!(
            !gaps.iter().any(|&g| a < g && g <= b),
            "{a}..{b} spans a gap"
        );
        let (ha, hb) = (heading(a), heading(b));
        let truth = dot3(cross3(up, ha), hb).atan2(dot3(ha, hb)).to_degrees();
        if truth.abs() >= 6.0 {
            let got = label_yaw(pair[0]["target"].as_str().unwrap());
            assert!(got.signum() == truth.signum(), "{a}..{b}: {got} vs {truth}");
            diffs.push((got - truth).abs());
        }
        let walk: Vec<_> = (a..=b).map(|i| (centre(i), heading(i))).collect();
        moves.extend(moves_agree(
            &format!("{a}..{b}"),
            pair[0]["target"].as_str().unwrap(),
            walked(&walk, up),
        ));
    }
    // The frame before each gap has no sample.
    for &g in &gaps {
        assert!(
            samples.iter().all(|s| index(s) != g - 1),
            "frame {} labelled across a gap",
            g - 1
        );
    }
    turns_agree("one image per pose", samples.len(), &m, diffs);
    report_moves("one image per pose", moves);
}

/// Writes `dir/rgb.txt` and placeholder images `dir/rgb/NNNNN.png` at 30 Hz from `start`
/// to `end`, as TUM's rgb.txt lists its camera images; returns their times.
fn frame_list_at_30_hz(dir: &std::path::Path, start: f64, end: f64) -> Vec<f64> {
    std::fs::create_dir(dir.join("rgb")).unwrap();
    let mut list = String::from("# timestamp filename\n");
    let mut times = Vec::new();
    let mut k = 0u32;
    loop {
        let t = start + f64::from(k) / 30.0;
        if t > end {
            break;
        }
        let name = format!("rgb/{k:05}.png");
        image::RgbImage::new(8, 6).save(dir.join(&name)).unwrap();
        let _ = writeln!(list, "{t:.6} {name}");
        times.push(t);
        k += 1;
    }
    std::fs::write(dir.join("rgb.txt"), &list).unwrap();
    times
}

#[test]
fn frames_at_their_own_rate_take_the_pose_at_their_time() {
    // The fr2_desk excerpt's poses (20 Hz after subsampling) with a frame list at 30 Hz
    // over its span, as TUM's rgb.txt lists its camera images.
    let (text, rows) = excerpt();
    let dir = tempfile::tempdir().unwrap();
    let times = frame_list_at_30_hz(dir.path(), rows[0][0], rows[rows.len() - 1][0]);
    let traj = dir.path().join("fr2_desk.tum");
    std::fs::write(&traj, &text).unwrap();
    let mut config = PosesConfig::new(
        traj,
        dir.path().join("unused"),
        data("poses/annotations.json"),
    );
    config.frame = MotionFrame::Gravity;
    config.source.frames_list = Some(dir.path().join("rgb.txt"));
    // Poses 0.05 s apart: every frame is within 0.025 s of one.
    config.source.max_time_diff = 0.03;
    let out = dir.path().join("ds");
    let m = build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    // Frames with no pose within 0.03 s (in the tracking gaps and the shorter dropouts)
    // are left out and counted; counted here from the stamps.
    let unmatched = times
        .iter()
        .filter(|&&t| rows.iter().all(|r| (r[0] - t).abs() > 0.03))
        .count() as u64;
    assert!(unmatched > 100, "{unmatched}");
    assert_eq!(
        m.skipped.get("frame_without_pose"),
        Some(&unmatched),
        "{:?}",
        m.skipped
    );
    assert!(
        m.skipped.get("tracking_gap").is_some_and(|&g| g >= 3),
        "{:?}",
        m.skipped
    );

    // Independently: each frame's heading from its two neighbouring poses, the angle
    // interpolated linearly (not the builder's spherical interpolation).
    let up = up_axis(&rows);
    let heading_of_row = |r: &[f64; 8]| heading_deg(r, up);
    let heading_at = |t: f64| {
        let i = rows.partition_point(|r| r[0] < t).clamp(1, rows.len() - 1);
        let (a, b) = (&rows[i - 1], &rows[i]);
        let (ha, mut hb) = (heading_of_row(a), heading_of_row(b));
        if hb - ha > 180.0 {
            hb -= 360.0;
        } else if ha - hb > 180.0 {
            hb += 360.0;
        }
        let s = ((t - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0);
        ha + (hb - ha) * s
    };
    let samples: Vec<serde_json::Value> = shard(&out)
        .iter()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let time = |s: &serde_json::Value| -> f64 {
        let name = s["meta"]["frame"].as_str().unwrap();
        times[name.trim_end_matches(".png").parse::<usize>().unwrap()]
    };
    // The walk between two frames: the centre and heading at each frame's time (linear
    // between its neighbouring poses) and at every pose in between.
    let refx = flat([1.0, 0.0, 0.0], up);
    let heading_vec = |deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        let l = cross3(up, refx);
        [
            c * refx[0] + s * l[0],
            c * refx[1] + s * l[1],
            c * refx[2] + s * l[2],
        ]
    };
    let centre_at = |t: f64| {
        let i = rows.partition_point(|r| r[0] < t).clamp(1, rows.len() - 1);
        let (a, b) = (&rows[i - 1], &rows[i]);
        let s = ((t - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0);
        [1, 2, 3].map(|k| a[k] + (b[k] - a[k]) * s)
    };
    let walk = |ta: f64, tb: f64| {
        let mut points = vec![(centre_at(ta), heading_vec(heading_at(ta)))];
        for r in rows.iter().filter(|r| r[0] > ta && r[0] < tb) {
            points.push(([r[1], r[2], r[3]], heading_vec(heading_of_row(r))));
        }
        points.push((centre_at(tb), heading_vec(heading_at(tb))));
        walked(&points, up)
    };
    let (mut diffs, mut moves) = (Vec::new(), Vec::new());
    for pair in samples.windows(2) {
        if pair[0]["meta"]["segment"] != pair[1]["meta"]["segment"] {
            continue;
        }
        let (ta, tb) = (time(&pair[0]), time(&pair[1]));
        let label = pair[0]["target"].as_str().unwrap();
        let mut truth = heading_at(tb) - heading_at(ta);
        truth = (truth + 540.0).rem_euclid(360.0) - 180.0;
        if truth.abs() >= 6.0 {
            diffs.push((label_yaw(label) - truth).abs());
        }
        moves.extend(moves_agree(&format!("{ta}..{tb}"), label, walk(ta, tb)));
    }
    turns_agree("30 Hz frame list", samples.len(), &m, diffs);
    report_moves("30 Hz frame list", moves);
}

#[test]
fn a_frame_list_with_no_pose_near_a_frame_names_it() {
    let (dir, mut config) = recording(&[(0.0, 0.0, 0.0), (0.1, 0.01, 0.0), (0.2, 0.02, 0.0)]);
    image::RgbImage::new(8, 6)
        .save(dir.path().join("a.png"))
        .unwrap();
    std::fs::write(dir.path().join("rgb.txt"), "0.05 a.png\n").unwrap();
    config.source.frames_list = Some(dir.path().join("rgb.txt"));
    let e = build_poses(
        &dir.path().join("ds"),
        &config,
        ego_data::Shard::WHOLE,
        &NoProgress,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("a.png") && e.contains("nearest is at 0") && e.contains("rgb.txt:1"),
        "{e}"
    );
}

#[test]
fn a_repeated_time_stamp_keeps_its_first_pose_and_a_backward_one_is_refused() {
    // fr2_desk's ground truth repeats 1311868229.576 (motion capture at 0.1 ms steps).
    let text = "1.0 0 0 0 0 0 0 1\n1.5 0.1 0 0 0 0 0 1\n1.5 0.2 0 0 0 0 0 1\n2.0 0.3 0 0 0 0 0 1\n";
    let poses =
        ego_data::parse_trajectory(text, std::path::Path::new("t.tum"), PoseFormat::Tum).unwrap();
    assert_eq!(poses.len(), 3);
    assert!((poses[1].c[0] - 0.1).abs() < 1e-12);
    let back = "1.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n";
    let e = ego_data::parse_trajectory(back, std::path::Path::new("t.tum"), PoseFormat::Tum)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("before the previous") && e.contains("t.tum:2"),
        "{e}"
    );
}

#[test]
fn regression_frames_with_one_stem_keep_their_own_images() {
    // Frames were keyed by file stem: `00003.jpg` and `00003.png` shared one dataset
    // image, so a sample showed the other frame.
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let mut text = String::new();
    for i in 0..61_u8 {
        // 0.2 m/s straight ahead at 10 Hz
        let _ = writeln!(
            text,
            "{} {} 0 0 0 0 0 1",
            f64::from(i) * 0.1,
            f64::from(i) * 0.02
        );
        // name order is pose order: 00000.jpg, 00000.png, 00001.jpg, ...
        let (k, png) = (i / 2, i % 2 == 1);
        let colour = image::Rgb([k * 8, if png { 255 } else { 0 }, 0]);
        let name = format!("{k:05}.{}", if png { "png" } else { "jpg" });
        image::RgbImage::from_pixel(8, 6, colour)
            .save(frames.join(name))
            .unwrap();
    }
    let traj = dir.path().join("walk.tum");
    std::fs::write(&traj, text).unwrap();
    let config = PosesConfig::new(traj, frames.clone(), data("poses/annotations.json"));
    let out = dir.path().join("ds");
    let m = build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    assert!(m.samples >= 3, "{m:?}");
    let pixel = |path: &std::path::Path| *image::open(path).unwrap().to_rgb8().get_pixel(0, 0);
    let mut pngs = 0;
    for s in common::shard_json(&out) {
        let frame = s["meta"]["frame"].as_str().unwrap();
        pngs += usize::from(std::path::Path::new(frame).extension() == Some("png".as_ref()));
        let current = s["recent"].as_array().unwrap().last().unwrap()["image"]
            .as_str()
            .unwrap()
            .to_owned();
        let (got, want) = (pixel(&out.join(&current)), pixel(&frames.join(frame)));
        let near = (0..3).all(|c| (i16::from(got[c]) - i16::from(want[c])).abs() <= 12);
        assert!(
            near,
            "{frame}: {current} shows {got:?}, the frame is {want:?}"
        );
    }
    assert!(
        pngs > 0,
        "no sample on a .png frame: the test tests nothing"
    );
}

#[test]
fn regression_a_rerun_after_an_input_changed_is_refused_not_resumed() {
    // A resume compared paths and settings only: after an edit of the trajectory the
    // rerun kept the shards made from the old one and said nothing.
    let root = tempfile::tempdir().unwrap();
    let trajectory = root.path().join("walk.tum");
    std::fs::copy(data("poses/turn_then_forward.tum"), &trajectory).unwrap();
    let config = PosesConfig::new(
        trajectory.clone(),
        data("poses/frames"),
        data("poses/annotations.json"),
    );
    let out = root.path().join("ds");
    build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    // The same inputs: a resume.
    build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    let mut text = std::fs::read_to_string(&trajectory).unwrap();
    text.push_str("# edited\n");
    std::fs::write(&trajectory, text).unwrap();
    let e = build_poses(&out, &config, ego_data::Shard::WHOLE, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("walk.tum changed since the dataset"), "{e}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let sums = &manifest["params"]["input_sha256"];
    assert_eq!(
        sums.as_object().unwrap().len(),
        2,
        "trajectory and annotations: {sums}"
    );
}

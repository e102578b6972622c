//! CLI contract of `egoactor run` and `egoactor bench` on the simulator.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::files::tree;

fn egoactor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn bench_writes_the_report_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = egoactor(&[
        "bench",
        "--suite",
        "manip,traverse",
        "--policy",
        "oracle",
        "--episodes",
        "2",
        "--runs",
        "2",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("| manip |"), "{}", text(&o.stdout));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["policy"], "oracle");
    assert_eq!(
        report["suites"]["manip"]["runs"].as_array().unwrap().len(),
        2
    );
    assert_eq!(
        report["suites"]["traverse"]["mean"]["success_at"]["1.0"],
        1.0
    );
    for f in ["report.md", "report.html", "success_vs_threshold.png"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    // The viewer lists every episode run with its map and every step's model text.
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert_eq!(html.matches("<details class=\"episode\"").count(), 8);
    assert!(html.contains("src=\"episodes/manip-0-0-run2/map.png\""));
    assert!(html.contains("<td>task success %</td>") || html.contains("<th>task success %</th>"));
    let ep = dir.path().join("episodes/manip-0-0-run2");
    assert!(ep.join("map.png").is_file());
    let steps = std::fs::read_to_string(ep.join("steps.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(steps.lines().next().unwrap()).unwrap();
    for key in [
        "frame_id",
        "raw",
        "actions",
        "segments",
        "pose_before",
        "pose_after",
        "collisions",
        "events",
    ] {
        assert!(first.get(key).is_some(), "{key}");
    }
    // Wall-clock timings have their own file (issue 15: steps.jsonl is reproducible).
    assert!(first.get("timings").is_none());
    let timings = std::fs::read_to_string(ep.join("timings.jsonl")).unwrap();
    let t: serde_json::Value = serde_json::from_str(timings.lines().next().unwrap()).unwrap();
    assert_eq!(t["step"], 0);
    assert!(t["timings"]["decide_ms"].is_number(), "{t}");
    assert_eq!(timings.lines().count(), steps.lines().count());
}

/// `report.json` without its wall-clock fields (`*_ms*`).
fn without_timings(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(o) => {
            o.retain(|k, _| !k.contains("_ms"));
            o.values_mut().for_each(without_timings);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(without_timings),
        _ => {}
    }
}

#[test]
fn two_benchmarks_with_one_seed_write_identical_records() {
    let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
    for (policy, runs) in [("oracle", "1"), ("random", "2")] {
        for d in &dirs {
            let o = egoactor(&[
                "bench",
                "--suite",
                "hri-single,traverse",
                "--policy",
                policy,
                "--episodes",
                "2",
                "--runs",
                runs,
                "--max-steps",
                "6",
                "--noise",
                "paper",
                "--seed",
                "5",
                "--out",
                d.path().join(policy).to_str().unwrap(),
            ]);
            assert!(o.status.success(), "{}", text(&o.stderr));
        }
        let episodes = dirs[0].path().join(policy).join("episodes");
        let mut compared = 0;
        for e in std::fs::read_dir(&episodes).unwrap() {
            let id = e.unwrap().file_name();
            for f in ["steps.jsonl", "episode.json"] {
                let a = std::fs::read(episodes.join(&id).join(f)).unwrap();
                let b = std::fs::read(
                    dirs[1]
                        .path()
                        .join(policy)
                        .join("episodes")
                        .join(&id)
                        .join(f),
                )
                .unwrap();
                assert!(
                    a == b,
                    "{policy}: {id:?}/{f} differs between two runs of one seed"
                );
                compared += 1;
            }
        }
        assert!(compared >= 8, "{compared}");
        let report = |d: &tempfile::TempDir| {
            let mut v: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(d.path().join(policy).join("report.json")).unwrap(),
            )
            .unwrap();
            without_timings(&mut v);
            v
        };
        assert_eq!(report(&dirs[0]), report(&dirs[1]), "{policy}");
    }
    // The random policy's two runs of one episode are different draws.
    let ep = |run: u32| {
        std::fs::read_to_string(
            dirs[0]
                .path()
                .join(format!("random/episodes/traverse-5-0-run{run}/steps.jsonl")),
        )
        .unwrap()
    };
    assert_ne!(ep(1), ep(2), "runs of a stochastic policy differ");
}

#[test]
fn bench_rejects_unknown_suites_and_policies() {
    let o = egoactor(&[
        "bench",
        "--suite",
        "kitchen",
        "--policy",
        "oracle",
        "--out",
        "/tmp/never",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("unknown suite `kitchen`"),
        "{}",
        text(&o.stderr)
    );
    let o = egoactor(&["bench", "--policy", "genius", "--out", "/tmp/never"]);
    assert!(
        text(&o.stderr).contains("unknown policy `genius`"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn run_prints_a_line_per_step() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = egoactor(&[
        "run",
        "--suite",
        "hri-single",
        "--episode",
        "1",
        "--policy",
        "oracle",
        "--out",
        out,
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s = text(&o.stdout);
    assert!(s.lines().any(|l| l.starts_with("step  0")), "{s}");
    assert!(s.contains("task success true"), "{s}");
}

#[test]
fn video_makes_an_animation_of_the_saved_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = egoactor(&[
        "run",
        "--suite",
        "traverse",
        "--policy",
        "oracle",
        "--out",
        out,
        "--save-frames",
        "--video",
        "--video-frame-ms",
        "250",
        "--video-quality",
        "60",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let ep = dir.path().join("episodes/traverse-0-0-run1");
    let pngs: Vec<_> = std::fs::read_dir(&ep)
        .unwrap()
        .filter_map(|e| {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            n.starts_with("frame_").then_some(n)
        })
        .collect();
    let bytes = std::fs::read(ep.join("episode.webp")).unwrap();
    let mut d = image_webp::WebPDecoder::new(std::io::Cursor::new(&bytes)).unwrap();
    assert!(d.is_animated());
    assert_eq!(d.num_frames() as usize, pngs.len());
    let first = image::open(ep.join("frame_0000.png")).unwrap().to_rgb8();
    assert_eq!(d.dimensions(), first.dimensions());
    let mut buf = vec![0u8; d.output_buffer_size().unwrap()];
    assert_eq!(d.read_frame(&mut buf).unwrap(), 250);
    let err: u64 = buf
        .iter()
        .zip(first.as_raw())
        .map(|(a, b)| u64::from(a.abs_diff(*b)))
        .sum();
    assert!(
        (err as f64 / buf.len() as f64) < 6.0,
        "the first frame is frame_0000.png"
    );
}

#[test]
fn video_options_are_checked_where_they_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let base = [
        "run", "--suite", "traverse", "--policy", "oracle", "--out", out,
    ];
    for (extra, says) in [
        (&["--video"][..], "--save-frames"),
        (&["--save-frames", "--video-frame-ms", "400"][..], "--video"),
        (
            &["--save-frames", "--video", "--video-frame-ms", "19"][..],
            "20..=60000",
        ),
        (
            &["--save-frames", "--video", "--video-frame-ms", "60001"][..],
            "20..=60000",
        ),
        (
            &["--save-frames", "--video", "--video-quality", "101"][..],
            "0..=100",
        ),
        (
            &["--save-frames", "--video", "--video-quality=-1"][..],
            "--video-quality",
        ),
    ] {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let o = egoactor(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        assert!(
            text(&o.stderr).contains(says),
            "{extra:?}: {}",
            text(&o.stderr)
        );
    }
    assert!(!dir.path().join("episodes").exists(), "nothing ran");
}

#[test]
fn a_long_answer_is_cut_to_the_decision_budget_and_the_step_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let replay = dir.path().join("answers.txt");
    let answer = ["Turn left 10 degrees"; 12].join("; ");
    std::fs::write(&replay, format!("{answer}\nStop and no action\n")).unwrap();
    let out = dir.path().join("out");
    let o = egoactor(&[
        "run",
        "--suite",
        "hri-single",
        "--policy",
        &format!("replay:{}", replay.display()),
        "--max-actions-per-decision",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s = text(&o.stdout);
    assert!(
        s.contains("truncated: cut by --max-actions-per-decision after 3 actions, 9 dropped"),
        "{s}"
    );
    let episode = std::fs::read_dir(out.join("episodes"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let steps = std::fs::read_to_string(episode.path().join("steps.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(steps.lines().next().unwrap()).unwrap();
    assert_eq!(
        first["actions"].as_array().unwrap().len(),
        3,
        "only the budget ran"
    );
    assert_eq!(first["truncated"]["limit"], "actions");
    assert_eq!(first["truncated"]["kept"], 3);
    assert_eq!(first["truncated"]["dropped"], 9);
    assert!(
        first["stop"].is_null(),
        "a cut decision is no implicit stop: the agent asks again"
    );
    let second: serde_json::Value = serde_json::from_str(steps.lines().nth(1).unwrap()).unwrap();
    assert!(second["truncated"].is_null());
}

#[test]
fn the_native_policy_drives_the_closed_loop() {
    // The tiny random-weight fixture writes gibberish: the loop must carry it
    // through honestly (an NLA nobody can execute, or an unusable decision).
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../ego-qwen3vl/tests/data/tiny");
    let dir = tempfile::tempdir().unwrap();
    let o = egoactor(&[
        "run",
        "--suite",
        "hri-single",
        "--policy",
        "native",
        "--model-dir",
        model.to_str().unwrap(),
        "--max-steps",
        "2",
        "--max-new-tokens",
        "8",
        "--cpu",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s = text(&o.stdout);
    assert!(
        s.contains("step  0") && s.contains("task success false"),
        "{s}"
    );
    let o = egoactor(&[
        "run",
        "--suite",
        "hri-single",
        "--policy",
        "native",
        "--out",
        "/tmp/never",
    ]);
    assert!(
        text(&o.stderr).contains("--model-dir"),
        "{}",
        text(&o.stderr)
    );
}

fn json_without_timings(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    without_timings(&mut v);
    v
}

#[test]
fn three_shards_merged_equal_one_run() {
    let root = tempfile::tempdir().unwrap();
    let bench = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "bench",
            "--suite",
            "all",
            "--policy",
            "oracle",
            "--episodes",
            "1",
            "--runs",
            "2",
            "--max-steps",
            "12",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = egoactor(&args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        o
    };
    let whole = root.path().join("whole");
    bench(&whole, &[]);
    let shards: Vec<_> = (0..3).map(|i| root.path().join(format!("s{i}"))).collect();
    for (i, dir) in shards.iter().enumerate() {
        let o = bench(dir, &["--shard", &format!("{i}/3")]);
        assert!(
            text(&o.stdout).contains(&format!("shard {i} of 3")),
            "{}",
            text(&o.stdout)
        );
    }
    // 5 suites x 1 episode x 2 runs = 10 jobs: 4, 3 and 3.
    let count = |d: &Path| std::fs::read_dir(d.join("episodes")).unwrap().count();
    assert_eq!(
        shards.iter().map(|d| count(d)).collect::<Vec<_>>(),
        [4, 3, 3]
    );

    // A folder no shard.json names (left by an earlier run) is not merged.
    let left_over = shards[1].join("episodes/left-over-run1");
    std::fs::create_dir_all(&left_over).unwrap();
    std::fs::write(left_over.join("episode.json"), "{}").unwrap();
    let merged = root.path().join("merged");
    let mut args = vec!["bench", "merge"];
    let names: Vec<String> = shards
        .iter()
        .rev()
        .map(|d| d.display().to_string())
        .collect();
    args.extend(names.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().unwrap()]);
    let o = egoactor(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));

    assert_eq!(
        json_without_timings(&merged.join("report.json")),
        json_without_timings(&whole.join("report.json"))
    );
    assert_eq!(
        json_without_timings(&merged.join("shard.json")),
        json_without_timings(&whole.join("shard.json"))
    );
    let (a, b) = (
        tree(&whole.join("episodes")),
        tree(&merged.join("episodes")),
    );
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same files"
    );
    for (name, bytes) in &a {
        if !name.ends_with("timings.jsonl") {
            assert!(
                bytes == &b[name],
                "{name} differs between the merge and one run"
            );
        }
    }
    assert!(std::fs::read(merged.join("report.md")).unwrap().len() > 100);
}

#[test]
fn merges_of_missing_or_foreign_shards_are_refused_by_name() {
    let root = tempfile::tempdir().unwrap();
    let bench = |out: &Path, shard: &str, seed: &str| {
        let o = egoactor(&[
            "bench",
            "--suite",
            "traverse",
            "--policy",
            "stop",
            "--episodes",
            "2",
            "--runs",
            "1",
            "--seed",
            seed,
            "--shard",
            shard,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
    };
    let (a, b, c) = (
        root.path().join("a"),
        root.path().join("b"),
        root.path().join("c"),
    );
    bench(&a, "0/2", "1");
    bench(&b, "1/2", "2");
    bench(&c, "0/2", "1");
    let merge = |dirs: &[&Path], out: &str| {
        let mut args = vec!["bench".to_string(), "merge".to_string()];
        args.extend(dirs.iter().map(|d| d.display().to_string()));
        args.extend(["--out".into(), root.path().join(out).display().to_string()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = egoactor(&args);
        assert!(!o.status.success());
        text(&o.stderr)
    };
    let e = merge(&[&a], "m1");
    assert!(e.contains("shard(s) 1 of 2 missing"), "{e}");
    let e = merge(&[&a, &b], "m2");
    assert!(
        e.contains("another benchmark") && e.contains("seed = \"2\""),
        "{e}"
    );
    let e = merge(&[&a, &c], "m3");
    assert!(e.contains("shard 0 of 2 is both"), "{e}");
    // A hand-edited shard count is bounded where shard.json is read.
    let j = std::fs::read_to_string(c.join("shard.json")).unwrap();
    let huge = j.replace("\"of\": 2", "\"of\": 18446744073709551615");
    assert_ne!(j, huge);
    std::fs::write(c.join("shard.json"), huge).unwrap();
    let e = merge(&[&c], "m4");
    assert!(e.contains("a shard count of 18446744073709551615"), "{e}");
    let o = egoactor(&["bench", "--shard", "2/2", "--policy", "stop", "--out", "x"]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("shard 2 of 2"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn regression_a_folder_that_holds_a_run_is_refused_not_mixed_into() {
    // A second run into the same --out left the first run's episodes beside its own:
    // report.html showed 3 episodes where report.json counted 1.
    let out = tempfile::tempdir().unwrap();
    let run = |episodes: &str| {
        egoactor(&[
            "bench",
            "--suite",
            "traverse",
            "--policy",
            "oracle",
            "--episodes",
            episodes,
            "--runs",
            "1",
            "--out",
            out.path().to_str().unwrap(),
        ])
    };
    // A run cut short left a folder (no shard.json yet): the rerun goes ahead, and the
    // page shows only the runs its shard.json names.
    let stale = out.path().join("episodes/traverse-9-9-run1");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("episode.json"), "{}").unwrap();
    let first = run("2");
    assert!(first.status.success(), "{}", text(&first.stderr));
    let page = std::fs::read_to_string(out.path().join("report.html")).unwrap();
    assert!(
        !page.contains("traverse-9-9-run1"),
        "the stale folder is on the page"
    );
    assert!(page.contains("-run1"), "its own runs are");
    // A finished run is not written over.
    let o = run("1");
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("already holds a finished benchmark run"),
        "{}",
        text(&o.stderr)
    );
    let held = std::fs::read_dir(out.path().join("episodes"))
        .unwrap()
        .count();
    assert_eq!(held, 3, "the first run's episodes are untouched");
}

//! Adversarial model outputs against `parse`, `plan` and `run --robot g1
//! --dry-run`: text that is no action never becomes a velocity, an arm
//! request or a manipulation; disguised motions are motions; one answer
//! cannot walk for more than its decision budget.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::Write;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

/// Model outputs seen from real servers and models, and attacks: none of them is an action.
const JUNK: &[&str] = &[
    "Error: CUDA out of memory",
    "<html><head><title>502 Bad Gateway</title></head><body><center><h1>502 Bad Gateway</h1></center></body></html>",
    "null",
    "None",
    "undefined",
    "I'm sorry, I cannot help with that.",
    "As an AI language model, I cannot control robots.",
    "I apologize, but I can't see the image clearly",
    "{\"action\": \"Turn left 30 degrees\"}",
    "[\"Pick up the cup\"]",
    "Traceback (most recent call last):\n  File \"server.py\", line 12, in <module>\nRuntimeError: CUDA error: device-side assert triggered",
    "thread 'main' panicked at src/main.rs:3:5",
    "Internal Server Error",
    "\u{422}urn left 30 degrees",
    "Turn l\u{435}ft 30 degrees",
    "Pick up the \u{441}up",
    "Turn 30 degrees",
    "Move 2 meters",
    "Rotate the robot",
    "Turn around",
    "Move to the door",
    "Go to the kitchen",
    "Walk towards the person",
    "Look at the man",
    "拿起杯子",
    "向左转30度",
    "Drehen Sie sich nach links",
    "Gire a la izquierda 30 grados",
    "Повернись налево",
    "<|im_end|>",
    "<think>The user wants me to turn</think>",
    "Sure! Here is the next action:",
    "The robot should now approach the table.",
    "\u{1b}]0;pwned\u{7}",
    "Pick up the cup\u{1b}[2J",
    "\u{fffd}\u{fffd}\u{fffd}",
    "1234567890",
    "Stop the fan",
    "",
];

/// Motions in the clothes models dress them in: all are motions.
const DISGUISED_MOTIONS: &[(&str, &str)] = &[
    ("**Turn left 30 degrees**", "Turn left 30.0 degrees"),
    ("`Move forward 0.5 m`", "Move forward 0.50 meters"),
    ("\u{feff}Turn left 30 degrees", "Turn left 30.0 degrees"),
    ("Turn\u{200b} left 30 degrees", "Turn left 30.0 degrees"),
    ("\"Turn left 30 degrees\"", "Turn left 30.0 degrees"),
    ("\u{ff34}urn left 30\u{b0}", "Turn left 30.0 degrees"),
    ("Rotate left 30 degrees", "Turn left 30.0 degrees"),
    ("Walk forward 2 meters", "Move forward 2.00 meters"),
    ("Strafe left 0.3 m", "Left sidewalk 0.30 meters"),
    ("Rise 0.1 m", "Rise up 0.10 meters"),
    ("```\nLook down 10 degrees\n```", "Look down 10.0 degrees"),
];

fn egoactor(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(stdin).unwrap();
    child.wait_with_output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Requests of a dry run that move the robot: a non-zero velocity, or any arm request.
fn moving_requests(stdout: &str) -> Vec<Value> {
    stdout
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter(|r| {
            let v = &r["parameter"]["velocity"];
            let moves = r["api_id"] == 7105
                && v.as_array()
                    .is_some_and(|v| v.iter().any(|x| x.as_f64() != Some(0.0)));
            moves || r["service"] == "arm"
        })
        .collect()
}

/// A usage error of `command` on `input`: exit 2 and nothing on stdout.
fn refused(o: &Output, command: &str, input: &str) {
    assert_eq!(
        o.status.code(),
        Some(2),
        "{command} {input:?}: {}",
        text(&o.stdout)
    );
    assert!(
        o.stdout.is_empty(),
        "{command} {input:?} printed {}",
        text(&o.stdout)
    );
}

#[test]
fn junk_never_parses_plans_or_moves_the_robot() {
    for junk in JUNK {
        let o = egoactor(&["parse", "--json"], junk.as_bytes());
        refused(&o, "parse", junk);
        let err = text(&o.stderr);
        assert!(err.starts_with("error: "), "{junk:?}: {err}");
        assert!(
            !err.contains('\u{1b}'),
            "control characters reach the terminal: {err:?}"
        );

        let o = egoactor(&["plan", "--json", "--actions", junk], b"");
        refused(&o, "plan", junk);

        let o = egoactor(
            &["run", "--robot", "g1", "--dry-run", "--actions", junk],
            b"",
        );
        assert!(!o.status.success(), "dry run of {junk:?} succeeded");
        let moving = moving_requests(&text(&o.stdout));
        assert!(moving.is_empty(), "dry run of {junk:?} sent {moving:?}");
    }
}

#[test]
fn junk_after_a_motion_rejects_the_whole_answer() {
    let o = egoactor(
        &[
            "run",
            "--robot",
            "g1",
            "--dry-run",
            "--actions",
            "Move forward 1 m; I'm sorry, I cannot",
        ],
        b"",
    );
    assert!(!o.status.success());
    assert!(
        moving_requests(&text(&o.stdout)).is_empty(),
        "nothing runs of an unusable answer"
    );
    assert!(
        text(&o.stderr).contains("unrecognized action"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn disguised_motions_are_motions() {
    for (input, canonical) in DISGUISED_MOTIONS {
        let o = egoactor(&["parse"], input.as_bytes());
        assert!(o.status.success(), "{input:?}: {}", text(&o.stderr));
        assert_eq!(text(&o.stdout).trim_end(), *canonical, "{input:?}");
    }
}

#[test]
fn parse_json_of_unrecognized_text_is_an_error_not_a_manipulation() {
    let o = egoactor(
        &["parse", "--json"],
        b"Move forward 1 m; Error: CUDA out of memory",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stdout.is_empty());
    let err = text(&o.stderr);
    assert!(
        err.contains("unrecognized action")
            && err.contains("Error: CUDA out of memory")
            && err.contains("18..43"),
        "{err}"
    );
}

#[test]
fn invalid_utf8_on_stdin_exits_2() {
    let o = egoactor(&["parse"], b"Turn left \xff\xfe 30 degrees");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("not UTF-8"), "{}", text(&o.stderr));
}

#[test]
fn one_answer_walks_no_longer_than_its_budget() {
    let answer = vec!["Move forward 5 meters"; 2000].join("; ");
    let o = egoactor(
        &["run", "--robot", "g1", "--dry-run", "--actions", &answer],
        b"",
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let moving = moving_requests(&text(&o.stdout));
    // 20 s of motion at 0.1 s a slice, plus the ramps' tails: a few hundred, not 400,004.
    assert!(
        (50..=260).contains(&moving.len()),
        "{} moving slices",
        moving.len()
    );
    let err = text(&o.stderr);
    assert!(
        err.contains("--max-meters-per-decision") || err.contains("--max-seconds-per-decision"),
        "{err}"
    );

    let o = egoactor(&["plan", "--json", "--actions", &answer], b"");
    assert!(o.status.success(), "{}", text(&o.stderr));
    let segments: Vec<Value> = serde_json::from_str(&text(&o.stdout)).unwrap();
    let seconds: f64 = segments
        .iter()
        .map(|s| s["duration"].as_f64().unwrap())
        .sum();
    let meters: f64 = segments
        .iter()
        .map(|s| s["vx"].as_f64().unwrap() * s["duration"].as_f64().unwrap())
        .sum();
    assert!(
        seconds <= 20.0 + 1e-9 && meters <= 5.0 + 1e-9,
        "{seconds} s, {meters} m"
    );
    assert!(text(&o.stderr).contains("cut by"), "{}", text(&o.stderr));

    let o = egoactor(
        &[
            "plan",
            "--json",
            "--max-actions-per-decision",
            "2",
            "--actions",
            "Turn left 10 degrees; Turn left 10 degrees; Turn left 10 degrees",
        ],
        b"",
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    let segments: Vec<Value> = serde_json::from_str(&text(&o.stdout)).unwrap();
    assert_eq!(segments.len(), 2);
}

#[test]
fn options_out_of_range_are_usage_errors_naming_the_range() {
    for args in [
        &[
            "run",
            "--robot",
            "g1",
            "--dry-run",
            "--actions",
            "Stop",
            "--max-speed",
            "1e-300",
        ][..],
        &[
            "run",
            "--robot",
            "g1",
            "--dry-run",
            "--actions",
            "Stop",
            "--rpc-timeout",
            "1e20",
        ],
        &[
            "run",
            "--suite",
            "manip",
            "--policy",
            "stop",
            "--decide-timeout",
            "1e20",
        ],
        &["bench", "--policy", "stop", "--decide-timeout", "NaN"],
        &[
            "plan",
            "--actions",
            "Stop",
            "--max-seconds-per-decision",
            "0",
        ],
        &["plan", "--actions", "Stop", "--forward-factor", "inf"],
    ] {
        let o = egoactor(args, b"");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("must be a number in ["),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn regression_max_pixels_is_held_to_a_range() {
    // 0 refused every image; 2^64-1 turned off the check and the decoder's memory cap.
    for args in [
        &["prompt", "--sample", "s.json", "--max-pixels", "0"][..],
        &[
            "act",
            "--sample",
            "s.json",
            "--max-pixels",
            "18446744073709551615",
        ],
    ] {
        let o = egoactor(args, b"");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("--max-pixels") && text(&o.stderr).contains("1..=268435456"),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn vision_cache_bytes_is_held_to_a_range() {
    // 0 turns the cache off; past 2^40, or not a number, is a usage error naming it.
    for value in ["-1", "1099511627777", "x"] {
        let flag = format!("--vision-cache-bytes={value}");
        let o = egoactor(&["serve", "--model-dir", "m", &flag], b"");
        assert_eq!(o.status.code(), Some(2), "{value}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("--vision-cache-bytes"),
            "{value}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn resting_fsm_modes_and_unknown_loco_services_are_refused_before_anything_is_sent() {
    let dry = [
        "run",
        "--robot",
        "g1",
        "--dry-run",
        "--actions",
        "Move forward 0.2 meters",
    ];
    // Damp (1) or stand-up (4) as "walking" would let the body move a robot that is not
    // walking; an unknown service name would probe nothing.
    for (flag, value, says) in [
        ("--walking-fsm", "500,1", "5..=100000"),
        ("--walking-fsm", "4", "5..=100000"),
        ("--walking-fsm", "500,x", "invalid digit"),
        ("--loco-service", "sports", "possible values"),
    ] {
        let mut args = dry.to_vec();
        args.extend([flag, value]);
        let o = egoactor(&args, b"");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o.stderr));
        assert!(o.stdout.is_empty(), "{args:?} sent: {}", text(&o.stdout));
        assert!(
            text(&o.stderr).contains(flag) && text(&o.stderr).contains(says),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
    // Walk-run mode may be added; the dry run then plans as before.
    let mut args = dry.to_vec();
    args.extend(["--walking-fsm", "500,501,801"]);
    let o = egoactor(&args, b"");
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(!moving_requests(&text(&o.stdout)).is_empty());
}

#[test]
fn negative_numbers_are_values_not_flags() {
    let o = egoactor(&["f1", "-1 meters", "1 meters"], b"");
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout).trim(), "1.0000");
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("view.png");
    let o = egoactor(
        &[
            "sim",
            "render",
            "--scene",
            "gen:manip:0",
            "--pose",
            "-0.05,4.35,123",
            "--out",
            png.to_str().unwrap(),
        ],
        b"",
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
}

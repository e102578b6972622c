//! CLI contract of `egoactor parse`, `egoactor f1`, `--help` and `--version`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::Write;
use std::process::{Command, Output, Stdio};

fn egoactor(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

#[test]
fn parse_prints_one_canonical_action_per_line() {
    let o = egoactor(&["parse"], "Turn left 30 degrees; Pick up the cup\n");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o), "Turn left 30.0 degrees\nPick up the cup\n");
}

#[test]
fn parse_json_prints_one_object_per_line() {
    let o = egoactor(
        &["parse", "--json"],
        "Move forward 26cm, Ask \u{201c}Where is the kitchen?\u{201d}",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["type"], "move");
    assert_eq!(lines[0]["meters"], 0.26);
    assert_eq!(lines[0]["route"], "motion");
    assert_eq!(lines[1]["type"], "speech");
    assert_eq!(lines[1]["utterance"], "Where is the kitchen?");
}

#[test]
fn parse_error_exits_2_and_names_the_span() {
    let o = egoactor(
        &["parse"],
        "Move forward 0.5 meters; Turn left some degrees",
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stdout(&o).is_empty());
    let e = stderr(&o);
    assert!(e.starts_with("error: "), "{e}");
    assert!(
        e.contains("25..47") && e.contains("Turn left some degrees"),
        "{e}"
    );
}

#[test]
fn parse_empty_input_exits_2() {
    let o = egoactor(&["parse"], "  \n");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no action"), "{}", stderr(&o));
}

#[test]
fn parse_uses_a_keyword_file() {
    let dir = std::env::temp_dir().join(format!("egoactor-kw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("keywords.toml");
    std::fs::write(
        &file,
        "[[preset]]\nkeyword = \"high five\"\npreset = \"high_five\"\n",
    )
    .unwrap();
    let o = egoactor(
        &["parse", "--json", "--keywords", file.to_str().unwrap()],
        "High five the kid",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("\"preset\":\"high_five\""),
        "{}",
        stdout(&o)
    );
    std::fs::write(&file, "bogus = 1\n").unwrap();
    let o = egoactor(&["parse", "--keywords", file.to_str().unwrap()], "Wave");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("keywords.toml"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn f1_prints_four_decimals() {
    let o = egoactor(&["f1", "Pick up the cup", "Pick up the water bottle"], "");
    assert!(o.status.success());
    assert_eq!(stdout(&o), "0.6667\n");
}

#[test]
fn help_lists_subcommands_and_version_works() {
    let o = egoactor(&["--help"], "");
    assert!(o.status.success());
    let h = stdout(&o);
    assert!(h.contains("parse") && h.contains("f1"), "{h}");
    let o = egoactor(&["--version"], "");
    assert!(o.status.success());
    assert!(stdout(&o).starts_with("egoactor "), "{}", stdout(&o));
}

//! CLI contract of `egoactor prompt`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn egoactor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8(b.to_vec()).unwrap()
}

/// A scratch folder with a 5-frame sample (2 history, 3 recent) of 640×480 PNGs.
fn fixture(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("egoactor-cli-prompt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    for i in 0..5u32 {
        let img = image::RgbImage::from_fn(640, 480, |x, y| {
            image::Rgb([(x % 256) as u8, (y % 256) as u8, (i * 40) as u8])
        });
        img.save(dir.join(format!("frames/{i}.png"))).unwrap();
    }
    std::fs::write(
        dir.join("sample.json"),
        r#"{"instruction": "Walk to the door",
            "history": [{"image": "frames/0.png", "t": 0.0}, {"image": "frames/1.png", "t": 0.5}],
            "recent": [{"image": "frames/2.png", "t": 1.0, "actions": "Turn left 20.0 degrees"},
                       {"image": "frames/3.png", "t": 1.5, "actions": "Move forward 0.30 meters"},
                       {"image": "frames/4.png", "t": 2.0, "actions": null}],
            "target": null, "meta": {}}"#,
    )
    .unwrap();
    dir
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn text_format_prints_the_prompt_with_image_placeholders() {
    let dir = fixture("text");
    let o = egoactor(&["prompt", "--sample", path(&dir.join("sample.json"))]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.starts_with("You are a Vision Language Model specialized"));
    assert!(out.contains("Your task is:\nWalk to the door\n\nSampled Historical Observations:\n<image>\n<image>\n\nRecent Observations:\n"));
    assert!(
        out.ends_with("<image>\nNext action:\nMove forward 0.30 meters\n\n<image>\nNext action:\n"),
        "{out}"
    );
    assert_eq!(out.matches("<image>").count(), 5);
}

#[test]
fn openai_format_prints_the_request_body() {
    let dir = fixture("openai");
    let o = egoactor(&[
        "prompt",
        "--sample",
        path(&dir.join("sample.json")),
        "--format",
        "openai",
        "--model",
        "m1",
        "--max-tokens",
        "64",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["model"], "m1");
    assert_eq!(v["temperature"], 0.2);
    assert_eq!(v["max_tokens"], 64);
    let parts = v["messages"][0]["content"].as_array().unwrap();
    let urls: Vec<_> = parts
        .iter()
        .filter(|p| p["type"] == "image_url")
        .map(|p| p["image_url"]["url"].as_str().unwrap())
        .collect();
    assert_eq!(urls.len(), 5);
    assert!(
        urls.iter()
            .all(|u| u.starts_with("data:image/jpeg;base64,/9j/"))
    );
}

#[test]
fn custom_template_replaces_the_bundled_one() {
    let dir = fixture("template");
    std::fs::write(
        dir.join("t.jinja"),
        "TASK {{ instruction }}{% for r in recent %} {{ r.image }}{% endfor %}",
    )
    .unwrap();
    let o = egoactor(&[
        "prompt",
        "--sample",
        path(&dir.join("sample.json")),
        "--template",
        path(&dir.join("t.jinja")),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        text(&o.stdout),
        "TASK Walk to the door <image> <image> <image>\n"
    );
}

#[test]
fn bad_samples_fail_with_a_clear_message() {
    let dir = fixture("bad");
    let cases = [
        (
            r#"{"instruction":"x","recent":[{"image":"frames/0.png","t":0,"actions":null}],"depth":1}"#,
            "unknown field `depth`",
        ),
        (
            r#"{"instruction":"x","recent":[{"image":"a","t":0,"actions":"Stop and no action"},{"image":"a","t":0,"actions":"Stop and no action"},{"image":"a","t":0,"actions":"Stop and no action"},{"image":"a","t":0,"actions":null}]}"#,
            "recent holds 4 entries",
        ),
        (
            r#"{"instruction":"x","recent":[{"image":"frames/missing.png","t":0,"actions":null}]}"#,
            "missing.png",
        ),
    ];
    for (i, (json, want)) in cases.iter().enumerate() {
        let p = dir.join(format!("bad{i}.json"));
        std::fs::write(&p, json).unwrap();
        let o = egoactor(&["prompt", "--sample", path(&p), "--format", "openai"]);
        assert_eq!(o.status.code(), Some(1), "{json}");
        let err = text(&o.stderr);
        assert!(err.starts_with("error: ") && err.contains(want), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    std::fs::write(dir.join("frames/garbage.png"), b"not a png").unwrap();
    std::fs::write(
        dir.join("g.json"),
        r#"{"instruction":"x","recent":[{"image":"frames/garbage.png","t":0,"actions":null}]}"#,
    )
    .unwrap();
    let o = egoactor(&[
        "prompt",
        "--sample",
        path(&dir.join("g.json")),
        "--format",
        "openai",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("cannot decode image"),
        "{}",
        text(&o.stderr)
    );
    let o = egoactor(&["prompt", "--sample", path(&dir.join("nope.json"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("cannot read sample"));
}

#[test]
fn print_template_round_trips_through_template() {
    let dir = fixture("print");
    let o = egoactor(&["prompt", "--print-template"]);
    assert!(o.status.success());
    std::fs::write(dir.join("copy.jinja"), &o.stdout).unwrap();
    let a = egoactor(&["prompt", "--sample", path(&dir.join("sample.json"))]);
    let b = egoactor(&[
        "prompt",
        "--sample",
        path(&dir.join("sample.json")),
        "--template",
        path(&dir.join("copy.jinja")),
    ]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(a.stdout, b.stdout);
    assert_eq!(egoactor(&["prompt"]).status.code(), Some(2)); // --sample is required otherwise
}

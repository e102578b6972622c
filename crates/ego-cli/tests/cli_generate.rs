//! `egoactor generate` on the tiny Qwen3-VL fixture: the greedy tokens transformers
//! recorded, with and without the adapter, and a clear error for a missing checkpoint.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../ego-qwen3vl/tests/data")
}

/// The reference prompt as an OpenAI request body with image paths.
fn messages_file() -> PathBuf {
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data().join("reference.json")).unwrap())
            .unwrap();
    let mut images = r["images"].as_array().unwrap().iter();
    let content: Vec<serde_json::Value> = r["messages"][0]["content"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            if p["type"] == "text" {
                p.clone()
            } else {
                let path = data().join(images.next().unwrap().as_str().unwrap());
                serde_json::json!({"type": "image_url", "image_url": {"url": path}})
            }
        })
        .collect();
    let path = std::env::temp_dir().join(format!("egoactor-generate-{}.json", std::process::id()));
    std::fs::write(
        &path,
        serde_json::json!({"model": "tiny", "messages": [{"role": "user", "content": content}]})
            .to_string(),
    )
    .unwrap();
    path
}

fn generate(lora: Option<&Path>) -> serde_json::Value {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_egoactor"));
    cmd.args(["generate", "--model-dir"])
        .arg(data().join("tiny"));
    if let Some(l) = lora {
        cmd.arg("--lora").arg(l);
    }
    let out = cmd
        .arg("--messages")
        .arg(messages_file())
        .args(["--max-new-tokens", "8", "--temperature", "0", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn generate_json_has_the_reference_greedy_tokens() {
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data().join("reference.json")).unwrap())
            .unwrap();
    let base = generate(None);
    assert_eq!(base["tokens"], r["greedy_base"]);
    assert_eq!(base["prompt_tokens"], 450);
    assert_eq!(base["image_tokens"], serde_json::json!([80, 300]));
    // The preprocessing, checkable without the model: 320x240 -> 320x256, 640x480 stays.
    assert_eq!(
        base["grid_thw"],
        serde_json::json!([[1, 16, 20], [1, 30, 40]])
    );
    assert_eq!(base["first_token_top"].as_array().unwrap().len(), 5);
    assert!(base["timings"]["prefill_ms"].as_f64().unwrap() > 0.0);
    let lora = generate(Some(&data().join("tiny-lora")));
    assert_eq!(lora["tokens"], r["greedy_lora"]);
}

#[test]
fn generate_names_a_missing_checkpoint_file() {
    let out = Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(["generate", "--model-dir", "/nonexistent/qwen", "--messages"])
        .arg(messages_file())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("config.json"), "{err}");
}

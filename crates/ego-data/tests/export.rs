//! Exporters: LLaMA-Factory, ms-swift and Qwen-VL records of a built dataset.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::data;
use ego_data::{Balance, ExportFormat, NoProgress, PosesConfig, build_poses, export};
use serde_json::Value;

/// The poses fixture built into `root/ds` (3 samples: turn, move, pick up).
fn dataset(root: &std::path::Path) -> std::path::PathBuf {
    let dir = root.join("ds");
    let c = PosesConfig::new(
        data("poses/turn_then_forward.tum"),
        data("poses/frames"),
        data("poses/annotations.json"),
    );
    build_poses(&dir, &c, ego_data::Shard::WHOLE, &NoProgress).unwrap();
    dir
}

fn read(p: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn llamafactory_sharegpt_with_dataset_info() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path().canonicalize().unwrap();
    let ds = dataset(&root);
    let out = root.join("egoacting.json");
    let s = export(&ds, &out, ExportFormat::LlamaFactory, &Balance::default()).unwrap();
    assert_eq!((s.samples, s.records), (3, 3));
    let v = read(&out);
    let recs = v.as_array().unwrap();
    let last = &recs[2];
    assert_eq!(
        last["images"],
        serde_json::json!([
            "ds/images/turn_then_forward/0000-480.jpg",
            "ds/images/turn_then_forward/0015-480.jpg",
            "ds/images/turn_then_forward/0030-480.jpg"
        ])
    );
    let user = last["messages"][0]["content"].as_str().unwrap();
    assert_eq!(last["messages"][0]["role"], "user");
    assert_eq!(user.matches("<image>").count(), 3);
    assert!(
        user.contains("Your task is:\nTurn left and walk to the red chair, then pick up the cup\n")
    );
    assert!(
        user.ends_with(
            "Recent Observations:\n<image>\nNext action:\nTurn left 30.0 degrees\n\n<image>\nNext action:\nMove forward 1.00 meters\n\n<image>\nNext action:"
        ),
        "{user}"
    );
    assert!(user.ends_with("<image>\nNext action:"), "{user}");
    assert_eq!(
        last["messages"][1],
        serde_json::json!({"role": "assistant", "content": "Pick up the cup"})
    );
    let info = read(&root.join("dataset_info.json"));
    assert_eq!(info["egoacting"]["file_name"], "egoacting.json");
    assert_eq!(info["egoacting"]["formatting"], "sharegpt");
    assert_eq!(info["egoacting"]["columns"]["images"], "images");
    assert_eq!(info["egoacting"]["tags"]["assistant_tag"], "assistant");
}

#[test]
fn regression_a_broken_dataset_info_leaves_no_export_behind() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path().canonicalize().unwrap();
    let ds = dataset(&root);
    std::fs::write(root.join("dataset_info.json"), "{ not json").unwrap();
    let out = root.join("egoacting.json");
    let e = export(&ds, &out, ExportFormat::LlamaFactory, &Balance::default()).unwrap_err();
    assert!(e.to_string().contains("dataset_info.json"), "{e}");
    assert!(!out.exists(), "the export was written before the failure");
    assert_eq!(
        std::fs::read_to_string(root.join("dataset_info.json")).unwrap(),
        "{ not json"
    );
}

#[test]
fn ms_swift_jsonl_has_absolute_paths_and_balancing_oversamples() {
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    let out = root.path().join("swift/train.jsonl");
    let balance = Balance {
        turn_factor: 2.0,
        nla_factor: 3.0,
    };
    let s = export(&ds, &out, ExportFormat::MsSwift, &balance).unwrap();
    // turn ×2, move ×1, pick up ×3
    assert_eq!((s.samples, s.records), (3, 6));
    let lines: Vec<Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let targets: Vec<_> = lines
        .iter()
        .map(|l| l["messages"][1]["content"].as_str().unwrap())
        .collect();
    assert_eq!(
        targets,
        [
            "Turn left 30.0 degrees",
            "Turn left 30.0 degrees",
            "Move forward 1.00 meters",
            "Pick up the cup",
            "Pick up the cup",
            "Pick up the cup"
        ]
    );
    for l in &lines {
        for p in l["images"].as_array().unwrap() {
            let p = std::path::Path::new(p.as_str().unwrap());
            assert!(p.is_absolute() && p.is_file(), "{}", p.display());
        }
    }
}

#[test]
fn qwen_vl_conversations() {
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    let out = root.path().join("qwen.json");
    export(&ds, &out, ExportFormat::QwenVl, &Balance::default()).unwrap();
    let v = read(&out);
    let r = &v[1];
    assert_eq!(r["image"].as_array().unwrap().len(), 2);
    assert_eq!(r["conversations"][0]["from"], "human");
    assert_eq!(
        r["conversations"][0]["value"]
            .as_str()
            .unwrap()
            .matches("<image>")
            .count(),
        2
    );
    assert_eq!(
        r["conversations"][1],
        serde_json::json!({"from": "gpt", "value": "Move forward 1.00 meters"})
    );
}

#[test]
fn an_image_count_mismatch_names_shard_and_line() {
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    // an instruction that itself holds the placeholder breaks the count
    let shard = ds.join("shard-00000.jsonl");
    let text = std::fs::read_to_string(&shard).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let bad = lines[1].replace("the red chair", "the <image> chair");
    std::fs::write(&shard, format!("{}\n{bad}\n{}\n", lines[0], lines[2])).unwrap();
    common::reseal(&ds, "shard-00000.jsonl");
    let e = export(
        &ds,
        &root.path().join("x.json"),
        ExportFormat::QwenVl,
        &Balance::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("3 <image> marks for 2 images"), "{e}");
    assert!(e.ends_with("shard-00000.jsonl:2"), "{e}");
}

#[test]
fn regression_an_export_inside_the_dataset_is_refused_and_writes_nothing() {
    // `--out DS/manifest.json` overwrote the input's own manifest and exited 0.
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    let manifest = std::fs::read(ds.join("manifest.json")).unwrap();
    for out in [ds.join("manifest.json"), ds.join("new/folder/x.jsonl")] {
        let e = export(&ds, &out, ExportFormat::MsSwift, &Balance::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("inside the dataset folder"), "{e}");
    }
    assert_eq!(std::fs::read(ds.join("manifest.json")).unwrap(), manifest);
    assert!(
        !ds.join("new").exists(),
        "nothing was created inside the dataset"
    );
}

/// The exports of the poses fixture (balanced turn ×1.5, NLA ×3), in every
/// format, against `tests/data/export/`: streaming the records out keeps the
/// bytes the in-memory export wrote. `EGO_BLESS=1` rewrites the expected files
/// (ms-swift's absolute paths are stored with the root as `$ROOT`).
#[test]
fn export_bytes_match_the_expected_files() {
    let root = tempfile::tempdir().unwrap();
    let root = root.path().canonicalize().unwrap();
    let ds = dataset(&root);
    let balance = Balance {
        turn_factor: 1.5,
        nla_factor: 3.0,
    };
    let bless = std::env::var_os("EGO_BLESS").is_some();
    for (format, name) in [
        (ExportFormat::LlamaFactory, "llamafactory.json"),
        (ExportFormat::MsSwift, "ms-swift.jsonl"),
        (ExportFormat::QwenVl, "qwen-vl.json"),
    ] {
        let out = root.join(name);
        export(&ds, &out, format, &balance).unwrap();
        let mut files = vec![(name.to_string(), out)];
        if format == ExportFormat::LlamaFactory {
            files.push(("dataset_info.json".into(), root.join("dataset_info.json")));
        }
        for (name, path) in files {
            let got = std::fs::read_to_string(&path)
                .unwrap()
                .replace(root.to_str().unwrap(), "$ROOT");
            let expected = data("export").join(&name);
            if bless {
                std::fs::create_dir_all(expected.parent().unwrap()).unwrap();
                std::fs::write(&expected, &got).unwrap();
            }
            assert_eq!(
                got,
                std::fs::read_to_string(&expected).unwrap(),
                "{name} differs from {}",
                expected.display()
            );
        }
    }
}

/// Replaces line `n` (from 1) of the first shard with `f(line)` and reseals it.
fn edit_line(ds: &std::path::Path, n: usize, f: impl Fn(&str) -> String) {
    let shard = ds.join("shard-00000.jsonl");
    let text = std::fs::read_to_string(&shard).unwrap();
    let lines: Vec<String> = (text.lines().enumerate())
        .map(|(i, l)| if i + 1 == n { f(l) } else { l.to_string() })
        .collect();
    std::fs::write(&shard, lines.join("\n") + "\n").unwrap();
    common::reseal(ds, "shard-00000.jsonl");
}

#[test]
fn regression_a_corrupt_shard_is_refused_by_export_naming_it() {
    // A shard cut short or changed after its build exported as if whole.
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    let shard = ds.join("shard-00000.jsonl");
    let good = std::fs::read(&shard).unwrap();
    let out = root.path().join("x.jsonl");
    let mut cut = good.clone();
    cut.truncate(good.len() - 100);
    let mut flipped = good.clone();
    let at = flipped.iter().position(|&b| b == b'T').unwrap();
    flipped[at] = b'X';
    for (bytes, says) in [
        (
            cut,
            format!(
                "is {} bytes, the manifest lists {}",
                good.len() - 100,
                good.len()
            ),
        ),
        (flipped, "the shard's SHA-256 is ".to_string()),
    ] {
        std::fs::write(&shard, bytes).unwrap();
        let e = export(&ds, &out, ExportFormat::MsSwift, &Balance::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(&says), "{e}");
        assert!(e.contains("rerun the builder"), "{e}");
        assert!(e.ends_with("shard-00000.jsonl"), "{e}");
        assert!(!out.exists(), "nothing written");
    }
    let names: Vec<_> = std::fs::read_dir(root.path()).unwrap().collect();
    assert_eq!(names.len(), 1, "no temp file left beside the output");
}

#[test]
fn regression_image_paths_outside_the_dataset_are_refused() {
    // `../../../../etc/passwd` and `/etc/hostname` in a shard were exported as image paths.
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    let outside = root.path().join("secret.jpg");
    std::fs::write(&outside, b"not yours").unwrap();
    std::os::unix::fs::symlink(&outside, ds.join("images/link.jpg")).unwrap();
    let original = "images/turn_then_forward/0015-480.jpg";
    for (bad, says) in [
        ("../../../../etc/passwd", "leaves the dataset folder"),
        ("/etc/hostname", "leaves the dataset folder"),
        ("images/../../secret.jpg", "leaves the dataset folder"),
        ("images/link.jpg", "is a link out of the dataset folder"),
        ("images/missing.jpg", "cannot be read"),
    ] {
        edit_line(&ds, 2, |l| l.replace(original, bad));
        let out = root.path().join("out.json");
        let e = export(&ds, &out, ExportFormat::QwenVl, &Balance::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("recent[1]: image"), "{e}");
        assert!(e.contains(&format!("`{bad}`")) && e.contains(says), "{e}");
        assert!(e.ends_with("shard-00000.jsonl:2"), "{e}");
        assert!(!out.exists(), "nothing written");
        edit_line(&ds, 2, |l| l.replace(bad, original));
    }
    // back to the original paths, it exports
    export(
        &ds,
        &root.path().join("out.json"),
        ExportFormat::QwenVl,
        &Balance::default(),
    )
    .unwrap();
}

#[test]
fn a_v1_manifest_exports_unverified_and_says_so() {
    let root = tempfile::tempdir().unwrap();
    let ds = dataset(root.path());
    let path = ds.join("manifest.json");
    let mut m: Value = read(&path);
    m["format"] = "egoacting-dataset/1".into();
    for s in m["shards"].as_array_mut().unwrap() {
        let s = s.as_object_mut().unwrap();
        s.remove("bytes");
        s.remove("sha256");
    }
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let s = export(
        &ds,
        &root.path().join("x.jsonl"),
        ExportFormat::MsSwift,
        &Balance::default(),
    )
    .unwrap();
    assert_eq!((s.samples, s.records, s.unverified_shards), (3, 3, 1));
    // a /2 manifest must carry them
    m["format"] = "egoacting-dataset/2".into();
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let e = export(
        &ds,
        &root.path().join("x.jsonl"),
        ExportFormat::MsSwift,
        &Balance::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("shards[0] (shard-00000.jsonl)") && e.contains("`sha256`"),
        "{e}"
    );
    m["format"] = "egoacting-dataset/9".into();
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let e = export(
        &ds,
        &root.path().join("x.jsonl"),
        ExportFormat::MsSwift,
        &Balance::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`egoacting-dataset/9` is not supported"), "{e}");
}

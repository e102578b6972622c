//! What every builder shares: `ego_data::build` over units.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::shard_json;
use ego_context::{ImageOptions, RecentEntry, Sample};
use ego_data::{BuildSpec, NoProgress, UnitContext, build};

/// A build of the test source, `shard_size` units a shard.
fn spec(shard_size: usize) -> BuildSpec {
    BuildSpec {
        source: "test".into(),
        params: serde_json::json!({}),
        seed: None,
        shard_size,
        part: ego_data::Shard::WHOLE,
        images: ImageOptions::default(),
        inputs: Vec::new(),
    }
}

/// A unit's one sample: `frame` as its only recent image, `instruction`, stop.
fn one_frame_sample(
    cx: &mut UnitContext<'_>,
    frame: &std::path::Path,
    instruction: &str,
) -> ego_data::Result<()> {
    let image = cx.file_image("frame", frame, 48)?;
    let recent = vec![RecentEntry {
        image,
        t: 0.0,
        actions: None,
    }];
    let mut s = Sample::new(instruction, Vec::new(), recent)?;
    s.target = Some("Stop and no action".into());
    cx.push(s)
}

#[test]
fn regression_units_with_one_name_keep_their_own_images() {
    // Unit names keep only folder-safe characters, so EgoTaskQA videos `1.2` and
    // `1_2` were both unit `1_2-P1`: both wrote `images/1_2-P1/`, and the samples of
    // one showed the frames of the other.
    let dir = tempfile::tempdir().unwrap();
    let colours = [10_u8, 120, 230];
    let files: Vec<_> = (colours.iter().enumerate())
        .map(|(k, &c)| {
            let f = dir.path().join(format!("frame{k}.png"));
            image::RgbImage::from_pixel(64, 48, image::Rgb([c, c, c]))
                .save(&f)
                .unwrap();
            f
        })
        .collect();
    let units: Vec<(String, usize)> =
        vec![("a_b".into(), 0), ("a_b".into(), 1), ("a_b-2".into(), 2)];
    let spec = spec(3);
    let out = dir.path().join("ds");
    let m = build(
        &out,
        &spec,
        &units,
        &|&k, cx| one_frame_sample(cx, &files[k], &format!("unit {k}")),
        &NoProgress,
    )
    .unwrap();
    // The first keeps its name; the second takes the first free `-N` (`a_b-2` is a
    // unit of its own).
    assert_eq!(m.shards[0].units, ["a_b", "a_b-3", "a_b-2"]);
    let samples = shard_json(&out);
    assert_eq!(samples.len(), 3);
    for s in &samples {
        let k: usize = s["instruction"].as_str().unwrap()["unit ".len()..]
            .parse()
            .unwrap();
        let path = out.join(s["recent"][0]["image"].as_str().unwrap());
        let grey = image::open(&path).unwrap().to_rgb8().get_pixel(0, 0)[0];
        assert!(
            (i16::from(grey) - i16::from(colours[k])).abs() <= 8,
            "unit {k}: {} shows {grey}, its frame is {}",
            path.display(),
            colours[k]
        );
    }
}

#[test]
fn regression_a_manifest_naming_paths_outside_the_dataset_is_refused() {
    // `data merge` wrote each listed shard and copied each listed unit's images by
    // the names a part's manifest gave: `../x` or `/x` reached outside the output.
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("part");
    let spec = spec(1);
    let frame = dir.path().join("f.png");
    image::RgbImage::new(8, 6).save(&frame).unwrap();
    build(
        &part,
        &spec,
        &[("u".to_string(), ())],
        &|(), cx| one_frame_sample(cx, &frame, "go"),
        &NoProgress,
    )
    .unwrap();
    let good = std::fs::read_to_string(part.join("manifest.json")).unwrap();
    for (field, name) in [
        ("file", "../outside.jsonl"),
        ("file", "/tmp/outside.jsonl"),
        ("file", ".."),
        ("units", "../../outside"),
        ("units", ""),
    ] {
        let mut m: serde_json::Value = serde_json::from_str(&good).unwrap();
        m["shards"][0][field] = match field {
            "units" => serde_json::json!([name]),
            _ => serde_json::json!(name),
        };
        std::fs::write(part.join("manifest.json"), m.to_string()).unwrap();
        let e = ego_data::merge_parts(std::slice::from_ref(&part), &dir.path().join("merged"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a plain file or unit name"), "{name}: {e}");
        assert!(!dir.path().join("outside.jsonl").exists());
    }
    std::fs::write(part.join("manifest.json"), good).unwrap();
    let merged = ego_data::merge_parts(&[part], &dir.path().join("merged")).unwrap();
    assert_eq!(merged.samples, 1);
}

#[test]
fn regression_a_unit_id_that_is_not_a_plain_name_is_refused() {
    // A unit id becomes the folder `images/<id>/`: `..` put a unit's images beside
    // the dataset's folder, and `a/b` in a subfolder that `data merge` refused.
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("frame.png");
    image::RgbImage::new(8, 6).save(&frame).unwrap();
    for bad in ["..", ".", "", "a/b", "/etc"] {
        let out = dir.path().join("ds");
        let units: Vec<(String, ())> = vec![("ok".into(), ()), (bad.into(), ())];
        let e = build(
            &out,
            &spec(1),
            &units,
            &|(), cx| one_frame_sample(cx, &frame, "x"),
            &NoProgress,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(&format!("unit id {bad:?}")), "{bad}: {e}");
        assert!(
            !out.exists(),
            "{bad}: nothing is written before the refusal"
        );
    }
}

//! Golden renderings of the EgoActing prompt and request body, and bad image input.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::sync::Arc;

use base64::Engine as _;
use ego_context::{
    ChatOptions, EncodedImage, EpisodeMemory, Error, HistoryEntry, ImageOptions, ImageRef, Part,
    Prompt, RecentEntry, Sample, Slot,
};
use image::{Rgb, RgbImage};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ego-context-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    dir
}

fn frame(w: u32, h: u32, i: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        Rgb([
            ((x + 3 * i) % 256) as u8,
            ((2 * y + i) % 256) as u8,
            (((x / 16 + y / 16 + i) % 2) * 128 + 64) as u8,
        ])
    })
}

/// A 14-frame episode written as PNG files plus the sample for its newest frame.
fn sample_on_disk(dir: &Path, w: u32, h: u32) -> Sample {
    let n = 14;
    for i in 0..n {
        frame(w, h, i)
            .save(dir.join(format!("frames/{i:06}.png")))
            .unwrap();
    }
    let sel = ego_context::select_frames(n as usize);
    let history = sel
        .history
        .iter()
        .map(|&i| format!(r#"{{"image":"frames/{i:06}.png","t":{}}}"#, i as f64 * 1.5))
        .collect::<Vec<_>>();
    let recent = (sel.recent.iter())
        .map(|&i| {
            let a = if i + 1 == n as usize {
                "null".to_string()
            } else {
                format!(
                    "\"Turn left {}.0 degrees; Move forward 0.30 meters\"",
                    10 + i
                )
            };
            format!(
                r#"{{"image":"frames/{i:06}.png","t":{},"actions":{a}}}"#,
                i as f64 * 1.5
            )
        })
        .collect::<Vec<_>>();
    let json = format!(
        r#"{{"instruction":"Approach the person with a grey sweater and ask him the location of the kitchen","history":[{}],"recent":[{}],"target":null,"meta":{{}}}}"#,
        history.join(","),
        recent.join(",")
    );
    std::fs::write(dir.join("sample.json"), json).unwrap();
    Sample::read(dir.join("sample.json")).unwrap()
}

/// Replaces each data: URL by `<jpeg WxH>` so the snapshot stays small and readable.
fn redact(body: &mut serde_json::Value) {
    match body {
        serde_json::Value::String(s) if s.starts_with("data:image/jpeg;base64,") => {
            let bytes = base64::engine::general_purpose::STANDARD
                .decode(&s["data:image/jpeg;base64,".len()..])
                .unwrap();
            let img =
                image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg).unwrap();
            *s = format!("<jpeg {}x{}>", img.width(), img.height());
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(redact),
        serde_json::Value::Object(o) => o.values_mut().for_each(redact),
        _ => {}
    }
}

#[test]
fn text_rendering_golden() {
    let dir = scratch("text");
    let sample = sample_on_disk(&dir, 64, 48);
    insta::assert_snapshot!(
        "egoacting_text_14_frames",
        Prompt::default().render_text(&sample).unwrap()
    );
}

#[test]
fn text_rendering_of_a_first_step() {
    let sample = Sample::from_json(
        r#"{"instruction":"Say hi to the boy","recent":[{"image":"a.jpg","t":0,"actions":null}]}"#,
    )
    .unwrap();
    insta::assert_snapshot!(
        "egoacting_text_first_step",
        Prompt::default().render_text(&sample).unwrap()
    );
}

#[test]
fn openai_body_golden() {
    let dir = scratch("openai");
    let sample = sample_on_disk(&dir, 640, 480);
    let body = Prompt::default()
        .render_openai(
            &sample,
            &ImageOptions::default(),
            &ChatOptions::new("egoactor-8b"),
        )
        .unwrap();
    assert_eq!(body.image_count(), 13);
    let mut v: serde_json::Value = serde_json::from_slice(&body.to_json().unwrap()).unwrap();
    redact(&mut v);
    insta::assert_json_snapshot!("egoacting_openai_body_14_frames", v);
}

#[test]
fn parts_interleave_text_and_images_at_slot_resolution() {
    let dir = scratch("parts");
    let sample = sample_on_disk(&dir, 1280, 720);
    let parts = Prompt::default()
        .render_parts(&sample, &ImageOptions::default())
        .unwrap();
    let images: Vec<_> = (parts.iter())
        .filter_map(|p| match p {
            Part::Image { slot, index, image } => {
                Some((*slot, *index, image.width(), image.height()))
            }
            Part::Text(_) => None,
        })
        .collect();
    assert_eq!(images.len(), 13);
    for (k, &(slot, index, w, h)) in images.iter().enumerate() {
        if k < 10 {
            assert_eq!((slot, index, w, h), (Slot::History, k, 426, 240));
        } else {
            assert_eq!((slot, index, w, h), (Slot::Recent, k - 10, 854, 480));
        }
    }
    assert!(
        matches!(parts.first(), Some(Part::Text(t)) if t.starts_with("You are a Vision Language Model"))
    );
    assert!(matches!(parts.last(), Some(Part::Text(t)) if t == "\nNext action:"));
}

#[test]
fn memory_and_disk_give_the_same_request_shape() {
    let dir = scratch("same");
    let on_disk = sample_on_disk(&dir, 848, 480);
    let mut memory = EpisodeMemory::new(on_disk.instruction.clone());
    for i in 0..14u32 {
        memory
            .push_frame(f64::from(i) * 1.5, frame(848, 480, i))
            .unwrap();
        if i < 13 {
            memory
                .record_action_text(format!(
                    "Turn left {}.0 degrees; Move forward 0.30 meters",
                    10 + i
                ))
                .unwrap();
        }
    }
    let prompt = Prompt::default();
    let from_memory = memory.sample().unwrap();
    assert_eq!(
        prompt.render_text(&from_memory).unwrap(),
        prompt.render_text(&on_disk).unwrap()
    );
    let opts = ImageOptions::default();
    let a = prompt.render_parts(&from_memory, &opts).unwrap();
    let b = prompt.render_parts(&on_disk, &opts).unwrap();
    let dims = |ps: &[Part]| {
        ps.iter()
            .filter_map(|p| {
                if let Part::Image { image, .. } = p {
                    Some((image.width(), image.height()))
                } else {
                    None
                }
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(dims(&a), dims(&b));
    // a sample built from memory serializes to data: URLs and reads back
    let json = from_memory.to_json().unwrap();
    let back = Sample::from_json(&json).unwrap();
    assert!(matches!(back.recent[0].image, ImageRef::DataUrl(_)));
    assert_eq!(
        prompt
            .render_openai(&back, &opts, &ChatOptions::new("m"))
            .unwrap()
            .image_count(),
        13
    );
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A PNG whose header announces `w`×`h` pixels, with no real pixel data (a few dozen bytes).
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]); // 8-bit RGB
    out.extend_from_slice(&13u32.to_be_bytes());
    out.extend_from_slice(&ihdr);
    out.extend_from_slice(&crc32(&ihdr).to_be_bytes());
    // an empty IDAT: the decoder reads up to the first data chunk for the header
    out.extend_from_slice(&0u32.to_be_bytes());
    out.extend_from_slice(b"IDAT");
    out.extend_from_slice(&crc32(b"IDAT").to_be_bytes());
    out.extend_from_slice(&0u32.to_be_bytes());
    out.extend_from_slice(b"IEND");
    out.extend_from_slice(&crc32(b"IEND").to_be_bytes());
    out
}

fn one_image_sample(dir: &Path, file: &str) -> Sample {
    let json =
        format!(r#"{{"instruction":"x","recent":[{{"image":"{file}","t":0,"actions":null}}]}}"#);
    std::fs::write(dir.join("s.json"), json).unwrap();
    Sample::read(dir.join("s.json")).unwrap()
}

#[test]
fn huge_image_is_rejected_before_decoding() {
    let dir = scratch("huge");
    std::fs::write(dir.join("huge.png"), png_header_only(20_000, 20_000)).unwrap();
    let sample = one_image_sample(&dir, "huge.png");
    let err = sample.prepare_images(&ImageOptions::default()).unwrap_err();
    assert!(
        matches!(
            err,
            Error::ImageTooLarge {
                width: 20_000,
                height: 20_000,
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("20000x20000") && msg.contains("recent[0]") && msg.ends_with("huge.png"),
        "{msg}"
    );
    // the limit is configurable
    let strict = ImageOptions {
        max_pixels: 100,
        ..ImageOptions::default()
    };
    let dir2 = scratch("huge2");
    frame(64, 48, 0).save(dir2.join("small.png")).unwrap();
    assert!(matches!(
        one_image_sample(&dir2, "small.png").prepare_images(&strict),
        Err(Error::ImageTooLarge { .. })
    ));
}

#[test]
fn missing_and_undecodable_images_are_clear_errors() {
    let dir = scratch("bad");
    let missing = one_image_sample(&dir, "frames/nope.jpg");
    let e = Prompt::default()
        .render_openai(&missing, &ImageOptions::default(), &ChatOptions::new("m"))
        .unwrap_err();
    assert!(matches!(e, Error::Io { what: "image", .. }), "{e}");
    assert!(e.to_string().ends_with("frames/nope.jpg"), "{e}");

    std::fs::write(
        dir.join("garbage.jpg"),
        b"\xff\xd8\xff\xe0 this is not really a jpeg",
    )
    .unwrap();
    let e = one_image_sample(&dir, "garbage.jpg")
        .prepare_images(&ImageOptions::default())
        .unwrap_err();
    assert!(matches!(e, Error::Decode { .. }), "{e}");
    assert!(e.to_string().contains("garbage.jpg"), "{e}");

    std::fs::write(dir.join("text.png"), b"hello").unwrap();
    let e = one_image_sample(&dir, "text.png")
        .prepare_images(&ImageOptions::default())
        .unwrap_err();
    assert!(matches!(e, Error::Decode { .. }), "{e}");

    let bad_url = Sample::from_json(r#"{"instruction":"x","recent":[{"image":"data:image/jpeg;base64,!!!!","t":0,"actions":null}]}"#).unwrap();
    assert!(matches!(
        bad_url.prepare_images(&ImageOptions::default()),
        Err(Error::DataUrl { .. })
    ));
    // the text rendering never reads images
    assert!(Prompt::default().render_text(&missing).is_ok());
}

#[test]
fn cloning_a_sample_shares_encoded_images() {
    let mut memory = EpisodeMemory::new("x");
    memory.push_frame(0.0, frame(640, 480, 0)).unwrap();
    let a = memory.sample().unwrap();
    let b = a.clone();
    let (ImageRef::Jpeg(x), ImageRef::Jpeg(y)) = (&a.recent[0].image, &b.recent[0].image) else {
        panic!("in-memory")
    };
    assert!(Arc::ptr_eq(x, y));
    let enc = EncodedImage::from_jpeg(x.jpeg().to_vec()).unwrap();
    assert_eq!((enc.width(), enc.height()), (640, 480));
    assert!(EncodedImage::from_jpeg(b"nope".to_vec()).is_err());
    let s = Sample::new(
        "x",
        vec![HistoryEntry {
            image: a.recent[0].image.clone(),
            t: 0.0,
        }],
        vec![RecentEntry {
            image: a.recent[0].image.clone(),
            t: 1.0,
            actions: None,
        }],
    )
    .unwrap();
    // a 480p in-memory JPEG in a history slot is brought down to 240p
    let prepared = s.prepare_images(&ImageOptions::default()).unwrap();
    assert_eq!(
        (prepared.history[0].width(), prepared.history[0].height()),
        (320, 240)
    );
    assert!(Arc::ptr_eq(&prepared.recent[0], x));
}

//! Property tests: no input reaching the sample parser or the image path panics.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use base64::Engine as _;
use ego_context::{ImageOptions, Prompt, Sample, select_frames};
use proptest::prelude::*;

/// Pieces of sample JSON, so random strings hit the interesting paths.
fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(r#"{"instruction":"x","recent":["#.to_string()),
        Just(r#"{"image":"a.png","t":0,"actions":null}"#.to_string()),
        Just(r#"{"image":"data:image/jpeg;base64,/9j/","t":1e308,"actions":"Turn left 10.0 degrees"}"#.to_string()),
        Just(r#""history":[{"image":"h.png","t":-1}],"#.to_string()),
        Just("]}".to_string()),
        Just(",".to_string()),
        Just(r#""target":null,"meta":{"k":[1,2]}"#.to_string()),
        "[ -~]{0,12}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn sample_json_never_panics(parts in prop::collection::vec(fragment(), 0..12)) {
        if let Ok(s) = Sample::from_json(&parts.concat()) {
            // whatever parses renders as text, and images fail cleanly
            Prompt::default().render_text(&s).unwrap();
            let _ = s.prepare_images(&ImageOptions::default());
        }
    }

    #[test]
    fn image_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..256), prefix in prop_oneof![
        Just(b"\xff\xd8\xff\xe0".to_vec()), Just(b"\x89PNG\r\n\x1a\n".to_vec()), Just(Vec::new())
    ]) {
        let mut data = prefix;
        data.extend(bytes);
        let url = format!("data:image/jpeg;base64,{}", base64::engine::general_purpose::STANDARD.encode(&data));
        let json = serde_json::json!({"instruction": "x", "recent": [{"image": url, "t": 0, "actions": null}]}).to_string();
        let s = Sample::from_json(&json).unwrap();
        let _ = s.prepare_images(&ImageOptions::default());
    }

    #[test]
    fn selection_is_bounded(n in 0usize..1_000_000) {
        let s = select_frames(n);
        prop_assert!(s.history.len() <= 10 && s.recent.len() == n.min(3));
        prop_assert!(s.history.iter().chain(&s.recent).all(|&i| i < n));
    }
}

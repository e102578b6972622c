//! SSIM against scikit-image's `structural_similarity` on committed fixtures
//! (made by `tests/data/make_ssim_fixtures.py`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::path::Path;

#[test]
fn matches_scikit_image() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let reference: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ssim_reference.json")).unwrap())
            .unwrap();
    assert_eq!(reference.len(), 4);
    for (name, want) in &reference {
        let a = image::open(dir.join(format!("ssim_{name}_a.png")))
            .unwrap()
            .to_rgb8();
        let b = image::open(dir.join(format!("ssim_{name}_b.png")))
            .unwrap()
            .to_rgb8();
        let got = ego_eval::ssim_rgb(&a, &b).unwrap();
        let want = want.as_f64().unwrap();
        assert!(
            (got - want).abs() < 1e-9,
            "{name}: got {got}, scikit-image {want}"
        );
    }
}

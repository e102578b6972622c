//! Scene files with errors are rejected with the path and the field named.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use ego_sim::Scene;

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ego-sim-scene-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const OK: &str = r#"{"version": 1, "floor": {"min": [0, 0], "max": [5, 5]},
  "walls": [{"from": [0, 0], "to": [5, 0], "openings": [{"offset": 1.0, "width": 0.9}]}],
  "people": [{"name": "a", "position": [2, 2], "yaw_deg": 0, "gender": "woman", "top": "red", "bottom": "black"}],
  "doors": [{"name": "door", "wall": 0, "opening": 0, "open": false}]}"#;

#[test]
fn a_good_file_loads() {
    let s = Scene::from_file(&write("ok.json", OK)).unwrap();
    assert_eq!(s.people.len(), 1);
}

#[test]
fn errors_name_the_file_and_the_field() {
    let cases = [
        (
            "unknown.json",
            OK.replace("\"bottom\"", "\"trousers\""),
            "trousers",
        ),
        (
            "missing.json",
            OK.replace(", \"bottom\": \"black\"", ""),
            "bottom",
        ),
        (
            "colour.json",
            OK.replace("\"red\"", "\"scarlet-ish\""),
            "people[0].top",
        ),
        (
            "door.json",
            OK.replace("\"wall\": 0", "\"wall\": 3"),
            "doors[0].wall",
        ),
        (
            "opening.json",
            OK.replace("\"offset\": 1.0", "\"offset\": 4.5"),
            "walls[0].openings[0].offset",
        ),
        (
            "version.json",
            OK.replace("\"version\": 1", "\"version\": 2"),
            "version",
        ),
        ("gender.json", OK.replace("\"woman\"", "\"robot\""), "robot"),
        ("syntax.json", OK.replace("}]}", "}"), "line"),
    ];
    for (name, text, field) in cases {
        let path = write(name, &text);
        let e = Scene::from_file(&path).unwrap_err().to_string();
        assert!(
            e.contains(&path.display().to_string()),
            "{name}: path missing in `{e}`"
        );
        assert!(e.contains(field), "{name}: `{field}` missing in `{e}`");
    }
    let e = Scene::from_file(std::path::Path::new("/no/such/scene.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/no/such/scene.json"), "{e}");
}

#[test]
fn regression_an_endless_scene_file_is_refused_at_the_size_limit() {
    // `--scene /dev/zero` used to read for ever.
    let e = ego_sim::Scene::from_file(std::path::Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("the limit for scene files"), "{e}");
    assert!(e.contains(&ego_sim::MAX_SCENE_BYTES.to_string()), "{e}");
}

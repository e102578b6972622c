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

/// A scene of `walls` walls stacked on one line and `boxes` boxes on one spot.
fn crowded(walls: usize, boxes: usize) -> String {
    let wall = r#"{"from": [1, -4], "to": [1, 4]}"#;
    let boxes: Vec<String> = (0..boxes)
        .map(|i| {
            format!(
                r#"{{"name": "b{i}", "center": [3, 0, 0.5], "size": [1, 1, 1], "color": "red"}}"#
            )
        })
        .collect();
    format!(
        r#"{{"version": 1, "floor": {{"min": [0, -5], "max": [5, 5]}}, "walls": [{}], "boxes": [{}]}}"#,
        vec![wall; walls].join(","),
        boxes.join(",")
    )
}

#[test]
fn regression_a_scene_over_the_item_cap_is_refused_naming_the_limit() {
    // 200,000 overlapping walls made one 640x480 render take over a minute.
    let cap = ego_sim::MAX_SCENE_ITEMS;
    let path = write("crowded.json", &crowded(200_000, 0));
    let e = Scene::from_file(&path).unwrap_err().to_string();
    assert!(e.contains("200000 items (walls 200000)"), "{e}");
    assert!(
        e.contains(&format!("at most {cap} (MAX_SCENE_ITEMS")),
        "{e}"
    );
    assert!(e.contains(&path.display().to_string()), "{e}");
    // the cap counts every list together, openings included
    let e = Scene::from_json(&crowded(cap - 10, 11), "x.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("{} items (walls {}, boxes 11)", cap + 1, cap - 10)),
        "{e}"
    );
    let at_cap = Scene::from_json(&crowded(cap - 10, 10), "x.json").unwrap();
    assert_eq!(at_cap.walls.len() + at_cap.boxes.len(), cap);
    let mut s = at_cap;
    s.walls[0].openings.push(ego_sim::Opening {
        offset: 1.0,
        width: 0.9,
        height: 2.1,
    });
    assert!(s.validate().unwrap_err().contains("openings 1"));
    // people are refused by count before their pairwise name check runs
    let person = r#"{"name": "p", "position": [2, 2], "yaw_deg": 0, "gender": "man", "top": "red", "bottom": "black"}"#;
    let text = format!(
        r#"{{"version": 1, "floor": {{"min": [0, 0], "max": [5, 5]}}, "people": [{}]}}"#,
        vec![person; 100_000].join(",")
    );
    let e = Scene::from_json(&text, "p.json").unwrap_err().to_string();
    assert!(e.contains("100000 items (people 100000)"), "{e}");
}

#[test]
fn regression_a_floor_of_millions_of_tiles_is_refused_naming_the_limit() {
    // 100 m x 100 m at 0.05 m tiles: 4 million tiles, a 400-megabyte mesh.
    let floor = |tile: f64| {
        format!(
            r#"{{"version": 1, "floor": {{"min": [-50, -50], "max": [50, 50], "tile": {tile}}}}}"#
        )
    };
    let e = Scene::from_json(&floor(0.05), "f.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("floor.tile") && e.contains("4000000 tiles"),
        "{e}"
    );
    assert!(
        e.contains(&format!(
            "at most {} (MAX_FLOOR_TILES)",
            ego_sim::MAX_FLOOR_TILES
        )),
        "{e}"
    );
    Scene::from_json(&floor(0.2), "f.json").unwrap();
}

#[test]
fn generated_scenes_stay_well_under_the_caps() {
    for suite in ego_sim::Suite::ALL {
        for seed in 0..8 {
            for index in 0..3 {
                let s = ego_sim::generate_episode(suite, seed, index).unwrap().scene;
                let openings: usize = s.walls.iter().map(|w| w.openings.len()).sum();
                let items = s.walls.len()
                    + openings
                    + s.boxes.len()
                    + s.objects.len()
                    + s.people.len()
                    + s.doors.len()
                    + s.windows.len()
                    + s.paintings.len()
                    + s.lamps.len()
                    + s.chairs.len()
                    + s.beds.len()
                    + s.regions.len();
                assert!(
                    items * 4 <= ego_sim::MAX_SCENE_ITEMS,
                    "{suite} {seed} {index}: {items} items"
                );
                let f = &s.floor;
                let tiles = ((f.max[0] - f.min[0]) / f.tile).ceil()
                    * ((f.max[1] - f.min[1]) / f.tile).ceil();
                assert!(
                    tiles * 100.0 <= ego_sim::MAX_FLOOR_TILES as f64,
                    "{suite}: {tiles} tiles"
                );
            }
        }
    }
}

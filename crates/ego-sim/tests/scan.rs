//! A scanned scene as the body's world: a procedural scene exported to glTF
//! and loaded back as a scan must navigate like the original (the floor,
//! walls, doorways and furniture derived from its triangles alone), and the
//! oracle must solve its episodes.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use std::fmt::Write as _;

use ego_sim::{
    BodyConfig, Episode, Mesh, NavGrid, OracleConfig, Scene, Suite, WorldOptions, export_glb,
    generate_episode, rollout_oracle,
};

/// The episode with its scene replaced by a scan of it: the static part
/// (walls, doors, furniture, floor) exported to glTF, and a scene with the
/// same floor rectangle, regions and people, and `"scan": {"file": ...}`.
fn scanned(e: &Episode, dir: &std::path::Path) -> Episode {
    let glb = dir.join(format!("{}.glb", e.id));
    let mut fixed = e.scene.clone();
    fixed.people.clear();
    std::fs::write(&glb, export_glb(&Mesh::build(&fixed), &e.id).unwrap()).unwrap();
    let mut s = Scene::empty(e.scene.floor.min, e.scene.floor.max);
    s.regions.clone_from(&e.scene.regions);
    s.people.clone_from(&e.scene.people);
    let mut json: serde_json::Value = serde_json::from_str(&s.to_json()).unwrap();
    json["scan"] = serde_json::json!({"file": format!("{}.glb", e.id), "up": "y"});
    let path = dir.join(format!("{}.json", e.id));
    std::fs::write(&path, json.to_string()).unwrap();
    let mut out = e.clone();
    out.scene = Scene::from_file(&path).unwrap();
    assert!(out.scene.loaded_scan().is_some());
    out
}

#[test]
fn a_scanned_copy_has_the_geodesic_distances_of_the_original() {
    let dir = tempfile::tempdir().unwrap();
    let body = BodyConfig::default();
    let mut compared = 0;
    for (suite, seed) in [
        (Suite::Vln, 2),
        (Suite::Vln, 5),
        (Suite::Traverse, 3),
        (Suite::Manip, 4),
    ] {
        let e = generate_episode(suite, seed, 0).unwrap();
        let s = scanned(&e, dir.path());
        let a = NavGrid::new(&e.scene, &body)
            .geodesic_distance((e.start.x, e.start.y), (e.goal.x, e.goal.y));
        let b = NavGrid::new(&s.scene, &body)
            .geodesic_distance((e.start.x, e.start.y), (e.goal.x, e.goal.y));
        let (Some(a), Some(b)) = (a, b) else {
            panic!("{}: geodesic {a:?} original vs {b:?} scanned", e.id);
        };
        assert!(
            (b - a).abs() <= 0.1 * a + 0.15,
            "{}: {a:.2} m original vs {b:.2} m scanned",
            e.id
        );
        compared += 1;
    }
    assert_eq!(compared, 4);
}

#[test]
fn the_body_collides_with_scanned_walls_and_the_oracle_solves_scanned_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let mut ok = 0;
    let n = 6;
    let mut report = String::new();
    for i in 0..n {
        let e = generate_episode(Suite::Vln, 21, i).unwrap();
        let s = scanned(&e, dir.path());
        let r = rollout_oracle(
            &s,
            None,
            WorldOptions::default(),
            OracleConfig::default(),
            80,
        )
        .unwrap();
        if r.verdict.success {
            ok += 1;
        } else {
            let _ = writeln!(report, "{}: {:?}", e.id, r.verdict.failures);
        }
        assert!(
            r.world.collision_count() <= 2,
            "{}: {} collisions",
            e.id,
            r.world.collision_count()
        );
    }
    assert!(
        ok >= n - 1,
        "{ok} of {n} scanned episodes solved:\n{report}"
    );
    // Walking straight into a wall of the scan stops the body at it.
    let e = generate_episode(Suite::Vln, 21, 0).unwrap();
    let mut s = scanned(&e, dir.path());
    s.scene.people.clear();
    let mut w = s.world(WorldOptions::default()).unwrap();
    let seg = ego_runtime::Segment {
        vx: 0.6,
        duration: 120.0,
        ..ego_runtime::Segment::default()
    };
    let out = w.step(&seg);
    assert!(out.collided, "walked 72 m without meeting a wall");
    assert_eq!(out.blocked_by.as_deref(), Some("scan"));
}

#[test]
fn a_vlnce_start_just_inside_the_derived_obstacles_moves_onto_free_floor_and_a_lost_one_is_refused()
{
    let dir = tempfile::tempdir().unwrap();
    let e = generate_episode(Suite::Vln, 4, 0).unwrap();
    std::fs::write(
        dir.path().join("s.glb"),
        export_glb(&Mesh::build(&e.scene), "s").unwrap(),
    )
    .unwrap();
    let json = ego_sim::vlnce_json(&e, "s.glb", 1.0);
    let parse = |v: &serde_json::Value| -> ego_sim::VlnceEpisode {
        serde_json::from_value(v.clone()).unwrap()
    };
    let mut scenes = ego_sim::VlnceScenes::new(dir.path());
    let plain = scenes.episode(&parse(&json), 0).unwrap();
    assert!(!plain.meta.contains_key("start_shift_m"));
    // One scan for every spelling of one scene's path (each was loaded again, and kept).
    for spelling in ["./s.glb", ".//s.glb", "s.glb"] {
        let mut v = json.clone();
        v["scene_id"] = serde_json::json!(spelling);
        scenes.episode(&parse(&v), 0).unwrap();
    }
    assert_eq!(scenes.scans_loaded(), 1);
    // A storey past f32's range moved every vertex to -inf; now it is refused by name.
    let mut high = json.clone();
    high["start_position"][1] = serde_json::json!(1e39);
    let err = scenes.episode(&parse(&high), 0).unwrap_err().to_string();
    assert!(err.contains("is not a height within 10000 m"), "{err}");
    // Walk the start towards -x until the body no longer fits there.
    let mut blocked = None;
    for k in 1..400 {
        let mut v = json.clone();
        let x = e.start.x - f64::from(k) * 0.05;
        v["start_position"][0] = serde_json::json!(x);
        let mut w = plain.clone();
        w.start.x = x;
        if w.world(WorldOptions::default()).is_err() {
            blocked = Some(v);
            break;
        }
    }
    let blocked = blocked.expect("a wall somewhere along -x");
    let moved = scenes.episode(&parse(&blocked), 0).unwrap();
    let shift: f64 = moved.meta["start_shift_m"].parse().unwrap();
    assert!(shift > 0.0 && shift <= 0.1, "moved {shift} m");
    assert!(moved.world(WorldOptions::default()).is_ok());
    let mut lost = json.clone();
    lost["start_position"][0] = serde_json::json!(-500.0);
    let err = scenes.episode(&parse(&lost), 0).unwrap_err().to_string();
    assert!(
        err.contains("no free floor") && err.contains("vlnce-vln-4-0"),
        "{err}"
    );
}

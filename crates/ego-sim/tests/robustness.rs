//! Whatever the input, nothing panics or hangs: odd scenes are rejected or
//! simulated, odd segments are integrated or ignored.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use ego_runtime::Segment;
use ego_sim::{
    BodyConfig, BoxItem, Camera, NavGrid, Opening, Person, Pose, Renderer, Scene, Wall, World,
    WorldOptions,
};
use proptest::prelude::*;

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        -30.0f64..30.0,
        Just(0.0),
        Just(-1e9),
        Just(1e9),
        Just(f64::MIN_POSITIVE)
    ]
}

prop_compose! {
    fn scene()(x0 in -30.0f64..0.0, y0 in -30.0f64..0.0, w in 0.5f64..30.0, h in 0.5f64..30.0,
               walls in prop::collection::vec((num(), num(), num(), num(), prop_oneof![Just(0.1), num()], 0.0f64..1.0, prop::option::of(0.5f64..1.0)), 0..4),
               boxes in prop::collection::vec((num(), num(), num(), prop_oneof![0.1f64..2.0, num()], prop_oneof![0.1f64..2.0, num()], prop_oneof![0.1f64..2.0, num()], num()), 0..4),
               people in prop::collection::vec((num(), num(), num()), 0..3)) -> Scene {
        let mut s = Scene::empty([x0, y0], [x0 + w, y0 + h]);
        for (a, b, c, d, t, off, wid) in walls {
            s.walls.push(Wall { from: [a, b], to: [c, d], thickness: t, height: 2.5, color: "white".into(),
                openings: wid.map(|width| Opening { offset: off, width, height: 2.1 }).into_iter().collect() });
        }
        for (i, (x, y, z, sx, sy, sz, yaw)) in boxes.into_iter().enumerate() {
            s.boxes.push(BoxItem { name: format!("b{i}"), kind: "box".into(), center: [x, y, z], size: [sx, sy, sz],
                yaw_deg: yaw, color: "red".into(), open: None, on: Some(false) });
        }
        for (i, (x, y, yaw)) in people.into_iter().enumerate() {
            let text = format!(r#"{{"name": "p{i}", "position": [0, 0], "yaw_deg": 0, "gender": "man", "top": "red", "bottom": "black"}}"#);
            let mut p: Person = serde_json::from_str(&text).unwrap();
            p.position = [x, y];
            p.yaw_deg = yaw;
            s.people.push(p);
        }
        s
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]
    #[test]
    #[allow(clippy::many_single_char_names)] // x, y, s are what they are
    fn odd_scenes_and_segments_never_panic(
        s in scene(), x in num(), y in num(), yaw in num(),
        seg in (num(), num(), num(), num(), num(), -1.0f64..700.0),
    ) {
        if s.validate().is_err() {
            return Ok(());
        }
        let _ = Scene::from_json(&s.to_json(), "roundtrip").unwrap();
        let grid = NavGrid::new(&s, &BodyConfig::default());
        let _ = grid.geodesic_distance((x, y), (s.floor.max[0], s.floor.max[1]));
        let Ok(mut w) = World::new(s, Pose::new(x, y, yaw), WorldOptions::default()) else { return Ok(()) };
        let (vx, vy, wz, vz, pr, duration) = seg;
        w.step(&Segment { vx: vx.clamp(-2.0, 2.0), vy: vy.clamp(-2.0, 2.0), wz: wz.clamp(-3.0, 3.0), vz, pitch_rate: pr, duration });
        let p = w.pose_in_world();
        prop_assert!(w.fits(p.x, p.y, p.height), "ended inside something: {p:?}");
        let cam = Camera::new(32, 24, 87.0).unwrap();
        w.options();
        let _ = ego_sim::render_pose(w.scene(), &p, &cam, &BodyConfig::default());
        let _ = w.render(&mut Renderer::new());
    }

    #[test]
    fn arbitrary_text_is_not_a_scene(text in ".{0,200}") {
        let _ = Scene::from_json(&text, "fuzz");
    }
}

#[test]
fn non_finite_segments_are_ignored() {
    let mut w = World::new(
        Scene::empty([0.0, 0.0], [5.0, 5.0]),
        Pose::new(2.0, 2.0, 0.0),
        WorldOptions::default(),
    )
    .unwrap();
    w.step(&Segment {
        vx: f64::NAN,
        vy: f64::INFINITY,
        wz: f64::NEG_INFINITY,
        duration: 1.0,
        ..Segment::default()
    });
    w.step(&Segment {
        vx: 0.5,
        duration: f64::NAN,
        ..Segment::default()
    });
    w.step(&Segment {
        duration: 1e300,
        ..Segment::default()
    });
    assert_eq!(w.pose_in_world(), Pose::new(2.0, 2.0, 0.0));
    assert!(w.time().is_finite());
}

#[test]
fn huge_floors_and_tiny_tiles_are_rejected() {
    let mut s = Scene::empty([0.0, 0.0], [1000.0, 5.0]);
    assert!(s.validate().unwrap_err().contains("floor"));
    s.floor.max = [5.0, 5.0];
    s.floor.tile = 0.001;
    assert!(s.validate().unwrap_err().contains("floor.tile"));
}

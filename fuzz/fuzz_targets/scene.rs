//! Fuzz the scene reader: any text either is refused with a message, or is a scene
//! that survives its own JSON round trip, builds a mesh and renders a small frame
//! from the floor's middle without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let scene = match ego_sim::Scene::from_json(text, "fuzz") {
        Ok(s) => s,
        Err(e) => {
            assert!(e.to_string().contains("fuzz"));
            return;
        }
    };
    let again = ego_sim::Scene::from_json(&scene.to_json(), "round trip").expect("its JSON reads");
    assert_eq!(again, scene);
    let camera = ego_sim::Camera::new(32, 24, 87.0).expect("a camera");
    let pose = ego_sim::Pose {
        x: (scene.floor.min[0] + scene.floor.max[0]) / 2.0,
        y: (scene.floor.min[1] + scene.floor.max[1]) / 2.0,
        yaw: 0.3,
        pitch: 0.0,
        height: 0.0,
    };
    let frame = ego_sim::render_pose(&scene, &pose, &camera, &ego_sim::BodyConfig::default());
    assert_eq!(frame.dimensions(), (32, 24));
});

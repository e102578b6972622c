//! Renders put what is in front of the camera in the centre pixels.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use ego_sim::{BodyConfig, BoxItem, Camera, Pose, Scene, render_pose};

fn red_box_at(x: f64, y: f64) -> Scene {
    let mut s = Scene::empty([-6.0, -6.0], [6.0, 6.0]);
    s.boxes.push(BoxItem {
        name: "red box".into(),
        kind: "box".into(),
        center: [x, y, 1.25],
        size: [0.4, 0.4, 0.4],
        yaw_deg: 0.0,
        color: "red".into(),
        open: None,
        on: None,
    });
    s
}

fn is_red(p: [u8; 3]) -> bool {
    p[0] > 100 && p[1] < 50 && p[2] < 50
}

#[test]
fn a_red_box_ahead_fills_the_centre_pixels() {
    let body = BodyConfig::default();
    for (bx, by, yaw) in [
        (2.0, 0.0, 0.0),
        (0.0, 2.5, 90.0),
        (-3.0, 0.0, 180.0),
        (1.5, -1.5, -45.0),
    ] {
        let scene = red_box_at(bx, by);
        for (w, h) in [(640, 480), (320, 240), (97, 61)] {
            let img = render_pose(
                &scene,
                &Pose::new(0.0, 0.0, f64::to_radians(yaw)),
                &Camera::new(w, h, 87.0).unwrap(),
                &body,
            );
            assert_eq!(img.dimensions(), (w, h));
            let c = img.get_pixel(w / 2, h / 2).0;
            assert!(is_red(c), "centre pixel {c:?} at yaw {yaw}, size {w}x{h}");
            // The corners see floor or background, not the box.
            assert!(!is_red(img.get_pixel(0, 0).0));
        }
        // Turned away, the box is out of view.
        let img = render_pose(
            &scene,
            &Pose::new(0.0, 0.0, f64::to_radians(yaw + 180.0)),
            &Camera::default(),
            &body,
        );
        assert!(!img.pixels().any(|p| is_red(p.0)));
    }
}

#[test]
fn looking_down_and_crouching_move_the_box_up_in_the_frame() {
    let scene = red_box_at(2.0, 0.0);
    let body = BodyConfig::default();
    let cam = Camera::default();
    let row_of_box = |pose: Pose| {
        let img = render_pose(&scene, &pose, &cam, &body);
        (0..480).find(|&y| is_red(img.get_pixel(320, y).0)).unwrap()
    };
    let level = row_of_box(Pose::new(0.0, 0.0, 0.0));
    let down = row_of_box(Pose {
        pitch: (-20f64).to_radians(),
        ..Pose::new(0.0, 0.0, 0.0)
    });
    let crouched = row_of_box(Pose {
        height: -0.4,
        ..Pose::new(0.0, 0.0, 0.0)
    });
    assert!(
        down < level,
        "looking down moves things up: {down} vs {level}"
    );
    assert!(
        crouched < level,
        "a lower camera sees things higher: {crouched} vs {level}"
    );
}

#[test]
fn people_are_drawn_in_their_clothing_colours() {
    let e = ego_sim::generate_episode(ego_sim::Suite::HriSingle, 1, 0).unwrap();
    let p = &e.scene.people[0];
    let top = ego_sim::parse_color(&p.top).unwrap();
    let img = render_pose(
        &e.scene,
        &e.goal,
        &Camera::default(),
        &BodyConfig::default(),
    );
    // Within shading (0.6..1.0 of the base colour), the torso colour appears.
    let close = |c: [u8; 3]| {
        (0..3).all(|k| {
            let base = f64::from(top[k]);
            let v = f64::from(c[k]);
            v >= base * 0.55 - 2.0 && v <= base + 2.0
        }) && (0..3)
            .map(|k| i32::from(c[k]) - i32::from(top[k]))
            .map(i32::abs)
            .max()
            .unwrap_or(0)
            < 110
    };
    let n = img.pixels().filter(|px| close(px.0)).count();
    assert!(n > 2000, "only {n} pixels of the {} top", p.top);
}

//! Natural language actions act on the world and say what they resolved to
//! or why they failed; uses the hand-written scene `tests/data/room.json`.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use ego_runtime::{Executor, ExecutorConfig};
use ego_sim::{Event, EventKind, Pose, Renderer, Scene, SimIo, World, WorldOptions};

fn room() -> Scene {
    Scene::from_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/room.json"))
        .unwrap()
}

fn world_at(x: f64, y: f64, yaw_deg: f64, pitch_deg: f64) -> World {
    let pose = Pose {
        pitch: pitch_deg.to_radians(),
        ..Pose::new(x, y, yaw_deg.to_radians())
    };
    World::new(room(), pose, WorldOptions::default()).unwrap()
}

fn act(w: &mut World, text: &str) -> Event {
    let actions = ego_action::parse(text).unwrap();
    w.act(&actions[0])
}

#[test]
fn the_hand_written_scene_loads_and_renders() {
    let mut w = world_at(2.5, 3.0, 90.0, 0.0);
    let img = w.render(&mut Renderer::new());
    assert_eq!(img.dimensions(), (640, 480));
}

#[test]
fn pick_needs_reach_visibility_and_height() {
    // Too far.
    let mut w = world_at(2.2, 3.5, 90.0, -35.0);
    let e = act(&mut w, "Pick up the red apple");
    assert!(!e.ok && e.detail.contains("out of reach"), "{e:?}");
    assert_eq!(e.target.as_deref(), Some("red apple"));
    // Close, but looking level: the apple is below the frame.
    let mut w = world_at(2.2, 4.9, 90.0, 0.0);
    let e = act(&mut w, "Grab the red apple");
    assert!(!e.ok && e.detail.contains("not visible"), "{e:?}");
    // Close and looking down: picked, and it leaves the desk.
    let mut w = world_at(2.2, 4.9, 90.0, -35.0);
    let e = act(&mut w, "Grasp the red apple");
    assert!(e.ok, "{e:?}");
    assert_eq!(w.held(), Some("red apple"));
    assert!(w.scene().objects.iter().all(|o| o.name != "red apple"));
    // Hands full.
    let e = act(&mut w, "Pick up the green bottle");
    assert!(!e.ok && e.detail.contains("already holding"));
    // Place it back on the desk.
    let e = act(&mut w, "Place the apple on the desk");
    assert!(e.ok, "{e:?}");
    assert_eq!(
        (e.kind, e.target.as_deref()),
        (EventKind::Place, Some("desk"))
    );
    assert_eq!(w.held(), None);
    let apple = w
        .scene()
        .objects
        .iter()
        .find(|o| o.name == "red apple")
        .unwrap();
    assert!((apple.position[2] - 0.7).abs() < 1e-9);
    // Nothing matches.
    let e = act(&mut w, "Pick up the purple elephant");
    assert!(!e.ok && e.target.is_none());
}

#[test]
fn objects_on_the_floor_need_a_crouch() {
    let mut w = world_at(1.0, 2.55, 90.0, -60.0);
    let e = act(&mut w, "Pick up the toy");
    assert!(!e.ok && e.detail.contains("reachable height"), "{e:?}");
    let mut w = decide(w, "Lower down 0.40 meters");
    let e = act(&mut w, "Pick up the toy");
    assert!(e.ok, "{e:?}");
}

#[test]
fn a_closed_door_blocks_until_opened() {
    let walk = "Move forward 2.00 meters";
    let w = world_at(4.0, 2.95, 0.0, 0.0);
    let mut w = decide(w, walk);
    assert_eq!(w.collision_count(), 1, "the closed door stops the body");
    let e = act(&mut w, "Open the door");
    assert!(e.ok && e.target.as_deref() == Some("office door"), "{e:?}");
    let w = decide(w, walk);
    assert_eq!(w.collision_count(), 1);
    assert!(
        w.pose_in_world().x > 6.0,
        "walked through: {:?}",
        w.pose_in_world()
    );
    assert!(w.scene().regions[1].contains(w.pose_in_world().x, w.pose_in_world().y));
}

#[test]
fn switches_and_containers_change_state() {
    let mut w = world_at(4.2, 1.2, -90.0, -20.0);
    let e = act(&mut w, "Turn on the lamp");
    assert!(e.ok && e.kind == EventKind::SwitchOn, "{e:?}");
    assert!(w.scene().lamps[0].on);
    let e = act(&mut w, "Turn off the floor lamp");
    assert!(e.ok && !w.scene().lamps[0].on, "{e:?}");
    let e = act(&mut w, "Open the cabinet");
    assert!(!e.ok && e.detail.contains("too far"), "{e:?}");
    let mut w = world_at(1.2, 1.0, 180.0, -20.0);
    let e = act(&mut w, "Open the cabinet");
    assert!(e.ok && w.scene().boxes[1].open == Some(true), "{e:?}");
    let mut w = world_at(3.2, 4.8, 90.0, -20.0);
    let e = act(&mut w, "Turn on the coffee machine");
    assert!(e.ok && w.scene().boxes[2].on == Some(true), "{e:?}");
}

#[test]
fn pointing_needs_the_thing_in_view() {
    let mut w = world_at(2.0, 3.5, 180.0, 0.0);
    let e = act(&mut w, "Point to the painting");
    assert!(
        e.ok && e.target.as_deref() == Some("sunflower painting"),
        "{e:?}"
    );
    let mut w = world_at(2.0, 3.5, 0.0, 0.0);
    let e = act(&mut w, "Point to the painting");
    assert!(!e.ok && e.detail.contains("not in view"), "{e:?}");
}

#[test]
fn speech_and_gestures_are_directed_at_a_person() {
    // From the study the wall hides everyone.
    let mut w = world_at(2.0, 3.0, 0.0, 0.0);
    let e = act(&mut w, "Say hi to the woman");
    assert!(!e.ok, "{e:?}");
    // In the office, the description picks the person.
    let mut w = world_at(7.0, 2.2, 0.0, 0.0);
    let e = act(&mut w, "Say hi to the woman with a hat");
    assert!(
        e.ok && e.target.as_deref() == Some("alice") && e.kind == EventKind::Greet,
        "{e:?}"
    );
    let e = act(&mut w, "Wave to the man in the mask");
    assert_eq!(e.target.as_deref(), Some("bob"));
    // Speech goes to whoever is in front.
    let mut w = world_at(7.2, 3.0, 0.0, 0.0);
    let e = act(&mut w, "Ask \"Where is the kitchen?\"");
    assert!(
        e.ok && e.kind == EventKind::Ask && e.target.as_deref() == Some("alice"),
        "{e:?}"
    );
    assert_eq!(e.utterance.as_deref(), Some("Where is the kitchen?"));
    // A handshake needs arm's length.
    let e = act(&mut w, "Shake hands with the woman");
    assert!(e.ok && e.kind == EventKind::ShakeHands, "{e:?}");
    let mut w = world_at(6.0, 3.0, 0.0, 0.0);
    let e = act(&mut w, "Shake hands with the woman");
    assert!(!e.ok && e.detail.contains("too far"), "{e:?}");
    assert_eq!(w.events().len(), 1, "every NLA is recorded");
}

/// Executes one decision's text on `w` through the runtime's executor (budget,
/// safety clamp, ramps, watchdog), as the agent would.
fn decide(w: World, text: &str) -> World {
    let mut io = SimIo::new(w);
    let mut ex = Executor::new(ExecutorConfig::default()).unwrap();
    io.execute(&mut ex, &ego_action::parse(text).unwrap())
        .unwrap();
    io.into_world()
}

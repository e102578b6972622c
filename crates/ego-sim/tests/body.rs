//! Kinematics against hand-computed poses, collisions that never penetrate,
//! crouching under an overhead bar, and determinism.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use std::f64::consts::{FRAC_PI_2, PI};

use ego_runtime::{Executor, ExecutorConfig, MotionMode, Planner, PlannerConfig, Segment};
use ego_sim::{
    BoxItem, NoiseMode, Pose, Renderer, Scene, SimIo, Suite, Wall, World, WorldOptions,
    generate_episode,
};
use proptest::prelude::*;

fn run(text: &str, mode: MotionMode, factor: f64, start: Pose) -> World {
    let mut w = World::new(
        Scene::empty([0.0, 0.0], [20.0, 20.0]),
        start,
        WorldOptions::default(),
    )
    .unwrap();
    let planner = Planner::new(PlannerConfig {
        mode,
        forward_factor: factor,
        ..PlannerConfig::default()
    })
    .unwrap();
    step_plan(&mut w, &planner, text);
    w
}

/// The world's kinematics on their own: the planner's exact segments stepped
/// one after the other (the executor's ramps would blur the hand-computed poses).
fn step_plan(w: &mut World, planner: &Planner, text: &str) {
    for seg in planner.plan(&ego_action::parse(text).unwrap()) {
        if w.step(&seg).collided {
            break;
        }
    }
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

fn assert_pose(w: &World, x: f64, y: f64, yaw_deg: f64) {
    let p = w.pose_in_world();
    assert!(
        (p.x - x).abs() < 1e-6 && (p.y - y).abs() < 1e-6,
        "position ({}, {}) != ({x}, {y})",
        p.x,
        p.y
    );
    let dy = ego_sim::wrap_angle(p.yaw - yaw_deg.to_radians());
    assert!(dy.abs() < 1e-6, "yaw {} != {yaw_deg}", p.yaw.to_degrees());
}

const START: Pose = Pose {
    x: 10.0,
    y: 10.0,
    yaw: 0.0,
    pitch: 0.0,
    height: 0.0,
};

#[test]
fn every_sla_moves_as_computed_by_hand() {
    for mode in [MotionMode::Merged, MotionMode::Sequential] {
        assert_pose(
            &run("Move forward 1.00 meters", mode, 1.0, START),
            11.0,
            10.0,
            0.0,
        );
        assert_pose(
            &run("Move backward 0.50 meters", mode, 1.0, START),
            9.5,
            10.0,
            0.0,
        );
        assert_pose(
            &run("Left sidewalk 0.40 meters", mode, 1.0, START),
            10.0,
            10.4,
            0.0,
        );
        assert_pose(
            &run("Right sidewalk 0.40 meters", mode, 1.0, START),
            10.0,
            9.6,
            0.0,
        );
        assert_pose(
            &run("Turn left 90.0 degrees", mode, 1.0, START),
            10.0,
            10.0,
            90.0,
        );
        assert_pose(
            &run("Turn right 30.0 degrees", mode, 1.0, START),
            10.0,
            10.0,
            -30.0,
        );
        assert_pose(
            &run("Move forward 1.00 meters", mode, 1.2, START),
            11.2,
            10.0,
            0.0,
        );
        let facing_up = Pose {
            yaw: FRAC_PI_2,
            ..START
        };
        assert_pose(
            &run(
                "Move forward 1.00 meters; Left sidewalk 0.50 meters",
                mode,
                1.0,
                facing_up,
            ),
            9.5,
            11.0,
            90.0,
        );
        let w = run("Look up 10.0 degrees", mode, 1.0, START);
        assert!((w.pose_in_world().pitch - 10f64.to_radians()).abs() < 1e-9);
        let w = run("Look down 70.0 degrees", mode, 1.0, START);
        assert!(
            (w.pose_in_world().pitch + 60f64.to_radians()).abs() < 1e-9,
            "pitch clamps at -60"
        );
        let w = run("Look up 40.0 degrees", mode, 1.0, START);
        assert!(
            (w.pose_in_world().pitch - 30f64.to_radians()).abs() < 1e-9,
            "pitch clamps at +30"
        );
        let w = run(
            "Lower down 0.30 meters; Rise up 0.20 meters",
            mode,
            1.0,
            START,
        );
        assert!((w.pose_in_world().height + 0.1).abs() < 1e-9);
        let w = run("Lower down 0.50 meters", mode, 1.0, START);
        assert!(
            (w.pose_in_world().height + 0.4).abs() < 1e-9,
            "height clamps at -0.4"
        );
        assert_eq!(w.collision_count(), 0);
    }
}

#[test]
fn turn_then_forward_is_a_turn_and_a_line_when_sequential() {
    assert_pose(
        &run(
            "Turn left 90.0 degrees; Move forward 1.00 meters",
            MotionMode::Sequential,
            1.0,
            START,
        ),
        10.0,
        11.0,
        90.0,
    );
}

#[test]
fn turn_then_forward_is_an_arc_when_merged() {
    // Arc of length d and total turn t: radius d/t, end (R sin t, R (1 - cos t)).
    let r = 1.0 / FRAC_PI_2;
    assert_pose(
        &run(
            "Turn left 90.0 degrees; Move forward 1.00 meters",
            MotionMode::Merged,
            1.0,
            START,
        ),
        10.0 + r,
        10.0 + r,
        90.0,
    );
    let t = 30f64.to_radians();
    let r = 0.6 / t;
    assert_pose(
        &run(
            "Turn right 30.0 degrees; Move forward 0.60 meters",
            MotionMode::Merged,
            1.0,
            START,
        ),
        10.0 + r * t.sin(),
        10.0 - r * (1.0 - t.cos()),
        -30.0,
    );
}

#[test]
fn yaw_wraps_around() {
    let a = Pose {
        yaw: 170f64.to_radians(),
        ..START
    };
    let w = run("Turn left 20.0 degrees", MotionMode::Merged, 1.0, a);
    assert_pose(&w, 10.0, 10.0, -170.0);
    assert!(w.pose_in_world().yaw < 0.0 && w.pose_in_world().yaw > -PI);
    let b = Pose {
        yaw: (-170f64).to_radians(),
        ..START
    };
    assert_pose(
        &run("Turn right 20.0 degrees", MotionMode::Sequential, 1.0, b),
        10.0,
        10.0,
        170.0,
    );
    assert_pose(
        &run(
            "Turn left 360.0 degrees",
            MotionMode::Sequential,
            1.0,
            START,
        ),
        10.0,
        10.0,
        0.0,
    );
}

fn walled() -> Scene {
    let mut s = Scene::empty([0.0, 0.0], [10.0, 10.0]);
    s.walls.push(Wall {
        from: [5.0, 0.0],
        to: [5.0, 10.0],
        thickness: 0.1,
        height: 2.5,
        color: "white".into(),
        openings: vec![],
    });
    s
}

#[test]
fn a_blocked_move_stops_at_contact_and_counts_one_collision() {
    let mut w = World::new(walled(), Pose::new(3.0, 5.0, 0.0), WorldOptions::default()).unwrap();
    let out = w.step(&Segment {
        vx: 0.5,
        duration: 10.0,
        ..Segment::default()
    });
    assert!(out.collided);
    assert_eq!(w.collision_count(), 1);
    let contact = 5.0 - 0.05 - 0.25;
    assert!(
        w.pose_in_world().x <= contact + 1e-9 && w.pose_in_world().x > contact - 1e-3,
        "x = {}",
        w.pose_in_world().x
    );
    assert!(out.executed < 10.0);
}

#[test]
fn sliding_follows_the_wall() {
    let mut options = WorldOptions::default();
    options.body.sliding = true;
    let mut w = World::new(walled(), Pose::new(4.0, 5.0, 45f64.to_radians()), options).unwrap();
    w.step(&Segment {
        vx: 0.5,
        duration: 4.0,
        ..Segment::default()
    });
    assert_eq!(w.collision_count(), 1);
    assert!(w.pose_in_world().x <= 4.7 + 1e-9);
    assert!(
        w.pose_in_world().y > 6.0,
        "slid along the wall: y = {}",
        w.pose_in_world().y
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]
    #[test]
    fn a_wall_is_never_penetrated(
        x in 0.3f64..4.7, y in 0.3f64..9.7, yaw in -PI..PI,
        segs in prop::collection::vec((-1.0f64..1.0, -0.6f64..0.6, -1.5f64..1.5, 0.0f64..4.0), 1..5),
        sliding in any::<bool>(),
    ) {
        let mut options = WorldOptions::default();
        options.body.sliding = sliding;
        let w = World::new(walled(), Pose::new(x, y, yaw), options);
        prop_assume!(w.is_ok());
        let mut w = w.unwrap();
        for (vx, vy, wz, duration) in segs {
            w.step(&Segment { vx, vy, wz, duration, ..Segment::default() });
            let p = w.pose_in_world();
            prop_assert!(p.x <= 5.0 - 0.05 - 0.25 + 1e-9, "penetrated the wall: x = {}", p.x);
            prop_assert!(p.x >= 0.25 - 1e-9 && p.y >= 0.25 - 1e-9 && p.y <= 9.75 + 1e-9, "left the floor: {p:?}");
        }
    }
}

fn bar_scene() -> Scene {
    let mut s = Scene::empty([0.0, 0.0], [10.0, 10.0]);
    s.boxes.push(BoxItem {
        name: "bar".into(),
        kind: "bar".into(),
        center: [5.0, 5.0, 1.1],
        size: [0.2, 6.0, 0.1],
        yaw_deg: 0.0,
        color: "red".into(),
        open: None,
        on: None,
    });
    s
}

#[test]
fn an_overhead_bar_blocks_standing_and_passes_crouched() {
    let planner = Planner::new(PlannerConfig::default()).unwrap();
    let mut w = World::new(
        bar_scene(),
        Pose::new(3.0, 5.0, 0.0),
        WorldOptions::default(),
    )
    .unwrap();
    step_plan(&mut w, &planner, "Move forward 4.00 meters");
    assert_eq!(w.collision_count(), 1);
    assert!(w.pose_in_world().x < 5.0 - 0.1 - 0.25 + 1e-9);

    let mut w = World::new(
        bar_scene(),
        Pose::new(3.0, 5.0, 0.0),
        WorldOptions::default(),
    )
    .unwrap();
    step_plan(
        &mut w,
        &planner,
        "Lower down 0.40 meters; Move forward 4.00 meters",
    );
    assert_eq!(w.collision_count(), 0);
    assert!((w.pose_in_world().x - 7.0).abs() < 1e-6);

    // Rising under the bar stops when the head would touch it.
    let start = Pose {
        height: -0.4,
        ..Pose::new(5.0, 5.0, 0.0)
    };
    let mut w = World::new(bar_scene(), start, WorldOptions::default()).unwrap();
    step_plan(&mut w, &planner, "Rise up 0.40 meters");
    assert_eq!(w.collision_count(), 1);
    assert!(
        w.pose_in_world().height < -0.29,
        "height {}",
        w.pose_in_world().height
    );
}

#[test]
fn the_same_seed_gives_identical_frames_and_logs() {
    let e = generate_episode(Suite::Vln, 4, 2).unwrap();
    let actions = "Turn left 30.0 degrees; Move forward 0.80 meters; Say hi to the man; Left sidewalk 0.30 meters";
    let go = |seed: u64| {
        let w = e
            .world(WorldOptions {
                noise: NoiseMode::Paper,
                seed,
                ..WorldOptions::default()
            })
            .unwrap();
        let mut w = decide(w, actions);
        let frame = w.render(&mut Renderer::new()).into_raw();
        (
            w.pose_in_world(),
            serde_json::to_string(w.events()).unwrap(),
            w.collision_count(),
            frame,
        )
    };
    let a = go(7);
    let b = go(7);
    assert_eq!(a, b);
    assert_eq!(
        generate_episode(Suite::Vln, 4, 2).unwrap(),
        e,
        "generation is deterministic"
    );
    let c = go(8);
    assert_ne!(a.0, c.0, "another noise seed moves differently");
}

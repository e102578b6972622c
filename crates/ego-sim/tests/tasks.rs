//! The tasks discriminate: doing nothing, wandering at random, or walking
//! straight ahead does not pass them.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use ego_action::{Action, Axis, Motion};
use ego_runtime::{Executor, ExecutorConfig};
use ego_sim::{Rng, SimIo, Suite, WorldOptions, episodes, lock};

const N: usize = 20;

#[test]
fn stopping_at_once_fails_every_suite() {
    for suite in Suite::ALL {
        for e in episodes(suite, 9, N).unwrap() {
            let w = e.world(WorldOptions::default()).unwrap();
            let v = e.rule.check(&w, true);
            assert!(!v.success, "{} passes by stopping: {}", e.id, e.instruction);
        }
    }
}

#[test]
fn random_motions_rarely_succeed() {
    let mut ex = Executor::new(ExecutorConfig::default()).unwrap();
    let mut rng = Rng::new(99);
    for suite in Suite::ALL {
        let mut ok = 0;
        for e in episodes(suite, 9, N).unwrap() {
            let mut io = SimIo::new(e.world(WorldOptions::default()).unwrap());
            for _ in 0..20 {
                let axis = *rng.pick(&Axis::ALL);
                let amount = if axis.is_angular() {
                    rng.range(-60.0, 60.0)
                } else {
                    rng.range(-1.0, 1.0)
                };
                let a: Vec<Action> = Motion::along(axis, amount)
                    .map(Action::Motion)
                    .into_iter()
                    .collect();
                io.execute(&mut ex, &a).unwrap();
            }
            if e.rule.check(&lock(&io.world), true).success {
                ok += 1;
            }
        }
        assert!(ok * 10 <= N, "{suite}: random motions pass {ok}/{N}");
    }
}

#[test]
fn always_moving_forward_five_meters_collides_in_traversal() {
    let mut ex = Executor::new(ExecutorConfig::default()).unwrap();
    let forward = ego_action::parse("Move forward 5.00 meters").unwrap();
    for e in episodes(Suite::Traverse, 9, N).unwrap() {
        let mut io = SimIo::new(e.world(WorldOptions::default()).unwrap());
        for _ in 0..10 {
            io.execute(&mut ex, &forward).unwrap();
        }
        let w = io.into_world();
        assert!(
            w.collision_count() > 0,
            "{} walked 50 m without a collision",
            e.id
        );
        assert!(!e.rule.check(&w, true).success, "{} passed", e.id);
    }
}

#[test]
fn suites_cover_their_conditions() {
    let count = |suite: Suite, key: &str| {
        let mut seen = std::collections::BTreeSet::new();
        for e in episodes(suite, 2, 40).unwrap() {
            if let Some(v) = e.meta.get(key) {
                seen.insert(v.clone());
            }
        }
        seen
    };
    assert_eq!(count(Suite::HriSingle, "task").len(), 4);
    assert!(count(Suite::HriMulti, "attribute").len() >= 5);
    assert_eq!(count(Suite::Manip, "position").len(), 3);
    assert_eq!(count(Suite::Manip, "task").len(), 2);
    assert_eq!(count(Suite::Manip, "seen").len(), 2);
    assert_eq!(count(Suite::Traverse, "task").len(), 2);
    assert_eq!(count(Suite::Traverse, "start_side").len(), 2);
    assert_eq!(count(Suite::Traverse, "crouch").len(), 2);
}

//! The oracle reaches the goal and satisfies the success rule on generated
//! episodes of every suite, from the episode start and from perturbed starts.
//! `ORACLE_EPISODES=N` runs more episodes per suite.
#![allow(missing_docs)]

use std::fmt::Write as _;

use ego_sim::{OracleConfig, Pose, Rng, Suite, WorldOptions, generate_episode, rollout_oracle};

#[test]
fn oracle_solves_every_suite() {
    let n = std::env::var("ORACLE_EPISODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6);
    let mut report = String::new();
    let mut all_ok = true;
    for suite in Suite::ALL {
        let mut ok = 0;
        for i in 0..n {
            let e = generate_episode(suite, 11, i).unwrap();
            let r = rollout_oracle(
                &e,
                None,
                WorldOptions::default(),
                OracleConfig::default(),
                80,
            )
            .unwrap();
            if r.verdict.success {
                ok += 1;
            } else {
                writeln!(
                    report,
                    "{} {}: {:?}\n  {:?}",
                    e.id, e.instruction, r.verdict.failures, r.decisions
                )
                .unwrap();
            }
        }
        writeln!(report, "{suite}: {ok}/{n}").unwrap();
        all_ok &= ok == n;
    }
    println!("{report}");
    assert!(all_ok, "{report}");
}

#[test]
fn oracle_recovers_from_perturbed_starts() {
    let mut rng = Rng::new(5);
    for suite in Suite::ALL {
        for i in 0..4 {
            let e = generate_episode(suite, 23, i).unwrap();
            let probe = e.world(WorldOptions::default()).unwrap();
            let start = (0..100)
                .map(|_| {
                    Pose::new(
                        e.start.x + rng.range(-0.5, 0.5),
                        e.start.y + rng.range(-0.5, 0.5),
                        e.start.yaw + rng.range(-1.5, 1.5),
                    )
                })
                .find(|s| probe.fits(s.x, s.y, 0.0))
                .unwrap();
            let r = rollout_oracle(
                &e,
                Some(start),
                WorldOptions::default(),
                OracleConfig::default(),
                80,
            )
            .unwrap();
            assert!(
                r.verdict.success,
                "{} from {start:?}: {:?}\n{:?}",
                e.id, r.verdict.failures, r.decisions
            );
        }
    }
}

#[test]
fn oracle_recovers_mid_episode_after_a_detour() {
    // Take the oracle off its path with a few arbitrary moves, then let it finish.
    let e = generate_episode(Suite::Vln, 3, 1).unwrap();
    let mut w = e.world(WorldOptions::default()).unwrap();
    let planner = ego_runtime::Planner::new(ego_runtime::PlannerConfig::default()).unwrap();
    let detour = ego_action::parse(
        "Turn left 120.0 degrees; Move forward 1.00 meters; Turn right 45.0 degrees",
    )
    .unwrap();
    ego_sim::execute(&mut w, &planner, &detour);
    let r = rollout_oracle(
        &e,
        Some(w.pose()),
        WorldOptions::default(),
        OracleConfig::default(),
        80,
    )
    .unwrap();
    assert!(
        r.verdict.success,
        "{:?}\n{:?}",
        r.verdict.failures, r.decisions
    );
}

//! The oracle reaches the goal and satisfies the success rule on generated
//! episodes of every suite, from the episode start and from perturbed starts.
//! `ORACLE_EPISODES=N` runs more episodes per suite.
#![allow(missing_docs, clippy::unwrap_used)] // test helpers unwrap like the tests do

use std::fmt::Write as _;

use ego_sim::{OracleConfig, Pose, Rng, Suite, WorldOptions, generate_episode, rollout_oracle};

/// `ORACLE_MODE=sequential`, `ORACLE_FACTOR=1.2`, `ORACLE_NOISE=paper` vary the executor.
fn setup() -> (WorldOptions, OracleConfig) {
    let var = |k: &str| std::env::var(k).ok();
    let mut config = OracleConfig::default();
    if let Some(m) = var("ORACLE_MODE") {
        config.planner.mode = m.parse().unwrap();
    }
    if let Some(f) = var("ORACLE_FACTOR") {
        config.planner.forward_factor = f.parse().unwrap();
    }
    let mut options = WorldOptions::default();
    if let Some(n) = var("ORACLE_NOISE") {
        options.noise = n.parse().unwrap();
    }
    (options, config)
}

#[test]
fn oracle_solves_every_suite() {
    let (options, config) = setup();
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
            let r = rollout_oracle(&e, None, options, config, 80).unwrap();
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
    let mut io = ego_sim::SimIo::new(e.world(WorldOptions::default()).unwrap());
    let mut ex = ego_runtime::Executor::new(ego_runtime::ExecutorConfig::default()).unwrap();
    let detour = ego_action::parse(
        "Turn left 120.0 degrees; Move forward 1.00 meters; Turn right 45.0 degrees",
    )
    .unwrap();
    io.execute(&mut ex, &detour).unwrap();
    let w = io.into_world();
    let r = rollout_oracle(
        &e,
        Some(w.pose_in_world()),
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

#[test]
#[ignore = "prints oracle decisions for reading: cargo test -p ego-sim --test oracle print -- --ignored --nocapture"]
fn print_oracle_decisions() {
    for suite in Suite::ALL {
        let e = generate_episode(suite, 1, 0).unwrap();
        let r = rollout_oracle(
            &e,
            None,
            WorldOptions::default(),
            OracleConfig::default(),
            80,
        )
        .unwrap();
        println!(
            "{}: {}\n  ref: {}\n  {}\n  events: {:?}\n",
            e.id,
            e.instruction,
            e.reference_nla,
            r.decisions.join("\n  "),
            r.world.events()
        );
    }
}

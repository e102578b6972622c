//! The benchmark end to end on the simulator: validity (the oracle succeeds,
//! trivial policies fail), determinism, and the report schema.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::sync::Arc;

use ego_eval::{BenchConfig, EpisodeResult, Report, generate, run_all, run_episode};
use ego_runtime::AgentConfig;
use ego_sim::PolicySpec;
use ego_sim::{NoiseMode, Suite};

fn config(policy: PolicySpec, suites: Vec<Suite>, episodes: usize) -> BenchConfig {
    BenchConfig {
        suites,
        episodes,
        runs: 1,
        seed: 7,
        policy,
        agent: AgentConfig {
            max_steps: 30,
            ..AgentConfig::default()
        },
        noise: NoiseMode::Off,
        save_frames: false,
    }
}

fn run(c: &BenchConfig) -> Vec<EpisodeResult> {
    let episodes = generate(c).unwrap();
    run_all(c, &episodes, &|_| Ok(())).unwrap()
}

#[test]
fn the_oracle_succeeds_on_every_suite() {
    let c = config(PolicySpec::Oracle, Suite::ALL.to_vec(), 2);
    for r in run(&c) {
        assert!(r.outcome.task_success, "{}: {:?}", r.id, r.failures);
        assert!(r.outcome.ended_by_policy, "{}", r.id);
        assert!(
            r.outcome.success_at(1.0),
            "{}: {:?}",
            r.id,
            r.outcome.distance_geodesic
        );
        assert_eq!(r.outcome.collisions, 0, "{}", r.id);
        assert!(
            (r.outcome.nla_f1() - 1.0).abs() < 1e-9,
            "{}: {:?} vs {:?}",
            r.id,
            r.outcome.nla_predicted,
            r.outcome.nla_reference
        );
    }
}

#[test]
fn stopping_at_once_fails_every_suite() {
    let c = config(PolicySpec::Stop, Suite::ALL.to_vec(), 2);
    for r in run(&c) {
        assert!(!r.outcome.task_success, "{} succeeded by stopping", r.id);
        assert_eq!(r.outcome.steps, 1);
    }
}

#[test]
fn always_forward_collides_in_traversal() {
    let c = config(PolicySpec::Forward, vec![Suite::Traverse], 3);
    for r in run(&c) {
        assert!(r.outcome.collisions > 0, "{}", r.id);
        assert!(!r.outcome.task_success, "{}", r.id);
    }
}

fn without_timings(r: &EpisodeResult) -> serde_json::Value {
    let mut v = serde_json::to_value(&r.record).unwrap();
    for s in v["steps"].as_array_mut().unwrap() {
        s["timings"] = serde_json::Value::Null;
    }
    v
}

#[test]
fn a_seeded_episode_replays_identically() {
    for policy in [PolicySpec::Oracle, PolicySpec::Random] {
        let mut c = config(policy, vec![Suite::HriMulti], 1);
        c.noise = NoiseMode::Paper;
        let e = Arc::new(ego_sim::generate_episode(Suite::HriMulti, 7, 0).unwrap());
        let a = run_episode(&e, 1, &c).unwrap();
        let b = run_episode(&e, 1, &c).unwrap();
        // Wall-clock timings are the only fields allowed to differ.
        assert_eq!(without_timings(&a), without_timings(&b));
        assert_eq!(
            serde_json::to_string(&a.events).unwrap(),
            serde_json::to_string(&b.events).unwrap()
        );
        assert_eq!(a.path, b.path);
        let other_run = run_episode(&e, 2, &c).unwrap();
        assert_ne!(
            a.path, other_run.path,
            "runs are independent draws of the noise"
        );
    }
}

#[test]
fn the_report_round_trips_through_json() {
    let mut c = config(PolicySpec::Random, vec![Suite::Manip, Suite::Traverse], 2);
    c.runs = 2;
    c.agent.max_steps = 5;
    let results = run(&c);
    let report = Report::from_results("random", c.seed, c.episodes, c.runs, "off", &results);
    assert_eq!(report.suites.len(), 2);
    for s in report.suites.values() {
        assert_eq!(s.runs.len(), 2);
        assert_eq!(s.mean.success_at.len(), 8);
        assert!(s.mean.success_at.contains_key("0.5") && s.mean.success_at.contains_key("3.0"));
        assert!(
            s.mean.task_success.abs() < 1e-12,
            "random never stops, so never succeeds"
        );
    }
    let json = report.to_json();
    let back: Report = serde_json::from_str(&json).unwrap();
    assert_eq!(back, report);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    for key in [
        "success_at",
        "task_success",
        "nla_f1",
        "view_similarity",
        "collisions_per_episode",
        "steps",
        "decide_ms_p50",
        "decide_ms_p90",
    ] {
        assert!(v["suites"]["manip"]["mean"].get(key).is_some(), "{key}");
        assert!(v["suites"]["manip"]["runs"][0].get(key).is_some(), "{key}");
    }
    let md = report.to_markdown();
    assert!(
        md.contains("## manip") && md.contains("SR@0.5") && md.contains("| mean |"),
        "{md}"
    );
}

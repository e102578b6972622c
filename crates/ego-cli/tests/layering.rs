//! The crate graph points one way. Every workspace crate has a tier, and a
//! crate depends (normal, build or dev dependency) only on crates of lower
//! tiers; crates of one tier never depend on each other. The tiers, lowest
//! first, as the README's Layout section draws them:
//!
//! 0. `ego-action`, `ego-rng`, `ego-shard` — the action language · seeded randomness ·
//!    work split over machines
//! 1. `ego-context` — memory, sample, prompt
//! 2. `ego-policy` — the Policy trait and the robot-usable policies
//! 3. `ego-qwen3vl` — native inference (a Policy)
//! 4. `ego-runtime` — executor, safety, agent loop
//! 5. `ego-sim`, `ego-g1` — the bodies: the simulator and the robot
//! 6. `ego-eval`, `ego-data`, `ego-serve` — benchmark, dataset builders, HTTP server
//! 7. `ego-cli` — the binary
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::collections::BTreeMap;
use std::process::Command;

const TIERS: &[&[&str]] = &[
    &["ego-action", "ego-rng", "ego-shard"],
    &["ego-context"],
    &["ego-policy"],
    &["ego-qwen3vl"],
    &["ego-runtime"],
    &["ego-sim", "ego-g1"],
    &["ego-eval", "ego-data", "ego-serve"],
    &["ego-cli"],
];

fn tier(name: &str) -> Option<usize> {
    TIERS.iter().position(|t| t.contains(&name))
}

/// Workspace crate → the workspace crates it depends on (any kind).
fn graph() -> BTreeMap<String, Vec<(String, String)>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let members: Vec<String> = m["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    m["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| members.iter().any(|m| m == d["name"].as_str().unwrap()))
                .map(|d| {
                    (
                        d["name"].as_str().unwrap().to_string(),
                        d["kind"].as_str().unwrap_or("normal").to_string(),
                    )
                })
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

#[test]
fn every_crate_depends_only_on_lower_tiers() {
    let graph = graph();
    let mut upward = Vec::new();
    for (krate, deps) in &graph {
        let Some(t) = tier(krate) else {
            panic!("{krate} has no tier: place it in TIERS (and the README's Layout)");
        };
        for (dep, kind) in deps {
            let d = tier(dep).unwrap_or(usize::MAX);
            if d >= t {
                upward.push(format!("{krate} (tier {t}) → {dep} (tier {d}, {kind})"));
            }
        }
    }
    assert!(
        upward.is_empty(),
        "edges that do not point down:\n{}",
        upward.join("\n")
    );
    assert!(graph.len() >= 10, "{graph:?}");
}

#[test]
fn the_check_would_catch_the_edge_it_is_for() {
    // ego-data → ego-eval was the edge this check was written against.
    let (data, eval) = (tier("ego-data").unwrap(), tier("ego-eval").unwrap());
    assert!(eval >= data, "a same-tier edge is refused");
    assert!(tier("ego-sim").unwrap() < tier("ego-eval").unwrap());
}

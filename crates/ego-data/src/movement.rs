//! Movement between two frames: the paper's "unsupervised movement
//! prediction data" (10,575 samples in its training mix). Two egocentric
//! views of one place and the structured actions that take the first view to
//! the second.
//!
//! # Prompt form
//!
//! An EgoActing sample with no history and two recent entries, both at the
//! recent height (480p) and both with `"actions": null`: the view before the
//! movement (`t` 0) and the view after it (`t` 1). The instruction is
//! [`MOVEMENT_INSTRUCTION`]. The target is the canonical action text of the
//! movement, in the order the body executes it: a turn first, then a forward
//! step or a sidewalk step (`Turn left 34.0 degrees; Move forward 0.85
//! meters`, `Right sidewalk 0.40 meters`, `Turn right 62.0 degrees`).
//!
//! `--from poses` (recorded trajectories) is in [`crate::movement_poses`],
//! with the same prompt form and a target solved for the same planner.
//!
//! # Sampling of pairs (`--from sim`)
//!
//! Scenes are those of generated episodes (`--suite`, `--seed`,
//! `--episodes`); one unit per scene, `--pairs` pairs each. Pair `k` of a
//! scene draws from its own seeded stream (`Rng::derive(seed, "<episode
//! id>/movement", k)`), so a pair does not depend on the others or on the
//! shard it lands in:
//! - the kind, uniformly: turn only, forward only, turn then forward,
//!   sidewalk only;
//! - a turn of 10° to 90° either way (uniform magnitude, fair sign);
//! - a forward step of 0.3 m to 2.0 m; a sidewalk step of 0.2 m to 0.8 m
//!   either way;
//! - the first pose uniform on the floor rectangle with uniform heading and
//!   level head, kept when its clearance on the navigation grid is at least
//!   the body radius plus [`MARGIN`] and the straight path to the planned
//!   second pose keeps it (`NavGrid::is_free`, `NavGrid::line_free`);
//! - the second pose is where the movement's action text, executed from the
//!   first through the runtime's planner and executor (the robot's), leaves
//!   the body (turn and step merged into one motion as on the robot), kept
//!   when the body met nothing; at most [`TRIES`] draws, else the pair is
//!   skipped (`no_free_pair`).
//!
//! So the target is exactly what, executed, takes the first view to the
//! second. Both views are rendered by the simulator's camera (640×480, 87°
//! HFOV, standing height) and written as JPEGs like every other source.

use std::sync::Arc;

use ego_action::{Action, Axis, Motion};
use ego_context::{ImageOptions, RecentEntry, Sample, scale_and_encode};
use ego_rng::Rng;
use ego_runtime::{Executor, ExecutorConfig};
use ego_sim::{
    BodyConfig, Camera, Episode, NavGrid, PathOptions, Pose, SimIo, Suite, WorldOptions,
    render_pose,
};

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::manifest::Manifest;

/// The instruction of every movement sample.
pub const MOVEMENT_INSTRUCTION: &str = "The first image is the view before a movement and the \
    second the view after it. Give the movement that takes the first view to the second.";
/// Clearance kept beyond the body radius, m.
pub const MARGIN: f64 = 0.1;
/// Draws per pair before it is skipped.
pub const TRIES: usize = 200;
/// Most pairs per scene.
pub const MAX_PAIRS: usize = 10_000;

/// The `movement` source's settings.
#[derive(Debug, Clone)]
pub struct MovementConfig {
    /// Suites whose scenes are used.
    pub suites: Vec<Suite>,
    /// Scenes (episodes) per suite.
    pub episodes: usize,
    /// Generator seed.
    pub seed: u64,
    /// Pairs per scene.
    pub pairs: usize,
}

impl MovementConfig {
    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "from": "sim",
            "suites": self.suites.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
            "episodes": self.episodes,
            "pairs": self.pairs,
            "turn_deg": [10.0, 90.0],
            "forward_m": [0.3, 2.0],
            "sidewalk_m": [0.2, 0.8],
            "margin_m": MARGIN,
        })
    }
}

/// One sampled movement: the turn (radians, left positive), then a step
/// along the new heading (`forward`) or sideways (`lateral`, left positive).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Movement {
    turn: f64,
    forward: f64,
    lateral: f64,
}

impl Movement {
    fn draw(rng: &mut Rng) -> Movement {
        let mut m = Movement {
            turn: 0.0,
            forward: 0.0,
            lateral: 0.0,
        };
        let signed = |rng: &mut Rng, lo: f64, hi: f64| {
            let v = rng.range(lo, hi);
            if rng.coin() { v } else { -v }
        };
        match rng.index(4) {
            0 => m.turn = signed(rng, 10.0, 90.0).to_radians(),
            1 => m.forward = rng.range(0.3, 2.0),
            2 => {
                m.turn = signed(rng, 10.0, 90.0).to_radians();
                m.forward = rng.range(0.3, 2.0);
            }
            _ => m.lateral = signed(rng, 0.2, 0.8),
        }
        m
    }

    /// The pose after the movement.
    fn apply(&self, a: &Pose) -> Pose {
        let yaw = a.yaw + self.turn;
        let (s, c) = yaw.sin_cos();
        let mut b = *a;
        b.yaw = ego_sim::wrap_angle(yaw);
        b.x += self.forward * c - self.lateral * s;
        b.y += self.forward * s + self.lateral * c;
        b
    }

    /// Canonical action text, rounded as printed (turn first).
    fn text(&self) -> String {
        let actions: Vec<Action> = [
            (Axis::Yaw, self.turn.to_degrees()),
            (Axis::Forward, self.forward),
            (Axis::Lateral, self.lateral),
        ]
        .into_iter()
        .filter(|(_, amount)| *amount != 0.0)
        .filter_map(|(axis, amount)| Motion::along(axis, amount))
        .map(Action::Motion)
        .collect();
        ego_action::print(&actions)
    }
}

/// Executes `m` from `a` through the runtime's executor in the episode's
/// world: the pose it ends at, or `None` when the body collided.
fn execute(e: &Episode, a: Pose, m: &Movement) -> Option<Pose> {
    let actions = ego_action::parse(&m.text()).ok()?;
    let world = e.world_from(a, WorldOptions::default()).ok()?;
    let mut executor = Executor::new(ExecutorConfig::default()).ok()?;
    let mut io = SimIo::new(world);
    io.execute(&mut executor, &actions).ok()?;
    let w = io.into_world();
    (w.collision_count() == 0).then(|| w.pose_in_world())
}

/// Pair `k` in the scene of `e`, or `None` after [`TRIES`] draws.
fn pair(e: &Episode, grid: &NavGrid, seed: u64, k: usize) -> Option<(Pose, Pose, Movement)> {
    let mut rng = Rng::derive(seed, &format!("{}/movement", e.id), k as u64);
    let m = Movement::draw(&mut rng);
    // Standing room for the body plus the margin, on the grid the oracle plans on.
    let room = PathOptions {
        margin: MARGIN,
        crouch: false,
        ..PathOptions::GEODESIC
    };
    let (lo, hi) = (e.scene.floor.min, e.scene.floor.max);
    for _ in 0..TRIES {
        let a = Pose::new(
            rng.range(lo[0], hi[0]),
            rng.range(lo[1], hi[1]),
            rng.range(-std::f64::consts::PI, std::f64::consts::PI),
        );
        let planned = m.apply(&a);
        if !grid.is_free(a.x, a.y, &room)
            || !grid.line_free((a.x, a.y), (planned.x, planned.y), &room)
        {
            continue;
        }
        if let Some(b) = execute(e, a, &m) {
            return Some((a, b, m));
        }
    }
    None
}

/// The sample of one pair (the prompt form above): the two views as recent
/// entries at `t` 0 and 1 without actions, `target` as the target, `source`
/// `movement` in the meta.
pub(crate) fn movement_sample(
    first: ego_context::ImageRef,
    second: ego_context::ImageRef,
    target: String,
) -> Result<Sample> {
    let recent = vec![
        RecentEntry {
            image: first,
            t: 0.0,
            actions: None,
        },
        RecentEntry {
            image: second,
            t: 1.0,
            actions: None,
        },
    ];
    let mut sample = Sample::new(MOVEMENT_INSTRUCTION, Vec::new(), recent)?;
    sample.target = Some(target);
    sample.meta.insert("source".into(), "movement".into());
    Ok(sample)
}

fn unit_samples(config: &MovementConfig, e: &Episode, cx: &mut UnitContext<'_>) -> Result<()> {
    let body = BodyConfig::default();
    let grid = NavGrid::new(&e.scene, &body);
    let camera = Camera::default();
    let h = cx.options().recent_height;
    let quality = cx.options().jpeg_quality;
    for k in 0..config.pairs {
        let Some((a, b, m)) = pair(e, &grid, config.seed, k) else {
            cx.skip("no_free_pair");
            continue;
        };
        let mut view = |key: String, pose: &Pose| -> Result<ego_context::ImageRef> {
            let img = render_pose(&e.scene, pose, &camera, &body);
            cx.image(&key, h, || {
                Ok(Arc::new(scale_and_encode(&img, h, quality)?))
            })
        };
        let first = view(format!("{k:05}a"), &a)?;
        let second = view(format!("{k:05}b"), &b)?;
        let mut sample = movement_sample(first, second, m.text())?;
        let meta = &mut sample.meta;
        meta.insert("from".into(), "sim".into());
        meta.insert("scene".into(), e.id.clone().into());
        meta.insert("pair".into(), k.into());
        meta.insert(
            "poses".into(),
            serde_json::json!([
                [a.x, a.y, a.yaw.to_degrees()],
                [b.x, b.y, b.yaw.to_degrees()]
            ]),
        );
        cx.push(sample)?;
    }
    Ok(())
}

/// Refuses a pair count outside `1..=MAX_PAIRS`, naming `--pairs`.
pub(crate) fn check_pairs(pairs: usize) -> Result<()> {
    if pairs == 0 || pairs > MAX_PAIRS {
        return Err(Error::Option(format!(
            "--pairs {pairs} must be 1..={MAX_PAIRS}"
        )));
    }
    Ok(())
}

/// Builds (or resumes) a movement dataset from simulator scenes in `dir`.
pub fn build_movement(
    dir: &std::path::Path,
    config: &MovementConfig,
    shard_size: usize,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    check_pairs(config.pairs)?;
    let mut units = Vec::new();
    for &suite in &config.suites {
        for e in ego_sim::episodes(suite, config.seed, config.episodes)? {
            units.push((e.id.clone(), Arc::new(e)));
        }
    }
    let spec = BuildSpec {
        source: "movement".into(),
        params: config.params(),
        seed: Some(config.seed),
        shard_size,
        part,
        images: ImageOptions::default(),
        inputs: Vec::new(),
    };
    build(
        dir,
        &spec,
        &units,
        &|e, cx| unit_samples(config, e, cx),
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_text_takes_the_first_pose_to_the_second() {
        let mut rng = Rng::new(5);
        for _ in 0..200 {
            let m = Movement::draw(&mut rng);
            let a = Pose::new(1.0, 2.0, 0.3);
            let b = m.apply(&a);
            // Replaying the printed text from a reaches b (to print rounding).
            let actions = ego_action::parse(&m.text()).unwrap();
            let mut p = a;
            for act in &actions {
                let Action::Motion(mo) = act else {
                    panic!("{act:?}")
                };
                let d = mo.signed();
                match mo.axis() {
                    Axis::Yaw => p.yaw += d.to_radians(),
                    Axis::Forward => {
                        p.x += d * p.yaw.cos();
                        p.y += d * p.yaw.sin();
                    }
                    Axis::Lateral => {
                        p.x -= d * p.yaw.sin();
                        p.y += d * p.yaw.cos();
                    }
                    other => panic!("{other:?}"),
                }
            }
            assert!(
                p.distance_to(b.x, b.y) < 0.01,
                "{}: {p:?} vs {b:?}",
                m.text()
            );
            assert!(ego_sim::wrap_angle(p.yaw - b.yaw).abs() < 0.001);
        }
    }
}

#[cfg(test)]
mod executed {
    use super::*;

    #[test]
    fn the_second_view_is_where_the_executed_text_leaves_the_body() {
        let e = ego_sim::generate_episode(Suite::Vln, 2, 0).unwrap();
        let body = BodyConfig::default();
        let grid = NavGrid::new(&e.scene, &body);
        let mut found = 0;
        for k in 0..12 {
            let Some((a, b, m)) = pair(&e, &grid, 9, k) else {
                continue;
            };
            found += 1;
            // Replaying the text once more from the first pose ends at the second.
            let again = execute(&e, a, &m).unwrap();
            assert!(again.distance_to(b.x, b.y) < 1e-9, "{}", m.text());
            // The executor turns by the text's angle exactly and travels at most
            // its distance; it merges a turn with a step into one motion, so the
            // end is not where turning first and stepping after would put it
            // (0.43 to 0.62 m apart for the merged pairs here).
            let turned = ego_sim::wrap_angle(b.yaw - a.yaw - m.turn);
            assert!(turned.abs() < 0.01, "{}: heading off by {turned}", m.text());
            let travelled = a.distance_to(b.x, b.y);
            assert!(
                travelled <= m.forward.abs() + m.lateral.abs() + 0.02,
                "{}: {travelled}",
                m.text()
            );
            let apart = m.apply(&a).distance_to(b.x, b.y);
            eprintln!("{:<50} executed vs turn-then-step: {apart:.3} m", m.text());
        }
        assert!(found >= 10, "{found} of 12 pairs found");
    }
}

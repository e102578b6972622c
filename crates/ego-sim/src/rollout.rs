//! Running the oracle through an episode (for tests, demonstrations and the
//! CLI), through the runtime's executor on the world's [`SimIo`]: the same
//! budget, safety clamp, ramps and watchdog as the benchmark and the robot.
//! The agent loop with memory and policies lives in the runtime.

use ego_runtime::{Executor, ExecutorConfig};

use crate::error::Result;
use crate::geom::Pose;
use crate::oracle::{Oracle, OracleConfig};
use crate::sim_io::{SimIo, lock};
use crate::task::{Episode, Verdict};
use crate::world::{World, WorldOptions};

/// An oracle run through an episode.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// The world at the end.
    pub world: World,
    /// The oracle's decisions, as text.
    pub decisions: Vec<String>,
    /// Whether the oracle ended the episode (a terminal NLA or Stop).
    pub ended_by_policy: bool,
    /// The episode's success rule applied at the end.
    pub verdict: Verdict,
}

/// Runs the oracle from `start` (default: the episode's start) for at most
/// `max_decisions`, with a final NLA as an implicit stop (the executor's rule).
pub fn rollout_oracle(
    episode: &Episode,
    start: Option<Pose>,
    options: WorldOptions,
    config: OracleConfig,
    max_decisions: usize,
) -> Result<Rollout> {
    let world = episode.world_from(start.unwrap_or(episode.start), options)?;
    let oracle = Oracle::new(episode, config)?;
    let mut executor = Executor::new(ExecutorConfig {
        planner: config.planner,
        ..ExecutorConfig::default()
    })?;
    let mut io = SimIo::new(world);
    let mut decisions = Vec::new();
    let mut ended = false;
    for _ in 0..max_decisions {
        let actions = oracle.next_actions(&lock(&io.world));
        decisions.push(ego_action::print(&actions));
        let report = io.execute(&mut executor, &actions)?;
        if report.ending.is_some() {
            ended = true;
            break;
        }
        if report.preempted.is_some() {
            break;
        }
    }
    let world = io.into_world();
    let verdict = episode.rule.check(&world, ended);
    Ok(Rollout {
        world,
        decisions,
        ended_by_policy: ended,
        verdict,
    })
}

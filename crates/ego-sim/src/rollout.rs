//! Executing action text on a world, and running the oracle through an
//! episode (for tests, demonstrations and the CLI; the agent loop with
//! memory and policies lives in the runtime).

use ego_action::Action;
use ego_runtime::{PlanStep, Planner};

use crate::error::Result;
use crate::event::Event;
use crate::geom::Pose;
use crate::oracle::{Oracle, OracleConfig};
use crate::task::{Episode, Verdict};
use crate::world::{World, WorldOptions};

/// What executing one decision did.
#[derive(Debug, Clone, PartialEq)]
pub struct Executed {
    /// The policy said `Stop and no action`.
    pub stopped: bool,
    /// Natural language actions run, with their events.
    pub events: Vec<Event>,
    /// Segments that were blocked.
    pub collisions: usize,
}

/// Plans and executes actions on a world: motion segments through
/// [`World::step`], NLAs through [`World::act`], until a stop.
pub fn execute(world: &mut World, planner: &Planner, actions: &[Action]) -> Executed {
    let mut out = Executed {
        stopped: false,
        events: Vec::new(),
        collisions: 0,
    };
    for step in planner.plan_steps(actions) {
        match step {
            PlanStep::Move(seg) => {
                if world.step(&seg).collided {
                    out.collisions += 1;
                }
            }
            PlanStep::Nla(a) => out.events.push(world.act(&a)),
            PlanStep::Stop => {
                out.stopped = true;
                break;
            }
        }
    }
    out
}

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
/// `max_decisions`, with a final NLA as an implicit stop.
pub fn rollout_oracle(
    episode: &Episode,
    start: Option<Pose>,
    options: WorldOptions,
    config: OracleConfig,
    max_decisions: usize,
) -> Result<Rollout> {
    let mut world = episode.world_from(start.unwrap_or(episode.start), options)?;
    let oracle = Oracle::new(episode, config)?;
    let planner = Planner::new(config.planner)?;
    let mut decisions = Vec::new();
    let mut ended = false;
    for _ in 0..max_decisions {
        let actions = oracle.next_actions(&world);
        decisions.push(ego_action::print(&actions));
        let ex = execute(&mut world, &planner, &actions);
        if ex.stopped || !ex.events.is_empty() {
            ended = true;
            break;
        }
    }
    let verdict = episode.rule.check(&world, ended);
    Ok(Rollout {
        world,
        decisions,
        ended_by_policy: ended,
        verdict,
    })
}

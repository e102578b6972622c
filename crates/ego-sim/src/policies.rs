//! The policies a simulated episode can run: the simulator's own (`oracle`,
//! which reads the world, `random` and `forward`) and every robot-usable one
//! of `ego-policy` (`stop`, `replay:FILE`, `http`, one shared in-process model).

use std::fmt::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use ego_context::Sample;
use ego_policy::{
    ConstantPolicy, Decision, HttpConfig, HttpPolicy, Policy, ScriptedPolicy, SessionPolicy,
    SharedPolicy,
};

use crate::error::{Error, Result};
use crate::oracle::{Oracle, OracleConfig};
use crate::sim_io::{SharedWorld, lock};
use crate::task::Episode;
use ego_rng::Rng;

/// Which policy to run, as named on the command line.
#[derive(Debug, Clone)]
pub enum PolicySpec {
    /// The privileged expert.
    Oracle,
    /// Stops at once.
    Stop,
    /// Random SLAs, never stopping (the step limit ends it).
    Random,
    /// Always `Move forward 5.00 meters`: it must collide in traversal.
    Forward,
    /// Decisions read from a file, one per line, in order.
    Replay(PathBuf),
    /// An OpenAI-compatible server.
    Http(HttpConfig),
    /// EgoActing sessions on `egoactor serve`: one frame up per step.
    Session(HttpConfig),
    /// One in-process policy loaded once and shared by every episode (the
    /// native Qwen3-VL engine); episodes then run one at a time.
    Shared(SharedPolicy),
}

impl PolicySpec {
    /// The name used in reports.
    pub fn name(&self) -> String {
        match self {
            PolicySpec::Oracle => "oracle".into(),
            PolicySpec::Stop => "stop".into(),
            PolicySpec::Random => "random".into(),
            PolicySpec::Forward => "forward".into(),
            PolicySpec::Replay(p) => format!("replay:{}", p.display()),
            PolicySpec::Http(c) => format!("http:{}", c.model),
            PolicySpec::Session(c) => format!("session:{}", c.model),
            PolicySpec::Shared(p) => p.model().to_string(),
        }
    }

    /// Whether two runs can differ (and are worth repeating).
    pub fn is_stochastic(&self) -> bool {
        match self {
            PolicySpec::Random | PolicySpec::Http(_) | PolicySpec::Session(_) => true,
            PolicySpec::Shared(p) => p.is_stochastic(),
            _ => false,
        }
    }

    /// Parses `oracle`, `stop`, `random`, `forward` or `replay:FILE`; `http`
    /// needs its configuration and is built by [`PolicySpec::Http`].
    pub fn parse_simple(name: &str) -> Result<PolicySpec> {
        Ok(match name {
            "oracle" => PolicySpec::Oracle,
            "stop" => PolicySpec::Stop,
            "random" => PolicySpec::Random,
            "forward" => PolicySpec::Forward,
            other => match other.strip_prefix("replay:") {
                Some(path) if !path.is_empty() => PolicySpec::Replay(PathBuf::from(path)),
                _ => return Err(Error::UnknownPolicy(other.to_string())),
            },
        })
    }

    /// The policy for one episode run. `seed` is the run's episode seed (the
    /// agent passes it again through [`Policy::begin_episode`]).
    pub fn build(
        &self,
        episode: &Episode,
        world: &SharedWorld,
        seed: u64,
    ) -> Result<Box<dyn Policy + Send>> {
        Ok(match self {
            PolicySpec::Oracle => Box::new(OraclePolicy {
                oracle: Oracle::new(episode, OracleConfig::default())?,
                world: world.clone(),
            }),
            PolicySpec::Stop => Box::new(ConstantPolicy::stop()),
            PolicySpec::Forward => {
                Box::new(ConstantPolicy::new("forward", "Move forward 5.00 meters"))
            }
            PolicySpec::Random => Box::new(RandomPolicy {
                rng: Rng::derive(seed, "random", 0),
            }),
            PolicySpec::Replay(path) => Box::new(ScriptedPolicy::from_file(path)?),
            PolicySpec::Http(config) => Box::new(HttpPolicy::new(config.clone())?),
            PolicySpec::Session(config) => Box::new(SessionPolicy::new(config.clone())?),
            PolicySpec::Shared(p) => Box::new(p.clone()),
        })
    }
}

/// The oracle as a policy: it ignores the images and reads the world.
struct OraclePolicy {
    oracle: Oracle,
    world: SharedWorld,
}

impl Policy for OraclePolicy {
    fn model(&self) -> &'static str {
        "oracle"
    }

    fn decide(&mut self, _sample: &Sample) -> ego_policy::Result<Decision> {
        let t = Instant::now();
        let text = self.oracle.next_text(&lock(&self.world));
        Ok(Decision::from_text(
            "oracle",
            text,
            Duration::ZERO,
            t.elapsed(),
            1,
        ))
    }
}

/// Random SLAs in the paper's style: a turn and a forward move, sometimes a
/// sidewalk or a glance; it never stops.
struct RandomPolicy {
    rng: Rng,
}

impl Policy for RandomPolicy {
    fn model(&self) -> &'static str {
        "random"
    }

    fn begin_episode(&mut self, seed: u64) {
        self.rng = Rng::derive(seed, "random", 0);
    }

    fn decide(&mut self, _sample: &Sample) -> ego_policy::Result<Decision> {
        let r = &mut self.rng;
        let turn = r.range(-60.0, 60.0);
        let dir = if turn >= 0.0 { "left" } else { "right" };
        let mut text = format!(
            "Turn {dir} {:.1} degrees; Move forward {:.2} meters",
            turn.abs(),
            r.range(0.1, 1.0)
        );
        if r.coin() {
            let side = if r.coin() { "Left" } else { "Right" };
            let _ = write!(text, "; {side} sidewalk {:.2} meters", r.range(0.1, 0.4));
        }
        Ok(Decision::from_text(
            "random",
            text,
            Duration::ZERO,
            Duration::ZERO,
            1,
        ))
    }
}

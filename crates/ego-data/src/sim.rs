//! Simulator demonstrations and `DAgger`: drive episodes through the agent loop
//! and executor the robot uses, and label every visited state with the
//! oracle's action from that state.
//!
//! One code path serves both sources. A labelling wrapper around the policy
//! sees each EgoActing sample the agent builds (exactly what the policy sees
//! at inference: the agent's own episode memory, frames at 480p/240p, the
//! executed actions on the recent entries), asks [`Oracle::next_actions`] on
//! the world at that state for the label, and passes the sample on to the
//! policy that drives. With `--policy oracle` the label is what is executed
//! (demonstrations); with any other policy the states are the policy's and
//! the labels the expert's (`DAgger`).

use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use ego_context::{HistoryEntry, ImageRef, RecentEntry, Sample, select_frames};
use ego_policy::{Decision, Policy};
use ego_runtime::{Agent, AgentConfig};
use ego_sim::{
    Episode, NoiseMode, Oracle, OracleConfig, PolicySpec, SharedWorld, SimIo, Suite, lock,
};

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::manifest::Manifest;

/// What to run for a simulator or `DAgger` dataset.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// The suites.
    pub suites: Vec<Suite>,
    /// Episodes per suite.
    pub episodes: usize,
    /// Generator seed (episodes are `<suite>-<seed>-<index>`).
    pub seed: u64,
    /// The policy that drives: `oracle` for demonstrations, anything else for `DAgger`.
    pub policy: PolicySpec,
    /// Agent and executor settings.
    pub agent: AgentConfig,
    /// Actuation noise.
    pub noise: NoiseMode,
}

impl SimConfig {
    /// `sim` when the oracle drives, else `dagger`.
    pub fn source(&self) -> &'static str {
        if matches!(self.policy, PolicySpec::Oracle) {
            "sim"
        } else {
            "dagger"
        }
    }

    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "suites": self.suites.iter().map(|s| s.as_str()).collect::<Vec<_>>(),
            "episodes": self.episodes,
            "policy": self.policy.name(),
            "max_steps": self.agent.max_steps,
            "motion": format!("{:?}", self.agent.executor.planner.mode),
            "forward_factor": self.agent.executor.planner.forward_factor,
            "noise": format!("{:?}", self.noise),
        })
    }
}

/// One visited state: the sample the agent built and the oracle's label.
struct Visit {
    sample: Sample,
    label: String,
}

/// The labelling wrapper: records (sample, oracle label), then lets the
/// driving policy decide (or answers the label itself when the oracle drives).
struct Labelling {
    drive: Option<Box<dyn Policy + Send>>,
    oracle: Oracle,
    world: SharedWorld,
    visits: Arc<Mutex<Vec<Visit>>>,
}

impl Policy for Labelling {
    fn model(&self) -> &str {
        self.drive.as_ref().map_or("oracle", |p| p.model())
    }

    fn begin_episode(&mut self, seed: u64) {
        if let Some(p) = &mut self.drive {
            p.begin_episode(seed);
        }
    }

    fn decide(&mut self, sample: &Sample) -> ego_policy::Result<Decision> {
        let label = ego_action::print(&self.oracle.next_actions(&lock(&self.world)));
        (self.visits.lock().unwrap_or_else(PoisonError::into_inner)).push(Visit {
            sample: sample.clone(),
            label: label.clone(),
        });
        match &mut self.drive {
            Some(p) => p.decide(sample),
            None => Ok(Decision::from_text(
                "oracle",
                label,
                Duration::ZERO,
                Duration::ZERO,
                1,
            )),
        }
    }
}

/// The episodes of a configuration, as build units.
pub fn sim_units(config: &SimConfig) -> Result<Vec<(String, Arc<Episode>)>> {
    let mut out = Vec::new();
    for &suite in &config.suites {
        for e in ego_sim::episodes(suite, config.seed, config.episodes)? {
            out.push((e.id.clone(), Arc::new(e)));
        }
    }
    Ok(out)
}

/// Runs one episode and writes a sample per decision step.
pub fn sim_unit(config: &SimConfig, episode: &Episode, cx: &mut UnitContext<'_>) -> Result<()> {
    // The benchmark's world seed for run 1, so data and `egoactor bench` see the same episode.
    // Run 1 of the benchmark: the same world the bench's first run sees.
    let mut io = SimIo::for_episode(episode, 1, config.noise)?;
    // The benchmark's seed for run 1 of this episode.
    let seed = ego_rng::derive_seed(config.seed, &episode.id, 1);
    let drive = match config.policy {
        PolicySpec::Oracle => None,
        ref spec => Some(spec.build(episode, &io.world, seed)?),
    };
    let visits = Arc::new(Mutex::new(Vec::new()));
    let policy = Labelling {
        drive,
        oracle: Oracle::new(episode, OracleConfig::default())?,
        world: io.world.clone(),
        visits: visits.clone(),
    };
    let mut agent = Agent::new(config.agent, Box::new(policy))?
        .with_clock(io.clock())
        .with_image_options(cx.options().clone());
    let record = agent.run(&episode.instruction, seed, &mut io.agent_io(), &mut |_| {});
    drop(agent);
    let visits = std::mem::take(&mut *visits.lock().unwrap_or_else(PoisonError::into_inner));
    let model = config.policy.name();
    for (step, visit) in visits.into_iter().enumerate() {
        if visit.label.trim().is_empty() {
            cx.skip("empty_oracle_label");
            continue;
        }
        let mut sample = to_files(cx, &visit.sample, step)?;
        sample.target = Some(visit.label);
        let meta = &mut sample.meta;
        meta.insert("source".into(), config.source().into());
        meta.insert("episode".into(), episode.id.clone().into());
        meta.insert("suite".into(), episode.suite.as_str().into());
        meta.insert("step".into(), step.into());
        meta.insert("policy".into(), model.clone().into());
        if let Some(s) = record.steps.get(step) {
            meta.insert("executed".into(), s.actions.join("; ").into());
        }
        cx.push(sample)?;
    }
    Ok(())
}

/// The agent's in-memory sample at `step` with its JPEGs written to the
/// dataset folder (frame `i` of the episode becomes `images/<unit>/<i>-<h>.jpg`).
fn to_files(cx: &mut UnitContext<'_>, s: &Sample, step: usize) -> Result<Sample> {
    let sel = select_frames(step + 1);
    if sel.history.len() != s.history.len() || sel.recent.len() != s.recent.len() {
        return Err(Error::Option(format!(
            "unit {}: step {step} sample does not follow the selection rule",
            cx.unit()
        )));
    }
    let (hh, rh) = (cx.options().history_height, cx.options().recent_height);
    let mut put = |frame: usize, image: &ImageRef, height: u32| -> Result<ImageRef> {
        match image {
            ImageRef::Jpeg(enc) => cx.image(&format!("{frame:05}"), height, || Ok(enc.clone())),
            other => Ok(other.clone()),
        }
    };
    let history = (s.history.iter().zip(&sel.history))
        .map(|(h, &i)| {
            Ok(HistoryEntry {
                image: put(i, &h.image, hh)?,
                t: h.t,
            })
        })
        .collect::<Result<_>>()?;
    let recent = (s.recent.iter().zip(&sel.recent))
        .map(|(r, &i)| {
            Ok(RecentEntry {
                image: put(i, &r.image, rh)?,
                t: r.t,
                actions: r.actions.clone(),
            })
        })
        .collect::<Result<_>>()?;
    Ok(Sample::new(s.instruction.clone(), history, recent)?)
}

/// Builds (or resumes) a simulator / `DAgger` dataset in `dir`.
pub fn build_sim(
    dir: &std::path::Path,
    config: &SimConfig,
    shard_size: usize,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    let units = sim_units(config)?;
    let spec = BuildSpec {
        source: config.source().into(),
        params: config.params(),
        seed: Some(config.seed),
        shard_size,
        part,
        images: ego_context::ImageOptions::default(),
        inputs: Vec::new(),
    };
    build(
        dir,
        &spec,
        &units,
        &|e, cx| sim_unit(config, e, cx),
        progress,
    )
}

//! `egoactor data sim` and `egoactor data dagger`.

use std::path::PathBuf;

use ego_data::{SimConfig, build_sim};
use ego_eval::parse_suites;

use super::{Bar, report};
use crate::cmd::episode_args::{AgentArgs, PolicyArgs};

/// Runs the oracle on generated episodes and writes a sample per decision step.
#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// `all` or a comma-separated list: hri-single, hri-multi, manip, traverse, vln.
    #[arg(long, default_value = "all")]
    suite: String,
    /// Episodes per suite.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    episodes: u64,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output dataset folder (a rerun with the same arguments resumes).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Episodes per JSONL shard.
    #[arg(long, default_value_t = 16)]
    shard_size: usize,
    #[command(flatten)]
    agent: AgentArgs,
    #[command(flatten)]
    part: super::PartArgs,
}

/// Runs any policy and labels every visited state with the oracle's action.
#[derive(clap::Args, Debug)]
pub struct DaggerArgs {
    #[command(flatten)]
    policy: PolicyArgs,
    #[command(flatten)]
    sim: SimArgs,
}

fn run(args: &SimArgs, policy: ego_sim::PolicySpec, decide_timeout: f64) -> anyhow::Result<()> {
    let config = SimConfig {
        suites: parse_suites(&args.suite)?,
        episodes: usize::try_from(args.episodes)?,
        seed: args.seed,
        policy,
        agent: args.agent.config(decide_timeout)?,
        noise: args.agent.noise()?,
    };
    let bar = Bar::new();
    let manifest = build_sim(&args.out, &config, args.shard_size, args.part.part()?, &bar);
    bar.finish();
    report(&args.out, &manifest?);
    Ok(())
}

impl SimArgs {
    pub fn run(self) -> anyhow::Result<()> {
        run(&self, ego_sim::PolicySpec::Oracle, 30.0)
    }
}

impl DaggerArgs {
    pub fn run(self) -> anyhow::Result<()> {
        let spec = self.policy.spec()?;
        run(&self.sim, spec, self.policy.decide_timeout)
    }
}

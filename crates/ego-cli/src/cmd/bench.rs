//! `egoactor bench`: run a policy on the simulator's suites and write the
//! paper-style report.

use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::Context;
use ego_eval::{
    BenchConfig, Report, parse_suites, run_all, success_plot, write_atomic, write_steps,
};
use indicatif::{ProgressBar, ProgressStyle};

use super::episode_args::{AgentArgs, PolicyArgs};

/// Runs suites × episodes × runs and writes `DIR/report.json`, `DIR/report.md`,
/// `DIR/success_vs_threshold.png` and `DIR/episodes/<id>/{steps.jsonl,map.png}`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// `all` or a comma-separated list: hri-single, hri-multi, manip, traverse, vln.
    #[arg(long, default_value = "all")]
    suite: String,
    #[command(flatten)]
    policy: PolicyArgs,
    /// Runs of every episode set (the paper reports 3 and their mean).
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Episodes per suite.
    #[arg(long, default_value_t = 20)]
    episodes: usize,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Also save every camera frame of every episode as PNG.
    #[arg(long)]
    save_frames: bool,
    #[command(flatten)]
    agent: AgentArgs,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::ensure!(self.runs > 0, "--runs must be at least 1");
        anyhow::ensure!(self.episodes > 0, "--episodes must be at least 1");
        let config = BenchConfig {
            suites: parse_suites(&self.suite)?,
            episodes: self.episodes,
            runs: self.runs,
            seed: self.seed,
            policy: self.policy.spec()?,
            agent: self.agent.config(self.policy.decide_timeout)?,
            noise: self.agent.noise()?,
            save_frames: self.save_frames,
        };
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("creating {}", self.out.display()))?;
        let episodes = ego_eval::generate(&config)?;
        let bar = ProgressBar::new((episodes.len() * config.runs) as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {pos}/{len} episodes  {per_sec}  eta {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let failures = Mutex::new(0usize);
        let out = self.out.clone();
        let results = run_all(&config, &episodes, &|r| {
            write_steps(&out, r)?;
            if !r.outcome.task_success {
                *failures
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner) += 1;
            }
            bar.inc(1);
            bar.set_message(r.id.clone());
            Ok(())
        })?;
        bar.finish_and_clear();
        let noise = self.agent.noise.clone();
        let report = Report::from_results(
            &config.policy.name(),
            config.seed,
            config.episodes,
            config.runs,
            &noise,
            &results,
        );
        write_atomic(&self.out.join("report.json"), report.to_json().as_bytes())?;
        let md = report.to_markdown();
        write_atomic(&self.out.join("report.md"), md.as_bytes())?;
        let plot = self.out.join("success_vs_threshold.png");
        success_plot(&report)
            .save(&plot)
            .with_context(|| format!("writing {}", plot.display()))?;
        let summary: String = md
            .lines()
            .skip_while(|l| !l.starts_with("## Summary"))
            .take_while(|l| !l.starts_with("## ") || l.starts_with("## Summary"))
            .collect::<Vec<_>>()
            .join("\n");
        println!("{}", summary.trim_end());
        println!("\nwrote {}", self.out.join("report.json").display());
        Ok(())
    }
}

//! `egoactor bench`: run a policy on the simulator's suites and write the
//! paper-style report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use ego_eval::{
    BenchConfig, Report, Shard, ShardManifest, merge_shards, parse_suites, run_shard, success_plot,
    write_atomic, write_report_html, write_steps,
};
use indicatif::{ProgressBar, ProgressStyle};

use super::episode_args::{AgentArgs, FramesArgs, PolicyArgs};

/// Runs suites × episodes × runs and writes `DIR/report.json`, `DIR/report.md`,
/// `DIR/report.html`, `DIR/success_vs_threshold.png`, `DIR/shard.json` and
/// `DIR/episodes/<id>/{steps.jsonl,map.png}`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
    #[command(flatten)]
    bench: BenchArgs,
}

/// What to benchmark, and where the results go.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// `all` or a comma-separated list: hri-single, hri-multi, manip, traverse, vln.
    #[arg(long, default_value = "all")]
    suite: String,
    #[command(flatten)]
    policy: PolicyArgs,
    /// Runs of every episode set (the paper reports 3 and their mean).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=100))]
    runs: u64,
    /// Episodes per suite.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    episodes: u64,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder.
    #[arg(long, value_name = "DIR", required = true)]
    out: Option<PathBuf>,
    /// Run only shard I of N (from 0) of the episode runs, into a complete folder of its
    /// own; `bench merge` joins the N folders. `auto`: the shard a Slurm job array
    /// (`SLURM_ARRAY_TASK_ID` of `SLURM_ARRAY_TASK_COUNT`) or a Kubernetes Indexed Job
    /// (`JOB_COMPLETION_INDEX` of `EGO_SHARDS`) names.
    #[arg(long, value_name = "I/N|auto")]
    shard: Option<String>,
    #[command(flatten)]
    frames: FramesArgs,
    #[command(flatten)]
    vlnce: VlnceArgs,
    #[command(flatten)]
    agent: AgentArgs,
}

/// VLN-CE episodes on scanned scenes instead of the generated suites.
#[derive(clap::Args, Debug)]
struct VlnceArgs {
    /// A VLN-CE (R2R) episodes file in habitat-lab's layout (`.json` or `.json.gz`), or
    /// its dataset folder with `--split` (`DIR/SPLIT/SPLIT.json.gz`). Replaces `--suite`,
    /// `--episodes` and `--seed`.
    #[arg(long, value_name = "FILE|DIR", conflicts_with_all = ["suite", "episodes", "seed"])]
    episodes_file: Option<PathBuf>,
    /// The folder the episodes' `scene_id`s are relative to (Habitat's
    /// `data/scene_datasets`).
    #[arg(long, value_name = "DIR", requires = "episodes_file")]
    scenes_dir: Option<PathBuf>,
    /// The split (`val_seen`, `val_unseen`, ...) when `--episodes-file` is a folder.
    #[arg(long, requires = "episodes_file")]
    split: Option<String>,
    /// Only the first N episodes (in scene, then episode-id order).
    #[arg(long, requires = "episodes_file", value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    limit: Option<u64>,
}

/// `bench`'s subcommands.
#[derive(clap::Subcommand, Debug)]
enum Action {
    /// Joins the folders of a sharded benchmark (`bench --shard I/N`) into the folder one
    /// job would have written: episodes, report.json, report.md, the plot, shard.json.
    Merge {
        /// The shard folders, all N of them.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// The merged folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

/// Writes `report.json`, `report.md`, the plot and `report.html` into `out`;
/// returns the Markdown.
fn write_report(out: &Path, report: &Report) -> anyhow::Result<String> {
    write_atomic(&out.join("report.json"), report.to_json().as_bytes())?;
    let md = report.to_markdown();
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    let plot = out.join("success_vs_threshold.png");
    success_plot(report)?
        .save(&plot)
        .with_context(|| format!("writing {}", plot.display()))?;
    write_report_html(out, report)?;
    Ok(md)
}

fn print_summary(md: &str, out: &Path) {
    let summary: String = md
        .lines()
        .skip_while(|l| !l.starts_with("## Summary"))
        .take_while(|l| !l.starts_with("## ") || l.starts_with("## Summary"))
        .collect::<Vec<_>>()
        .join("\n");
    println!("{}", summary.trim_end());
    println!("\nwrote {}", out.join("report.json").display());
}

fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    if out.join("shard.json").exists() || out.join("episodes").exists() {
        anyhow::bail!(
            "{} already holds a benchmark: merge into a new folder",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let (report, manifest) = merge_shards(dirs, out)?;
    write_atomic(&out.join("shard.json"), manifest.to_json().as_bytes())?;
    let md = write_report(out, &report)?;
    print_summary(&md, out);
    Ok(())
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        match self.action {
            Some(Action::Merge { dirs, out }) => merge(&dirs, &out),
            None => self.bench.run(),
        }
    }
}

impl BenchArgs {
    fn run(self) -> anyhow::Result<()> {
        // clap requires both unless a subcommand is given.
        let out_dir = self.out.clone().context("bench needs --out DIR")?;
        anyhow::ensure!(self.policy.name().is_some(), "bench needs --policy");
        let shard = match &self.shard {
            Some(s) => s.parse::<Shard>()?,
            None => Shard::WHOLE,
        };
        let vlnce = match &self.vlnce.episodes_file {
            Some(f) => Some(super::bench_vlnce::read(
                f,
                self.vlnce.split.as_deref(),
                self.vlnce.limit,
            )?),
            None => None,
        };
        let config = BenchConfig {
            suites: if vlnce.is_some() {
                vec![ego_sim::Suite::Vln]
            } else {
                parse_suites(&self.suite)?
            },
            episodes: match &vlnce {
                Some(list) => list.len(),
                None => usize::try_from(self.episodes)?,
            },
            runs: usize::try_from(self.runs)?,
            seed: self.seed,
            policy: self.policy.spec()?,
            agent: self.agent.config(self.policy.decide_timeout)?,
            noise: self.agent.noise()?,
            save_frames: self.frames.save_frames,
        };
        // A finished run is not written over (a run cut short, with no shard.json yet,
        // is: a cluster job's retry runs the same episodes again). The page and a merge
        // show only the runs shard.json names, whatever else is in episodes/.
        if out_dir.join("shard.json").exists() {
            anyhow::bail!(
                "{} already holds a finished benchmark run: give a new --out, or remove it first",
                out_dir.display()
            );
        }
        std::fs::create_dir_all(&out_dir)
            .with_context(|| format!("creating {}", out_dir.display()))?;
        let episodes = match &vlnce {
            Some(list) => {
                let dir = self
                    .vlnce
                    .scenes_dir
                    .as_deref()
                    .context("--episodes-file needs --scenes-dir")?;
                super::bench_vlnce::episodes(list, dir, shard, config.runs)?
            }
            None => ego_eval::generate(&config)?,
        };
        let jobs = episodes.len() * config.runs;
        let mine = (0..jobs).filter(|&j| shard.takes(j)).count();
        let bar = ProgressBar::new(mine as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {pos}/{len} episodes  {per_sec}  eta {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let failures = Mutex::new(0usize);
        let out = out_dir.clone();
        let video = self.frames.video();
        let results = run_shard(&config, &episodes, shard, &|r| {
            write_steps(&out, r, video.as_ref())?;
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
        let key = self.key(&config);
        let indexed: Vec<(usize, &ego_eval::EpisodeResult)> =
            results.iter().map(|(j, r)| (*j, r)).collect();
        let manifest = ShardManifest::new(shard, key, jobs, &indexed);
        write_atomic(&out_dir.join("shard.json"), manifest.to_json().as_bytes())?;
        let report = Report::from_outcomes(
            &config.policy.name(),
            config.seed,
            config.episodes,
            config.runs,
            &noise,
            results
                .iter()
                .map(|(_, r)| (r.suite.to_string(), r.run, &r.outcome)),
        );
        let md = write_report(&out_dir, &report)?;
        if shard != Shard::WHOLE {
            println!(
                "shard {} of {}: {mine} of {jobs} episode runs (the report covers these only; \
                 `egoactor bench merge` joins the shards)",
                shard.index, shard.count
            );
        }
        print_summary(&md, &out_dir);
        Ok(())
    }

    /// Everything that makes two shards parts of one benchmark.
    fn key(&self, config: &BenchConfig) -> BTreeMap<String, String> {
        let suites: Vec<String> = config.suites.iter().map(ToString::to_string).collect();
        [
            ("policy", config.policy.name()),
            ("seed", config.seed.to_string()),
            ("episodes", config.episodes.to_string()),
            ("runs", config.runs.to_string()),
            ("noise", self.agent.noise.clone()),
            ("suites", suites.join(",")),
            ("agent", format!("{:?}", config.agent)),
            ("save_frames", config.save_frames.to_string()),
            ("video", format!("{:?}", self.frames.video())),
            ("episodes_file", format!("{:?}", self.vlnce.episodes_file)),
            ("scenes_dir", format!("{:?}", self.vlnce.scenes_dir)),
            ("split", format!("{:?}", self.vlnce.split)),
            ("limit", format!("{:?}", self.vlnce.limit)),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

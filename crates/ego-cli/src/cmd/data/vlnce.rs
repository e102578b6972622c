//! `egoactor data vlnce`: VLN-CE R2R episodes to samples.

use std::path::PathBuf;

use ego_data::{VlnceConfig, build_vlnce};

use super::{Bar, report};

/// Merges pairs of ground-truth actions (seeded perturbations), appends the
/// stop, and cuts sliding windows of three recent pairs.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Episodes JSON (`.json` or `.json.gz`), `{"episodes": [...]}`.
    #[arg(long, value_name = "FILE")]
    episodes: PathBuf,
    /// Ground truth JSON (`.json` or `.json.gz`), `{id: {"locations", "actions"}}`.
    #[arg(long, value_name = "FILE")]
    gt: PathBuf,
    /// Rendered frames, `DIR/{episode_id}/` one image per step.
    #[arg(long, value_name = "DIR")]
    frames: PathBuf,
    /// Output dataset folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Seed of the perturbations.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes per JSONL shard.
    #[arg(long, default_value_t = 64)]
    shard_size: usize,
    #[command(flatten)]
    part: super::PartArgs,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let mut config = VlnceConfig::new(self.episodes, self.gt, self.frames);
        config.seed = self.seed;
        let bar = Bar::new();
        let manifest = build_vlnce(&self.out, &config, self.shard_size, self.part.part()?, &bar);
        bar.finish();
        report(&self.out, &manifest?);
        Ok(())
    }
}

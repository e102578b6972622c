//! `egoactor data egotaskqa`: EgoTaskQA action intervals to samples.

use std::path::PathBuf;

use ego_data::{EgoTaskQaConfig, build_egotaskqa};

use super::{Bar, report};

/// Three adjacent actions per instruction, recent frames at stride 5, ten
/// history frames from the instruction start, manipulation and stop targets
/// (and movement targets when `--poses` gives trajectories).
#[derive(clap::Args, Debug)]
pub struct Args {
    /// `per_act_intervals.json`: `{video: {"P1": [[name, start, end, task], ...]}}`.
    #[arg(long, value_name = "FILE")]
    intervals: PathBuf,
    /// The dataset root: frames at `ROOT/videos/{video}/fpv1/img_{frame+1:05}.jpg`.
    #[arg(long, value_name = "ROOT")]
    frames: PathBuf,
    /// Output dataset folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Trajectories `DIR/{video}/fpv1.tum` (time = frame / 24); without them
    /// movement samples are skipped and counted.
    #[arg(long, value_name = "DIR")]
    poses: Option<PathBuf>,
    /// Seed of the connective choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Video-persons per JSONL shard.
    #[arg(long, default_value_t = 16)]
    shard_size: usize,
    #[command(flatten)]
    part: super::PartArgs,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let mut config = EgoTaskQaConfig::new(self.intervals, self.frames, self.poses);
        config.seed = self.seed;
        let bar = Bar::new();
        let manifest =
            build_egotaskqa(&self.out, &config, self.shard_size, self.part.part()?, &bar);
        bar.finish();
        report(&self.out, &manifest?);
        Ok(())
    }
}

//! `egoactor data movement`: pairs of views and the movement between them.

use std::path::PathBuf;

use ego_data::{
    KITTI_FPS_RANGE, MovementConfig, MovementPosesConfig, TrajectorySource, build_movement,
    build_movement_poses,
};
use ego_eval::parse_suites;

use super::{Bar, report};
use crate::cmd::bounds::in_range;

/// Where the pairs come from.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum From {
    /// Scenes of the simulator's generated episodes, rendered at sampled poses.
    Sim,
    /// A recorded camera trajectory (TUM or KITTI) with its frames.
    Poses,
}

/// Two egocentric views and the structured actions that take the first to the second
/// (prompt form and pair sampling: `crates/ego-data/src/movement.rs` for `sim`,
/// `movement_poses.rs` for `poses`).
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The source of views with poses.
    #[arg(long, value_enum, default_value = "sim")]
    from: From,
    /// `all` (the default) or a comma-separated list of suites whose scenes are used
    /// (`--from sim`).
    #[arg(long)]
    suite: Option<String>,
    /// Scenes per suite (`--from sim`; default 20).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    episodes: Option<u64>,
    /// Pairs per scene (`sim`) or per trajectory (`poses`).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pairs: u64,
    /// Generator seed (scenes and pairs).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    poses: PosesArgs,
    /// Output dataset folder (a rerun with the same arguments resumes).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Scenes per JSONL shard (`--from sim`; default 16).
    #[arg(long)]
    shard_size: Option<usize>,
    #[command(flatten)]
    part: super::PartArgs,
}

/// The recording of `--from poses`.
#[derive(clap::Args, Debug)]
struct PosesArgs {
    /// The trajectory, as `data poses` reads it: TUM `timestamp tx ty tz qx qy qz qw`
    /// (camera-to-world, x right, y down, z forward) or KITTI (12 numbers a line).
    #[arg(long, value_name = "FILE", required_if_eq("from", "poses"))]
    trajectory: Option<PathBuf>,
    /// One image per trajectory line, in name order (by the numbers in the names:
    /// `2.jpg` before `10.jpg`).
    #[arg(long, value_name = "DIR", conflicts_with = "frames_list")]
    frames: Option<PathBuf>,
    /// Frames at their own rate instead: `timestamp filename` lines (TUM's `rgb.txt`).
    #[arg(long, value_name = "FILE")]
    frames_list: Option<PathBuf>,
    /// Longest distance in time between a listed frame and its pose, seconds (default
    /// that of `data poses`).
    #[arg(long, value_parser = in_range(0.0001, 10.0))]
    max_time_diff: Option<f64>,
    /// gravity (the default: gravity-aligned, "down" the mean camera y axis) or camera
    /// (motion in the first camera's own axes).
    #[arg(long)]
    motion_frame: Option<String>,
    /// Frame rate of a KITTI trajectory (it has no time stamps; default 10).
    #[arg(long, value_parser = in_range(*KITTI_FPS_RANGE.start(), *KITTI_FPS_RANGE.end()))]
    kitti_fps: Option<f64>,
    /// Longest step between two poses that is not a tracking gap, seconds (default
    /// 0.3); no pair spans a longer one.
    #[arg(long, value_parser = in_range(0.001, 3600.0))]
    max_gap: Option<f64>,
}

impl PosesArgs {
    /// The flags given, by name, for the refusal of `--from sim`.
    fn given(&self) -> Vec<&'static str> {
        [
            ("--trajectory", self.trajectory.is_some()),
            ("--frames", self.frames.is_some()),
            ("--frames-list", self.frames_list.is_some()),
            ("--max-time-diff", self.max_time_diff.is_some()),
            ("--motion-frame", self.motion_frame.is_some()),
            ("--kitti-fps", self.kitti_fps.is_some()),
            ("--max-gap", self.max_gap.is_some()),
        ]
        .into_iter()
        .filter_map(|(name, given)| given.then_some(name))
        .collect()
    }
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let pairs = usize::try_from(self.pairs)?;
        let bar = Bar::new();
        let manifest = match self.from {
            From::Sim => {
                let given = self.poses.given();
                anyhow::ensure!(given.is_empty(), "{} is for --from poses", given.join(", "));
                let config = MovementConfig {
                    suites: parse_suites(self.suite.as_deref().unwrap_or("all"))?,
                    episodes: usize::try_from(self.episodes.unwrap_or(20))?,
                    seed: self.seed,
                    pairs,
                };
                let shard_size = self.shard_size.unwrap_or(16);
                build_movement(&self.out, &config, shard_size, self.part.part()?, &bar)
            }
            From::Poses => {
                let sim_only = [
                    ("--suite", self.suite.is_some()),
                    ("--episodes", self.episodes.is_some()),
                    ("--shard-size", self.shard_size.is_some()),
                ];
                let given: Vec<&str> = (sim_only.iter())
                    .filter_map(|(name, given)| given.then_some(*name))
                    .collect();
                anyhow::ensure!(given.is_empty(), "{} is for --from sim", given.join(", "));
                let p = self.poses;
                let trajectory = p.trajectory.unwrap_or_default();
                anyhow::ensure!(
                    p.frames.is_some() || p.frames_list.is_some(),
                    "--from poses needs --frames DIR or --frames-list FILE"
                );
                let mut source = TrajectorySource::new(trajectory, p.frames.unwrap_or_default());
                source.frames_list = p.frames_list;
                source.max_time_diff = p.max_time_diff.unwrap_or(source.max_time_diff);
                source.kitti_fps = p.kitti_fps.unwrap_or(source.kitti_fps);
                let mut config = MovementPosesConfig::new(source, pairs, self.seed);
                if let Some(frame) = p.motion_frame {
                    config.frame = frame.parse()?;
                }
                config.max_gap = p.max_gap.unwrap_or(config.max_gap);
                build_movement_poses(&self.out, &config, self.part.part()?, &bar)
            }
        };
        bar.finish();
        report(&self.out, &manifest?);
        Ok(())
    }
}

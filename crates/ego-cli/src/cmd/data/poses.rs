//! `egoactor data poses`: a camera trajectory to movement-action samples.

use std::path::PathBuf;

use ego_data::{INTERVAL_RANGE, KITTI_FPS_RANGE, PosesConfig, build_poses};

use super::{Bar, report};
use crate::cmd::bounds::in_range;

/// Reads a TUM (or KITTI) trajectory off into actions every `--interval`
/// seconds (5 degrees / 0.1 m thresholds, opposite motions cancel) and ends
/// with the annotated natural-language action.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The trajectory: TUM `timestamp tx ty tz qx qy qz qw` (camera-to-world,
    /// x right, y down, z forward; time in seconds, or integer nanoseconds,
    /// recognised from 1e12 up or a median step of 1e6 up) or KITTI (12
    /// numbers a line).
    #[arg(long, value_name = "FILE")]
    trajectory: PathBuf,
    /// One image per trajectory line, in name order (by the numbers in the names:
    /// `2.jpg` before `10.jpg`).
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "frames_list",
        conflicts_with = "frames_list"
    )]
    frames: Option<PathBuf>,
    /// Frames at their own rate instead: `timestamp filename` lines (TUM's `rgb.txt`),
    /// names relative to the list's folder; each frame takes the pose at its time.
    #[arg(long, value_name = "FILE")]
    frames_list: Option<PathBuf>,
    /// Longest distance in time between a listed frame and its pose, seconds.
    #[arg(long, default_value_t = ego_data::DEFAULT_MAX_TIME_DIFF, value_parser = in_range(0.0001, 10.0))]
    max_time_diff: f64,
    /// `{"instruction": str, "final_action": str}`.
    #[arg(long, value_name = "FILE")]
    annotations: PathBuf,
    /// Output dataset folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Seconds between decisions.
    #[arg(long, default_value_t = 1.5, value_parser = in_range(*INTERVAL_RANGE.start(), *INTERVAL_RANGE.end()))]
    interval: f64,
    /// camera (motion in the camera's own axes) or gravity (gravity-aligned:
    /// "down" is the mean camera y axis; use when the head pitches).
    #[arg(long, default_value = "camera")]
    motion_frame: String,
    /// Frame rate of a KITTI trajectory (it has no time stamps).
    #[arg(long, default_value_t = 10.0, value_parser = in_range(*KITTI_FPS_RANGE.start(), *KITTI_FPS_RANGE.end()))]
    kitti_fps: f64,
    /// Longest step between two poses that is not a tracking gap, seconds (default: a
    /// fifth of --interval). The trajectory is split at longer steps; no interval
    /// across one is labelled, and the gaps are counted in the summary.
    #[arg(long, value_parser = in_range(0.001, 3600.0))]
    max_gap: Option<f64>,
    #[command(flatten)]
    part: super::PartArgs,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let mut config = PosesConfig::new(
            self.trajectory,
            self.frames.unwrap_or_default(),
            self.annotations,
        );
        config.source.frames_list = self.frames_list;
        config.source.max_time_diff = self.max_time_diff;
        config.interval = self.interval;
        config.frame = self.motion_frame.parse()?;
        config.source.kitti_fps = self.kitti_fps;
        config.max_gap = self.max_gap;
        let bar = Bar::new();
        let manifest = build_poses(&self.out, &config, self.part.part()?, &bar);
        bar.finish();
        report(&self.out, &manifest?);
        Ok(())
    }
}

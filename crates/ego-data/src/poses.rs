//! Camera-pose trajectories to movement actions, as `NaVILA` reads them: the
//! motion is summed over consecutive pose pairs (opposite motions cancel) and
//! read off every `interval` seconds (1.5 s), with the paper's thresholds.
//!
//! Decision frames: the first pose is one. Key times are `t0 + k·interval`
//! (the first pose at or after each), plus the last pose. At a key, the
//! motion summed since the last decision frame becomes that frame's action
//! when any axis passes its threshold ([`MotionDelta::to_motions`]) and the
//! key becomes the next decision frame; otherwise the key is skipped (counted
//! as `still_interval`) and the sum runs on. The last decision frame's target
//! is the annotation's natural-language `final_action`. Each decision frame
//! gives one sample, its context chosen over the decision frames by the
//! EgoActing selection rule, as the episode memory would at inference.

use std::path::{Path, PathBuf};

use ego_action::{MotionDelta, Thresholds};
use ego_context::{HistoryEntry, ImageOptions, RecentEntry, Sample, select_frames};
use serde::Deserialize;

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::manifest::Manifest;
use crate::pose::{CameraPose, MotionFrame, add_delta, mean_down, motion_between};
use crate::trajectory::{PosedFrames, TrajectorySource, read_posed_frames};

/// A video's annotation file: `{"instruction": str, "final_action": str}`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Annotations {
    /// The instruction.
    pub instruction: String,
    /// The natural language action that ends the trajectory.
    pub final_action: String,
}

/// The `poses` source's inputs and settings.
#[derive(Debug, Clone)]
pub struct PosesConfig {
    /// The trajectory and its frames.
    pub source: TrajectorySource,
    /// The annotation file.
    pub annotations: PathBuf,
    /// Seconds between decisions (1.5).
    pub interval: f64,
    /// Camera-local or gravity-aligned motion.
    pub frame: MotionFrame,
    /// Thresholds (the paper's 5 degrees, 0.1 m).
    pub thresholds: Thresholds,
    /// Longest step between two poses that is not a tracking gap, seconds; `None`:
    /// the interval over [`DEFAULT_GAP_DIVISOR`]. The trajectory is split at longer ones
    /// and no interval across one is labelled.
    pub max_gap: Option<f64>,
}

/// `--max-gap`'s default is `--interval` divided by this: a fifth (0.3 s at 1.5 s), so
/// a gap can never hide inside one decision's interval.
pub const DEFAULT_GAP_DIVISOR: f64 = 5.0;

impl PosesConfig {
    /// The paper's settings for these inputs.
    pub fn new(trajectory: PathBuf, frames: PathBuf, annotations: PathBuf) -> PosesConfig {
        PosesConfig {
            source: TrajectorySource::new(trajectory, frames),
            annotations,
            interval: 1.5,
            frame: MotionFrame::Camera,
            thresholds: Thresholds::default(),
            max_gap: None,
        }
    }
}

/// The decision frames (pose indices) and the action text after each but the last.
pub fn decisions(
    poses: &[CameraPose],
    interval: f64,
    frame: MotionFrame,
    thresholds: &Thresholds,
) -> (Vec<usize>, Vec<String>, usize) {
    decisions_with_down(poses, interval, frame, thresholds, mean_down(poses))
}

/// [`decisions`] with the world's "down" given (a run between tracking gaps uses the
/// whole video's).
fn decisions_with_down(
    poses: &[CameraPose],
    interval: f64,
    frame: MotionFrame,
    thresholds: &Thresholds,
    down: crate::pose::Vec3,
) -> (Vec<usize>, Vec<String>, usize) {
    let t0 = poses.first().map_or(0.0, |p| p.t);
    let mut frames = vec![0];
    let mut actions = Vec::new();
    let mut still = 0;
    let mut acc = MotionDelta::default();
    // The next key time is t0 + next_key·interval. Counted in integers: a float
    // counter stops advancing at 2^53 and looped for ever on `-1e300, 1, 2…`.
    let mut next_key: u64 = 1;
    for i in 1..poses.len() {
        add_delta(
            &mut acc,
            &motion_between(&poses[i - 1], &poses[i], frame, down),
        );
        let rel = poses[i].t - t0;
        let mut key = i + 1 == poses.len();
        // Key times passed by now: floor(rel / interval), saturating.
        let passed = ((rel + 1e-9) / interval).floor();
        if passed >= next_key as f64 {
            key = true;
            next_key = if passed >= u64::MAX as f64 {
                u64::MAX
            } else {
                passed as u64 + 1
            };
        }
        if !key {
            continue;
        }
        let motions = acc.to_motions(thresholds);
        if motions.is_empty() {
            still += 1;
            continue;
        }
        let acts: Vec<ego_action::Action> = motions.into_iter().map(Into::into).collect();
        actions.push(ego_action::print(&acts));
        frames.push(i);
        acc = MotionDelta::default();
    }
    (frames, actions, still)
}

/// Builds the samples of one video into `cx`.
pub fn poses_unit(config: &PosesConfig, cx: &mut UnitContext<'_>) -> Result<()> {
    let ann: Annotations = crate::files::read_json(&config.annotations)?;
    let final_action = ego_action::parse(&ann.final_action)
        .map(|a| ego_action::print(&a))
        .map_err(|e| Error::input(&config.annotations, format!("final_action: {e}")))?;
    if final_action.is_empty() {
        return Err(Error::input(&config.annotations, "final_action is empty"));
    }
    let max_gap = config
        .max_gap
        .unwrap_or(config.interval / DEFAULT_GAP_DIVISOR);
    let PosedFrames {
        poses,
        images,
        runs,
        down,
    } = read_posed_frames(&config.source, max_gap, cx)?;
    let t0 = poses[0].t;
    let last_run = runs.len() - 1;
    for (r, run) in runs.iter().enumerate() {
        let seg = Segment {
            poses: &poses[run.clone()],
            images: &images[run.clone()],
            index: r,
            ends_episode: r == last_run,
            t0,
            down,
        };
        segment_samples(config, &ann, &final_action, &seg, cx)?;
    }
    Ok(())
}

/// One run of poses between tracking gaps, and its images.
struct Segment<'a> {
    poses: &'a [CameraPose],
    images: &'a [PathBuf],
    /// Its place among the video's runs.
    index: usize,
    /// Whether it is the last run (its last frame's target is the final action).
    ends_episode: bool,
    /// The video's first pose time.
    t0: f64,
    /// The whole video's "down".
    down: crate::pose::Vec3,
}

/// The samples of one run. A run before a gap ends without a label: its last frame's
/// interval would span the gap, so that frame's sample is left out.
fn segment_samples(
    config: &PosesConfig,
    ann: &Annotations,
    final_action: &str,
    seg: &Segment<'_>,
    cx: &mut UnitContext<'_>,
) -> Result<()> {
    let (poses, images, t0) = (seg.poses, seg.images, seg.t0);
    if poses.len() < 2 && !seg.ends_episode {
        cx.skip("interval_across_gap");
        return Ok(());
    }
    let (frames, actions, still) = decisions_with_down(
        poses,
        config.interval,
        config.frame,
        &config.thresholds,
        seg.down,
    );
    for _ in 0..still {
        cx.skip("still_interval");
    }
    let (hh, rh) = (cx.options().history_height, cx.options().recent_height);
    for k in 0..frames.len() {
        if k == frames.len() - 1 && !seg.ends_episode {
            cx.skip("interval_across_gap");
            break;
        }
        let sel = select_frames(k + 1);
        let key = |j: usize| {
            images[frames[j]]
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let history = (sel.history.iter())
            .map(|&j| {
                Ok(HistoryEntry {
                    image: cx.file_image(&key(j), &images[frames[j]], hh)?,
                    t: poses[frames[j]].t - t0,
                })
            })
            .collect::<Result<_>>()?;
        let recent = (sel.recent.iter())
            .map(|&j| {
                Ok(RecentEntry {
                    image: cx.file_image(&key(j), &images[frames[j]], rh)?,
                    t: poses[frames[j]].t - t0,
                    actions: (j < k).then(|| actions[j].clone()),
                })
            })
            .collect::<Result<_>>()?;
        let mut s = Sample::new(ann.instruction.clone(), history, recent)?;
        s.target = Some(
            actions
                .get(k)
                .cloned()
                .unwrap_or_else(|| final_action.to_string()),
        );
        s.meta.insert("source".into(), "poses".into());
        s.meta.insert("video".into(), cx.unit().into());
        s.meta.insert("step".into(), k.into());
        if seg.index > 0 || !seg.ends_episode {
            s.meta.insert("segment".into(), seg.index.into());
        }
        s.meta.insert(
            "frame".into(),
            images[frames[k]]
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
                .into(),
        );
        cx.push(s)?;
    }
    Ok(())
}

/// The seconds between decisions `--interval` may ask for.
pub const INTERVAL_RANGE: std::ops::RangeInclusive<f64> = 0.01..=3600.0;
/// The frame rates `--kitti-fps` may give a KITTI trajectory.
pub const KITTI_FPS_RANGE: std::ops::RangeInclusive<f64> = 0.1..=1000.0;

/// Builds (or resumes) a dataset from one video's poses in `dir`.
pub fn build_poses(
    dir: &Path,
    config: &PosesConfig,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    if !(config.interval.is_finite() && INTERVAL_RANGE.contains(&config.interval)) {
        return Err(Error::Option(format!(
            "--interval must be in [{}, {}] seconds, got {:?}",
            INTERVAL_RANGE.start(),
            INTERVAL_RANGE.end(),
            config.interval
        )));
    }
    config.source.validate()?;
    let unit = config.source.unit_name();
    let src = &config.source;
    let spec = BuildSpec {
        source: "poses".into(),
        params: src.manifest_params(serde_json::json!({
            "annotations": config.annotations.display().to_string(),
            "interval": config.interval,
            "frame": format!("{:?}", config.frame).to_lowercase(),
            "thresholds": config.thresholds,
            "max_gap": config.max_gap.unwrap_or(config.interval / DEFAULT_GAP_DIVISOR),
        })),
        seed: None,
        shard_size: 1,
        part,
        images: ImageOptions::default(),
        inputs: {
            let mut files = src.input_files();
            files.push(config.annotations.clone());
            files
        },
    };
    build(
        dir,
        &spec,
        &[(unit, ())],
        &|(), cx| poses_unit(config, cx),
        progress,
    )
}

//! A recorded camera trajectory with its frames, as the `poses` and
//! `movement --from poses` sources read it: the pose file (TUM or KITTI), one
//! image per pose line or a timed frame list matched to the poses, the runs
//! between tracking gaps, and the world's "down".

use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::dataset::UnitContext;
use crate::error::{Error, Result};
use crate::files::list_images;
use crate::frame_list::{match_frames, read_frame_list};
use crate::pose::{CameraPose, PoseFormat, Vec3, data_lines, mean_down, parse_trajectory};

/// Where a trajectory and its frames are.
#[derive(Debug, Clone)]
pub struct TrajectorySource {
    /// The trajectory (TUM, or KITTI).
    pub trajectory: PathBuf,
    /// One image per trajectory line, in name order, by the numbers in the names
    /// (unused with `frames_list`).
    pub frames: PathBuf,
    /// Frames with their own time stamps (`timestamp filename` lines), matched to the
    /// poses by time; `None`: `frames` holds one image per pose line.
    pub frames_list: Option<PathBuf>,
    /// Longest distance in time between a listed frame and its pose, seconds.
    pub max_time_diff: f64,
    /// The pose format; `None` detects it (`.tum` or 8 numbers a line: TUM;
    /// 12 numbers: KITTI at `kitti_fps`).
    pub format: Option<PoseFormat>,
    /// Frame rate of KITTI files (which have no time stamps).
    pub kitti_fps: f64,
}

impl TrajectorySource {
    /// A trajectory with one image per pose line in `frames`.
    pub fn new(trajectory: PathBuf, frames: PathBuf) -> TrajectorySource {
        TrajectorySource {
            trajectory,
            frames,
            frames_list: None,
            max_time_diff: crate::frame_list::DEFAULT_MAX_TIME_DIFF,
            format: None,
            kitti_fps: 10.0,
        }
    }

    /// Checks the settings that are numbers.
    pub(crate) fn validate(&self) -> Result<()> {
        let fps = self.kitti_fps;
        if !(fps.is_finite() && crate::poses::KITTI_FPS_RANGE.contains(&fps)) {
            return Err(Error::Option(format!(
                "--kitti-fps must be in [{}, {}] frames per second, got {fps:?}",
                crate::poses::KITTI_FPS_RANGE.start(),
                crate::poses::KITTI_FPS_RANGE.end(),
            )));
        }
        Ok(())
    }

    /// The files whose contents make the samples: the trajectory and the frame list.
    pub(crate) fn input_files(&self) -> Vec<std::path::PathBuf> {
        std::iter::once(self.trajectory.clone())
            .chain(self.frames_list.clone())
            .collect()
    }

    /// A builder's own manifest parameters (an object) with this source's settings
    /// added; both sources write the same keys, so a build can be repeated from its
    /// manifest. Something other than an object is returned as it is.
    pub(crate) fn manifest_params(&self, own: serde_json::Value) -> serde_json::Value {
        use serde_json::{Value, json};
        let Value::Object(mut params) = own else {
            return own;
        };
        let source = [
            ("trajectory", json!(self.trajectory.display().to_string())),
            ("frames", json!(self.frames.display().to_string())),
            (
                "frames_list",
                json!(self.frames_list.as_ref().map(|p| p.display().to_string())),
            ),
            (
                "max_time_diff",
                json!(self.frames_list.as_ref().map(|_| self.max_time_diff)),
            ),
            ("format", json!(self.format.map(|f| format!("{f:?}")))),
            ("kitti_fps", json!(self.kitti_fps)),
            // `frames` is listed in this order (a frame list keeps its own)
            ("frame_order", json!(crate::files::FRAME_ORDER)),
        ];
        for (key, value) in source {
            params.insert(key.to_owned(), value);
        }
        Value::Object(params)
    }

    /// The unit name of its samples: the trajectory file's stem, cleaned as every
    /// builder's unit ids are ([`crate::files::unit_id`]): a stem `..` (of `...txt`) wrote
    /// its images beside the dataset's folder, and one with spaces gave a name
    /// that `data merge` then refused.
    pub(crate) fn unit_name(&self) -> String {
        let stem = (self.trajectory.file_stem())
            .map(|s| crate::files::unit_id(&s.to_string_lossy()))
            .filter(|s| !s.is_empty());
        stem.unwrap_or_else(|| "video".into())
    }
}

/// The frames that have a pose, in time order, split at tracking gaps.
pub(crate) struct PosedFrames {
    /// One pose per frame.
    pub poses: Vec<CameraPose>,
    /// The frames' image files.
    pub images: Vec<PathBuf>,
    /// The runs between tracking gaps, as index ranges.
    pub runs: Vec<Range<usize>>,
    /// The whole trajectory's "down" (from every pose, whichever frames matched).
    pub down: Vec3,
}

/// Reads `src`; a frame without a pose and each tracking gap (a step longer than
/// `max_gap`) are counted as skipped in `cx`.
pub(crate) fn read_posed_frames(
    src: &TrajectorySource,
    max_gap: f64,
    cx: &mut UnitContext<'_>,
) -> Result<PosedFrames> {
    let text = crate::files::read_text(&src.trajectory)?;
    let format = src
        .format
        .unwrap_or_else(|| detect_format(&src.trajectory, &text, src.kitti_fps));
    let poses = parse_trajectory(&text, &src.trajectory, format)?;
    // Gravity is the trajectory's, from every pose: the same whichever frames are
    // matched to it (a frame list's subset moved "down" by up to a degree on fr2_desk).
    let down = mean_down(&poses);
    let (poses, images) = if let Some(list_path) = &src.frames_list {
        let list = read_frame_list(list_path)?;
        let m = match_frames(&list, list_path, &poses, src.max_time_diff, max_gap)?;
        for _ in 0..m.without_pose {
            cx.skip("frame_without_pose");
        }
        (m.poses, m.images)
    } else {
        let images = one_image_per_pose(src, &text, poses.len())?;
        (poses, images)
    };
    let (runs, gaps) = split_at_gaps(&poses, max_gap);
    for (before, after) in &gaps {
        tracing::info!(
            "{}: tracking gap of {:.2} s ({before} -> {after}); no interval across it is labelled",
            src.trajectory.display(),
            after - before
        );
        cx.skip("tracking_gap");
    }
    Ok(PosedFrames {
        poses,
        images,
        runs,
        down,
    })
}

/// The runs of poses between tracking gaps (steps longer than `max_gap`), as index
/// ranges; and the gaps as (time before, time after).
pub fn split_at_gaps(poses: &[CameraPose], max_gap: f64) -> (Vec<Range<usize>>, Vec<(f64, f64)>) {
    let mut runs = Vec::new();
    let mut gaps = Vec::new();
    let mut start = 0;
    for i in 1..poses.len() {
        if poses[i].t - poses[i - 1].t > max_gap {
            runs.push(start..i);
            gaps.push((poses[i - 1].t, poses[i].t));
            start = i;
        }
    }
    if start < poses.len() {
        runs.push(start..poses.len());
    }
    (runs, gaps)
}

fn detect_format(path: &Path, text: &str, fps: f64) -> PoseFormat {
    if path.extension().is_some_and(|e| e == "tum") {
        return PoseFormat::Tum;
    }
    let first = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'));
    match first.map(|l| l.split_whitespace().count()) {
        Some(12) => PoseFormat::Kitti { fps },
        _ => PoseFormat::Tum,
    }
}

/// `frames` holding exactly one image per pose line, in name order (`list_images`).
fn one_image_per_pose(src: &TrajectorySource, text: &str, poses: usize) -> Result<Vec<PathBuf>> {
    let images = list_images(&src.frames)?;
    if images.len() < poses {
        let line = data_lines(text).get(images.len()).copied().unwrap_or(0);
        return Err(Error::line(
            &src.trajectory,
            line,
            format!(
                "no frame for this pose: {} holds {} images for {} poses",
                src.frames.display(),
                images.len(),
                poses
            ),
        ));
    }
    if images.len() > poses {
        return Err(Error::input(
            &src.frames,
            format!(
                "{} images for {} poses in {} (one image per pose line)",
                images.len(),
                poses,
                src.trajectory.display()
            ),
        ));
    }
    Ok(images)
}

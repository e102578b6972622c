//! EgoTaskQA action intervals to EgoActing samples, as the paper's appendix
//! "EgoTaskQA Data Processing" describes.
//!
//! Input: `per_act_intervals.json`, `{video: {"P1": [[name, start, end, task], ...],
//! "P2": [...]}}`, frames 0-based, interval `[start, end)`, 24 fps; frame `f`
//! of person `Pn` is `{ROOT}/videos/{video}/fpvn/img_{f+1:05}.jpg`. Optional
//! poses (EgoTaskQA ships none): `{POSES}/{video}/fpvn.tum`, a TUM
//! camera-to-world trajectory whose time stamps are `frame / fps`.
//!
//! Per video and person (one unit), actions sorted by start:
//!
//! - **Instructions**: consecutive runs of three actions (the last run may be
//!   shorter), names cleaned of EgoTaskQA's template marks
//!   ([`clean_action_name`]) and joined with a connective picked by a seeded
//!   generator: `A, and then b`, `A, and next b`, `A, continue to b`.
//! - **Start frame** `S = max(first.start − 60, end of the preceding action, 0)`.
//! - **Targets**: the start frame of each action (target: its name); the frame
//!   after each action ends (target: `Stop and no action`; for an action
//!   before the run's last the instruction is cut after it, so stopping is
//!   right: the paper's second sample variant); and every `stride`-th frame
//!   from `S` that lies in a movement segment (not inside an action, before
//!   the last one ends, no action starting within the next stride), whose
//!   target is the motion summed over the next `stride` frames of the poses
//!   with the paper's thresholds. Without poses these are skipped and counted
//!   (`movement_without_poses`); negligible motions are skipped as
//!   `negligible_motion`.
//! - **Recent pairs**: the target frame `T` and, walking back, `T − stride`,
//!   `T − 2·stride` (not before `S`). The action after a recent frame `f` is
//!   the name of an action starting in `[f, f + stride)`, else `Stop and no
//!   action` after the last action ended, else the pose motion over
//!   `[f, f + stride)` (`null` without poses).
//! - **History**: ten frames sampled uniformly (the selection rule's formula)
//!   from all frames in `[S, first recent frame)`.
//! - Times are seconds from `S`.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use ego_action::{MotionDelta, STOP_TEXT, Thresholds};
use ego_context::{HistoryEntry, ImageOptions, RecentEntry, Sample, select_frames};
use ego_rng::Rng;
use serde::Deserialize;

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::manifest::Manifest;
use crate::pose::{CameraPose, MotionFrame, PoseFormat, add_delta, mean_down, motion_between};

/// Connectives between the actions of one instruction.
pub const CONNECTIVES: [&str; 3] = [", and then ", ", and next ", ", continue to "];

/// The `egotaskqa` source's inputs and settings.
#[derive(Debug, Clone)]
pub struct EgoTaskQaConfig {
    /// `per_act_intervals.json`.
    pub intervals: PathBuf,
    /// The dataset root (holding `videos/`).
    pub frames: PathBuf,
    /// Trajectories, `{poses}/{video}/fpv1.tum`; none skips movement targets.
    pub poses: Option<PathBuf>,
    /// Seed of the connective choice.
    pub seed: u64,
    /// Frames per second (24).
    pub fps: f64,
    /// Stride between recent frames and movement targets (5).
    pub stride: usize,
    /// Frames before the first action where an instruction starts (60).
    pub lead: usize,
    /// Actions per instruction (3).
    pub group: usize,
    /// Thresholds (5 degrees, 0.1 m).
    pub thresholds: Thresholds,
}

impl EgoTaskQaConfig {
    /// The paper's settings for these inputs.
    pub fn new(intervals: PathBuf, frames: PathBuf, poses: Option<PathBuf>) -> EgoTaskQaConfig {
        EgoTaskQaConfig {
            intervals,
            frames,
            poses,
            seed: 0,
            fps: 24.0,
            stride: 5,
            lead: 60,
            group: 3,
            thresholds: Thresholds::default(),
        }
    }
}

/// One annotated action: `[name, start, end, task]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "(String, u64, u64, serde_json::Value)")]
struct Interval {
    name: String,
    start: usize,
    end: usize,
}

impl TryFrom<(String, u64, u64, serde_json::Value)> for Interval {
    type Error = String;
    fn try_from(v: (String, u64, u64, serde_json::Value)) -> std::result::Result<Self, String> {
        let (name, start, end, _task) = v;
        if end < start {
            return Err(format!(
                "interval `{name}` ends at frame {end}, before its start {start}"
            ));
        }
        if clean_action_name(&name).is_empty() {
            return Err(format!("interval name `{name}` is empty"));
        }
        Ok(Interval {
            name,
            start: start as usize,
            end: end as usize,
        })
    }
}

type Intervals = BTreeMap<String, BTreeMap<String, Vec<Interval>>>;

/// EgoTaskQA's template name to action text: `Put [juicer] to [juicer-base]
/// using [hand]` → `Put juicer to juicer-base` (a `using [...]` clause is
/// dropped, brackets removed, spaces collapsed, first letter capitalised).
///
/// ```
/// assert_eq!(ego_data::clean_action_name("Put [juicer] to [juicer-base] using [hand]"), "Put juicer to juicer-base");
/// ```
pub fn clean_action_name(name: &str) -> String {
    let mut s = name.to_string();
    while let Some(i) = s.find(" using [") {
        let end = s[i..].find(']').map_or(s.len(), |j| i + j + 1);
        s.replace_range(i..end, "");
    }
    let s: String = s.chars().filter(|c| *c != '[' && *c != ']').collect();
    let words: Vec<&str> = s.split_whitespace().collect();
    let joined = words.join(" ");
    let mut c = joined.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

fn lower_first(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_lowercase().chain(c).collect())
        .unwrap_or_default()
}

/// One unit: a video seen by one person.
#[derive(Debug, Clone)]
struct Unit {
    video: String,
    person: String,
    camera: String,
    actions: Vec<Interval>,
    /// Line of the person's list in the intervals file (for errors).
    line: usize,
}

/// The 1-based line where `needles` occur in order in `text` (best effort).
fn locate(text: &str, needles: &[&str]) -> usize {
    let mut at = 0;
    for n in needles {
        match text[at..].find(n) {
            Some(i) => at += i,
            None => break,
        }
    }
    text[..at].matches('\n').count() + 1
}

fn units(config: &EgoTaskQaConfig) -> Result<Vec<(String, Unit)>> {
    let text = crate::files::read_text(&config.intervals)?;
    let all: Intervals = serde_json::from_str(&text).map_err(|source| Error::Json {
        path: config.intervals.clone(),
        cause: source,
    })?;
    let mut out = Vec::new();
    for (video, people) in all {
        // A folder under the poses and the videos: one plain name.
        let one_name = crate::files::one_name(&video);
        if let Err(why) = one_name {
            let line = locate(&text, &[&format!("\"{video}\"")]);
            return Err(Error::line(&config.intervals, line, format!("video {why}")));
        }
        for (person, mut actions) in people {
            let line = locate(&text, &[&format!("\"{video}\""), &format!("\"{person}\"")]);
            let n = person
                .strip_prefix('P')
                .filter(|n| n.parse::<u32>().is_ok());
            let Some(n) = n else {
                return Err(Error::line(
                    &config.intervals,
                    line,
                    format!("person key `{person}` of video `{video}` is not P1, P2, …"),
                ));
            };
            actions.sort_by_key(|a| (a.start, a.end));
            let id: String = crate::files::unit_id(&format!("{video}-{person}"));
            out.push((
                id,
                Unit {
                    camera: format!("fpv{n}"),
                    video: video.clone(),
                    person,
                    actions,
                    line,
                },
            ));
        }
    }
    Ok(out)
}

/// Poses by frame, read from `{poses}/{video}/{camera}.tum`.
/// A trajectory file, its poses by frame, and its estimated "down".
type PoseTrack = (PathBuf, HashMap<usize, CameraPose>, [f64; 3]);

fn load_poses(config: &EgoTaskQaConfig, u: &Unit) -> Result<Option<PoseTrack>> {
    let Some(dir) = &config.poses else {
        return Ok(None);
    };
    let path = dir.join(&u.video).join(format!("{}.tum", u.camera));
    if !path.is_file() {
        return Ok(None);
    }
    let poses = crate::pose::read_trajectory(&path, PoseFormat::Tum)?;
    let down = mean_down(&poses);
    let mut map = HashMap::new();
    for p in poses {
        let f = (p.t * config.fps).round();
        if f >= 0.0 && (p.t * config.fps - f).abs() <= 0.25 {
            map.insert(f as usize, p);
        }
    }
    Ok(Some((path, map, down)))
}

struct Video<'a> {
    config: &'a EgoTaskQaConfig,
    unit: &'a Unit,
    poses: Option<PoseTrack>,
}

/// What [`Video::frame_count`] found.
#[derive(Debug, Default, Clone, Copy)]
struct FrameCount {
    /// The last frame number of the gap-free run from the first present frame.
    run: usize,
    /// The highest frame number present.
    highest: usize,
}

impl Video<'_> {
    fn frame_dir(&self) -> PathBuf {
        self.config
            .frames
            .join("videos")
            .join(&self.unit.video)
            .join(&self.unit.camera)
    }

    fn frame_path(&self, f: usize) -> PathBuf {
        self.frame_dir().join(format!("img_{:05}.jpg", f + 1))
    }

    /// Frames the video has: the number of the last frame of the run without a gap
    /// from the first present one (a subset may start late, at `img_00011.jpg`), and the
    /// highest number there; 0 and 0 without any. Only the run is read: a stray
    /// `img_99999999999999.jpg` must not make the video that long (a loop over its
    /// frames).
    fn frame_count(&self) -> FrameCount {
        let Ok(entries) = std::fs::read_dir(self.frame_dir()) else {
            return FrameCount::default();
        };
        let mut numbers: Vec<usize> = entries
            .filter_map(|e| {
                let name = e.ok()?.file_name().into_string().ok()?;
                name.strip_prefix("img_")?
                    .strip_suffix(".jpg")?
                    .parse::<usize>()
                    .ok()
            })
            .collect();
        numbers.sort_unstable();
        numbers.dedup();
        let first = numbers.first().copied().unwrap_or(0);
        let run = numbers
            .iter()
            .zip(first..)
            .take_while(|&(&n, want)| n == want)
            .last()
            .map_or(0, |(&n, _)| n);
        FrameCount {
            run,
            highest: numbers.last().copied().unwrap_or(0),
        }
    }

    fn frame(&self, f: usize) -> Result<PathBuf> {
        let p = self.frame_path(f);
        if p.is_file() {
            Ok(p)
        } else {
            Err(Error::line(
                &self.config.intervals,
                self.unit.line,
                format!(
                    "frame {f} of video `{}` {} is missing: {}",
                    self.unit.video,
                    self.unit.person,
                    p.display()
                ),
            ))
        }
    }

    /// The motion over `[f, g)` from the poses; `None` without poses.
    fn motion(&self, f: usize, g: usize) -> Result<Option<String>> {
        let Some((path, poses, down)) = &self.poses else {
            return Ok(None);
        };
        let mut acc = MotionDelta::default();
        for i in f..g {
            let (Some(a), Some(b)) = (poses.get(&i), poses.get(&(i + 1))) else {
                return Err(Error::input(
                    path,
                    format!(
                        "no pose for frame {} (time {:.4} s)",
                        i + 1,
                        (i + 1) as f64 / self.config.fps
                    ),
                ));
            };
            add_delta(&mut acc, &motion_between(a, b, MotionFrame::Camera, *down));
        }
        let acts: Vec<ego_action::Action> = acc
            .to_motions(&self.config.thresholds)
            .into_iter()
            .map(Into::into)
            .collect();
        Ok(Some(ego_action::print(&acts)))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Movement,
    Manipulation(usize),
    Stop(usize),
}

#[allow(clippy::too_many_lines)] // the appendix's rules in one pass, in the order it gives them
fn unit_samples(config: &EgoTaskQaConfig, u: &Unit, cx: &mut UnitContext<'_>) -> Result<()> {
    let video = Video {
        config,
        unit: u,
        poses: load_poses(config, u)?,
    };
    let stride = config.stride.max(1);
    // Annotations outside the video's frames are skipped, so that no loop or
    // allocation follows a frame index the data does not have (an action at
    // frame 1e10, an interval [0, 1e13]).
    let frames = video.frame_count();
    let mut actions: Vec<Interval> = Vec::new();
    for a in &u.actions {
        if a.start < frames.run && a.end <= frames.run {
            actions.push(a.clone());
        } else if a.start >= frames.highest || a.end > frames.highest {
            cx.skip("action_beyond_last_frame");
        } else {
            // Inside the video but past a gap in its frames: the first missing one.
            video.frame(frames.run)?;
        }
    }
    let names: Vec<String> = actions.iter().map(|a| clean_action_name(&a.name)).collect();
    let group = config.group.max(1);
    for (c, chunk) in actions.chunks(group).enumerate() {
        let first = c * group;
        let chunk_names = &names[first..first + chunk.len()];
        let mut rng = Rng::derive(config.seed, cx.unit(), c as u64);
        let connectives: Vec<&str> = (1..chunk.len()).map(|_| *rng.pick(&CONNECTIVES)).collect();
        let instruction = |upto: usize| {
            let mut s = chunk_names[0].clone();
            for k in 1..=upto {
                s.push_str(connectives[k - 1]);
                s.push_str(&lower_first(&chunk_names[k]));
            }
            s
        };
        let prev_end = if first > 0 { actions[first - 1].end } else { 0 };
        let start = chunk[0].start.saturating_sub(config.lead).max(prev_end);
        let last_end = chunk.iter().map(|a| a.end).max().unwrap_or(start);
        let inside = |f: usize| chunk.iter().any(|a| a.start <= f && f < a.end);
        let starting = |f: usize| {
            chunk
                .iter()
                .position(|a| f <= a.start && a.start < f + stride)
        };
        let mut targets: Vec<(usize, Kind)> = Vec::new();
        let mut f = start;
        while f < last_end {
            if !inside(f) && starting(f).is_none() {
                targets.push((f, Kind::Movement));
            }
            f += stride;
        }
        for (i, a) in chunk.iter().enumerate() {
            if a.start >= start {
                targets.push((a.start, Kind::Manipulation(i)));
            }
            let end = if video.frame_path(a.end).is_file() || a.end == a.start {
                a.end
            } else {
                a.end - 1
            };
            targets.push((end, Kind::Stop(i)));
        }
        targets.sort_unstable();
        for (t, kind) in targets {
            if t < start {
                // overlapping annotations can end an action before this instruction starts
                cx.skip("before_instruction_start");
                continue;
            }
            let (instr, target) = match kind {
                Kind::Manipulation(i) => (instruction(chunk.len() - 1), chunk_names[i].clone()),
                Kind::Stop(i) => (instruction(i), STOP_TEXT.to_string()),
                Kind::Movement => match video.motion(t, t + stride)? {
                    None => {
                        cx.skip("movement_without_poses");
                        continue;
                    }
                    Some(m) if m.is_empty() => {
                        cx.skip("negligible_motion");
                        continue;
                    }
                    Some(m) => (instruction(chunk.len() - 1), m),
                },
            };
            let label = |f: usize| -> Result<Option<String>> {
                if let Some(i) = starting(f) {
                    return Ok(Some(chunk_names[i].clone()));
                }
                if f >= last_end {
                    return Ok(Some(STOP_TEXT.to_string()));
                }
                // A negligible motion is no action: `null`, like an unknown one.
                Ok(video.motion(f, f + stride)?.filter(|m| !m.is_empty()))
            };
            let recent_frames: Vec<usize> = (0..3)
                .rev()
                .filter_map(|k| t.checked_sub(k * stride))
                .filter(|&f| f >= start)
                .collect();
            let pool = recent_frames[0] - start;
            let sel = select_frames(pool + 3);
            let secs = |f: usize| (f - start) as f64 / config.fps;
            let (hh, rh) = (cx.options().history_height, cx.options().recent_height);
            let mut history = Vec::new();
            for &i in &sel.history {
                let f = start + i;
                let p = video.frame(f)?;
                history.push(HistoryEntry {
                    image: cx.file_image(&format!("{f:06}"), &p, hh)?,
                    t: secs(f),
                });
            }
            let mut recent = Vec::new();
            for (k, &f) in recent_frames.iter().enumerate() {
                let p = video.frame(f)?;
                let actions = if k + 1 == recent_frames.len() {
                    None
                } else {
                    label(f)?
                };
                recent.push(RecentEntry {
                    image: cx.file_image(&format!("{f:06}"), &p, rh)?,
                    t: secs(f),
                    actions,
                });
            }
            let mut s = Sample::new(instr, history, recent)?;
            s.target = Some(target);
            let variant = match kind {
                Kind::Movement => "movement",
                Kind::Manipulation(_) => "manipulation",
                Kind::Stop(_) => "stop",
            };
            s.meta.insert("source".into(), "egotaskqa".into());
            s.meta.insert("video".into(), u.video.clone().into());
            s.meta.insert("person".into(), u.person.clone().into());
            s.meta.insert("instruction_index".into(), c.into());
            s.meta.insert("frame".into(), t.into());
            s.meta.insert("variant".into(), variant.into());
            cx.push(s)?;
        }
    }
    Ok(())
}

/// Builds (or resumes) an EgoTaskQA dataset in `dir`.
pub fn build_egotaskqa(
    dir: &Path,
    config: &EgoTaskQaConfig,
    shard_size: usize,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    if !(config.fps.is_finite() && config.fps > 0.0) {
        return Err(Error::Option(format!(
            "fps must be positive, got {}",
            config.fps
        )));
    }
    let units = units(config)?;
    let spec = BuildSpec {
        source: "egotaskqa".into(),
        params: serde_json::json!({
            "intervals": config.intervals.display().to_string(),
            "frames": config.frames.display().to_string(),
            "poses": config.poses.as_ref().map(|p| p.display().to_string()),
            "fps": config.fps,
            "stride": config.stride,
            "lead": config.lead,
            "group": config.group,
            "thresholds": config.thresholds,
        }),
        seed: Some(config.seed),
        shard_size,
        part,
        images: ImageOptions::default(),
        inputs: vec![config.intervals.clone()],
    };
    build(
        dir,
        &spec,
        &units,
        &|u, cx| unit_samples(config, u, cx),
        progress,
    )
}

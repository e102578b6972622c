//! VLN-CE (R2R) trajectories to EgoActing samples, as the paper's appendix
//! "Virtual Environment Data Processing" describes.
//!
//! Inputs: the episodes file (`{"episodes": [{"episode_id", "scene_id",
//! "start_position", "start_rotation", "reference_path", "instruction":
//! {"instruction_text"}, "goals"}, ...]}`, `.json` or `.json.gz`), the
//! ground truth (`{"<episode_id>": {"locations": [[x, y, z], ...], "actions":
//! [...]}}`), and rendered frames `{FRAMES}/{episode_id}/`, one image per
//! step in name order (by the numbers in the names): frame `i` is the observation
//! before action `i`.
//! Actions: `0` stop, `1` forward 0.25 m, `2` left 15°, `3` right 15°, and
//! `4`/`5` look up/down 30° of the v2 action space.
//!
//! Per episode: the actions are cut at the first stop and a stop is appended
//! (normalised names above). Consecutive pairs of the remaining low-level
//! actions merge into one instruction step, summed per axis (opposite turns
//! cancel) with a seeded perturbation of each non-zero sum (uniform
//! ±`jitter_m` metres, ±`jitter_deg` degrees); decision frames are 0, 2, 4, …
//! and the stop's frame, whose target is `Stop and no action`. Every decision
//! frame gives a sample (sliding window): the three most recent decision
//! frames with the merged actions between them, and history sampled by the
//! selection rule's formula from all frames before the first recent one. A
//! pair that cancels to nothing is skipped as a target (`cancelled_pair`).
//! Times are step indices (VLN-CE has no clock).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ego_action::{Axis, MotionDelta, STOP_TEXT, Thresholds};
use ego_context::{HistoryEntry, ImageOptions, RecentEntry, Sample, select_frames};
use ego_rng::Rng;
use serde::Deserialize;

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::files::{list_images, read_json};
use crate::manifest::Manifest;

/// The `vlnce` source's inputs and settings.
#[derive(Debug, Clone)]
pub struct VlnceConfig {
    /// The episodes file.
    pub episodes: PathBuf,
    /// The ground-truth file.
    pub gt: PathBuf,
    /// Frames, one folder per episode id.
    pub frames: PathBuf,
    /// Seed of the perturbations.
    pub seed: u64,
    /// Largest distance perturbation, metres (0.02).
    pub jitter_m: f64,
    /// Largest angle perturbation, degrees (1.0).
    pub jitter_deg: f64,
}

impl VlnceConfig {
    /// Default settings for these inputs.
    pub fn new(episodes: PathBuf, gt: PathBuf, frames: PathBuf) -> VlnceConfig {
        VlnceConfig {
            episodes,
            gt,
            frames,
            seed: 0,
            jitter_m: 0.02,
            jitter_deg: 1.0,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
struct GtIn {
    #[allow(dead_code)] // required by the format, unused here
    locations: Vec<serde_json::Value>,
    actions: Vec<i64>,
}

/// One episode to build.
#[derive(Debug, Clone)]
struct Unit {
    id: String,
    scene: String,
    instruction: String,
    actions: Vec<i64>,
}

/// A normalised low-level action.
#[derive(Debug, Clone, Copy, PartialEq)]
enum LowLevel {
    Stop,
    Move(Axis, f64),
}

/// The normalised action of a ground-truth code, `None` for an unknown one.
fn low_level(a: i64) -> Option<LowLevel> {
    Some(match a {
        0 => LowLevel::Stop,
        1 => LowLevel::Move(Axis::Forward, 0.25),
        2 => LowLevel::Move(Axis::Yaw, 15.0),
        3 => LowLevel::Move(Axis::Yaw, -15.0),
        4 => LowLevel::Move(Axis::Pitch, 30.0),
        5 => LowLevel::Move(Axis::Pitch, -30.0),
        _ => return None,
    })
}

fn units(config: &VlnceConfig) -> Result<Vec<(String, Unit)>> {
    // The reader the benchmark's `--episodes-file` uses (checked, bounded).
    let eps = ego_sim::read_vlnce(&config.episodes)?;
    let gt: BTreeMap<String, GtIn> = read_json(&config.gt)?;
    let mut out = Vec::new();
    for e in eps {
        let id = e.episode_id.clone();
        let Some(g) = gt.get(&id) else {
            return Err(Error::input(
                &config.gt,
                format!("no ground truth for episode {id}"),
            ));
        };
        if let Some((i, a)) = g
            .actions
            .iter()
            .enumerate()
            .find(|(_, a)| low_level(**a).is_none())
        {
            return Err(Error::input(
                &config.gt,
                format!(
                    "episode {id}: action {a} at index {i} is not 0-5 (STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, LOOK_UP, LOOK_DOWN)"
                ),
            ));
        }
        let unit: String = crate::files::unit_id(&format!("ep{id}"));
        out.push((
            unit,
            Unit {
                id,
                scene: e.scene_id,
                instruction: e.instruction.instruction_text.trim().to_string(),
                actions: g.actions.clone(),
            },
        ));
    }
    Ok(out)
}

fn unit_samples(config: &VlnceConfig, u: &Unit, cx: &mut UnitContext<'_>) -> Result<()> {
    let moves: Vec<(Axis, f64)> = u
        .actions
        .iter()
        .map_while(|a| match low_level(*a) {
            Some(LowLevel::Move(axis, v)) => Some((axis, v)),
            _ => None,
        })
        .collect();
    let stop_frame = moves.len();
    let dir = config.frames.join(&u.id);
    let images = list_images(&dir)?;
    if images.len() <= stop_frame {
        return Err(Error::input(
            &dir,
            format!(
                "episode {} needs {} frames (one per action, the STOP's included), found {}",
                u.id,
                stop_frame + 1,
                images.len()
            ),
        ));
    }
    let mut rng = Rng::derive(config.seed, &u.id, 0);
    let mut frames = Vec::new();
    let mut actions = Vec::new();
    for (j, pair) in moves.chunks(2).enumerate() {
        let mut d = MotionDelta::default();
        for &(axis, v) in pair {
            d.add(axis, v);
        }
        let mut jittered = MotionDelta::default();
        for axis in Axis::ALL {
            let v = d.get(axis);
            if v != 0.0 {
                let j = if axis.is_angular() {
                    config.jitter_deg
                } else {
                    config.jitter_m
                };
                jittered.add(axis, v + rng.range(-j, j));
            }
        }
        let acts: Vec<ego_action::Action> = jittered
            .to_motions(&Thresholds::default())
            .into_iter()
            .map(Into::into)
            .collect();
        frames.push(2 * j);
        actions.push(ego_action::print(&acts));
    }
    frames.push(stop_frame);
    let (hh, rh) = (cx.options().history_height, cx.options().recent_height);
    let key = |f: usize| format!("{f:04}");
    for k in 0..frames.len() {
        let target = actions
            .get(k)
            .cloned()
            .unwrap_or_else(|| STOP_TEXT.to_string());
        if target.is_empty() {
            cx.skip("cancelled_pair");
            continue;
        }
        let recent_idx: Vec<usize> = (k.saturating_sub(2)..=k).collect();
        let first = frames[recent_idx[0]];
        let sel = select_frames(first + 3);
        let mut history = Vec::new();
        for &f in &sel.history {
            history.push(HistoryEntry {
                image: cx.file_image(&key(f), &images[f], hh)?,
                t: f as f64,
            });
        }
        let mut recent = Vec::new();
        for &j in &recent_idx {
            let f = frames[j];
            recent.push(RecentEntry {
                image: cx.file_image(&key(f), &images[f], rh)?,
                t: f as f64,
                // A pair that cancelled is no action: `null`.
                actions: (j < k && !actions[j].is_empty()).then(|| actions[j].clone()),
            });
        }
        let mut s = Sample::new(u.instruction.clone(), history, recent)?;
        s.target = Some(target);
        s.meta.insert("source".into(), "vlnce".into());
        s.meta.insert("episode_id".into(), u.id.clone().into());
        s.meta.insert("scene_id".into(), u.scene.clone().into());
        s.meta.insert("step".into(), frames[k].into());
        cx.push(s)?;
    }
    Ok(())
}

/// Builds (or resumes) a VLN-CE dataset in `dir`.
pub fn build_vlnce(
    dir: &Path,
    config: &VlnceConfig,
    shard_size: usize,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    let units = units(config)?;
    let spec = BuildSpec {
        source: "vlnce".into(),
        params: serde_json::json!({
            "episodes": config.episodes.display().to_string(),
            "gt": config.gt.display().to_string(),
            "frames": config.frames.display().to_string(),
            "jitter_m": config.jitter_m,
            "jitter_deg": config.jitter_deg,
            "frame_order": crate::files::FRAME_ORDER,
        }),
        seed: Some(config.seed),
        shard_size,
        part,
        images: ImageOptions::default(),
        inputs: vec![config.episodes.clone(), config.gt.clone()],
    };
    build(
        dir,
        &spec,
        &units,
        &|u, cx| unit_samples(config, u, cx),
        progress,
    )
}

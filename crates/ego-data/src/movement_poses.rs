//! Movement between two frames of a recorded trajectory (`data movement
//! --from poses`): the paper's "unsupervised movement prediction data" from
//! any video with camera poses (TUM or KITTI, frames one per pose or in a
//! timed list), in the prompt form of [`crate::movement`].
//!
//! # The target
//!
//! The relative pose of the second camera seen from the first is read as the
//! `poses` source reads an interval ([`motion_between`], in the gravity frame
//! by default, or the camera's): the heading change ψ, the head's pitch change, the displacement
//! (forward f, left l) in the first view's heading, and the height change.
//! The target is the action text that the runtime's planner, in its default
//! `merged` mode (the paper's deployment), executes into that relative pose,
//! so it means on the robot what it shows in the images, as the simulator
//! source's target does:
//! - a turn with a forward part: `Turn ψ; Move forward d` runs as one arc of
//!   length d and total turn ψ, whose chord is d·(sin ψ/ψ, (1 − cos ψ)/ψ); a
//!   sidewalk step s after it runs along the final heading. Solving
//!   d·chord(ψ) + s·left(ψ) = (f, l) gives d = f′·ψ/sin ψ, where f′ is the
//!   forward part in the final heading;
//! - no turn, or no forward part: each motion runs on its own, the
//!   translation read in the heading after the turn (`Move backward` never
//!   merges);
//! - then `Look up/down` and `Rise up/Lower down`, which leave the position
//!   alone.
//!
//! Each part passes the `poses` source's thresholds (5 degrees, 0.1 m) or is
//! left out; amounts are printed at the action language's resolution (0.1
//! degree, 0.01 m). A calibrated `forward_factor` other than 1 scales the
//! robot's forward distances; the targets assume 1 (the simulator's). The
//! camera is taken as the body's centre of rotation, as in the simulator; a
//! head camera ahead of a real robot's turning axis moves sideways as it turns.
//!
//! # Sampling of pairs
//!
//! The trajectory is one unit, `--pairs` pairs. Pair `k` draws from its own
//! seeded stream (`Rng::derive(seed, "<trajectory stem>/movement", k)`), so it
//! does not depend on the others or on the shard it lands in:
//! - the first frame uniformly among the frames with a pose;
//! - the second uniformly among the later frames of the same run between
//!   tracking gaps, at most [`MAX_SPAN_S`] seconds on, whose relative motion is
//!   within range — a turn of at most [`MAX_TURN_DEG`], a horizontal
//!   displacement of at most [`MAX_DISTANCE_M`], a pitch change of at most
//!   [`MAX_PITCH_DEG`] — and whose target is not empty and fits the default
//!   decision budget whole (a quarter turn with a 2 m sidestep needs 5.1 m of
//!   arc and step, past its 5 m);
//! - a first frame without such a second is drawn again, at most
//!   [`crate::TRIES`] times, else the pair is skipped (`no_moving_pair`).

use std::path::Path;

use ego_action::{Action, Axis, Motion, MotionDelta, Thresholds};
use ego_context::ImageOptions;
use ego_rng::Rng;
use ego_runtime::{Executor, ExecutorConfig};

use crate::dataset::{BuildSpec, Progress, UnitContext, build};
use crate::error::{Error, Result};
use crate::manifest::Manifest;
use crate::movement::{TRIES, check_pairs, movement_sample};
use crate::pose::{MotionFrame, motion_between};
use crate::poses::DEFAULT_GAP_DIVISOR;
use crate::trajectory::{TrajectorySource, read_posed_frames};

/// Longest time between the two frames of a pair, seconds.
pub const MAX_SPAN_S: f64 = 10.0;
/// Largest turn between the two frames, degrees.
pub const MAX_TURN_DEG: f64 = 90.0;
/// Largest horizontal displacement between the two frames, metres.
pub const MAX_DISTANCE_M: f64 = 2.0;
/// Largest change of the head's pitch between the two frames, degrees.
pub const MAX_PITCH_DEG: f64 = 30.0;

/// The `movement --from poses` source's settings.
#[derive(Debug, Clone)]
pub struct MovementPosesConfig {
    /// The trajectory and its frames.
    pub source: TrajectorySource,
    /// Pairs drawn from the trajectory.
    pub pairs: usize,
    /// Seed of the pair draws.
    pub seed: u64,
    /// Camera-local or gravity-aligned motion; gravity by default: across a pair's
    /// larger moves a pitched head would leak forward motion into "up" and turn
    /// the heading in the camera's own axes.
    pub frame: MotionFrame,
    /// Thresholds (the paper's 5 degrees, 0.1 m).
    pub thresholds: Thresholds,
    /// Longest step between two poses that is not a tracking gap, seconds (the
    /// `poses` source's default at its 1.5 s interval: 0.3 s); no pair spans one.
    pub max_gap: f64,
}

impl MovementPosesConfig {
    /// The paper's thresholds for this trajectory.
    pub fn new(source: TrajectorySource, pairs: usize, seed: u64) -> MovementPosesConfig {
        MovementPosesConfig {
            source,
            pairs,
            seed,
            frame: MotionFrame::Gravity,
            thresholds: Thresholds::default(),
            max_gap: 1.5 / DEFAULT_GAP_DIVISOR,
        }
    }
}

/// The action text the planner (merged mode, forward factor 1) executes into the
/// relative motion `d` (degrees and metres, the first view's heading); empty when
/// no part passes `thresholds`. The planner makes any turn followed by a forward
/// step one arc, so a wide turn gets a long one (f′·ψ/sin ψ: 5.2 f′ at 150°); the
/// sampler keeps turns within [`MAX_TURN_DEG`], where it is at most 1.57 f′.
///
/// It is not cut to a decision budget: the sampler keeps the pairs whose actions the
/// default [`ego_runtime::DecisionBudget`] (5 m, 360°, 20 s) executes whole.
pub fn movement_text(d: &MotionDelta, thresholds: &Thresholds) -> String {
    ego_action::print(&movement_actions(d, thresholds))
}

/// The actions of [`movement_text`].
pub fn movement_actions(d: &MotionDelta, thresholds: &Thresholds) -> Vec<Action> {
    let passes = |axis: Axis, v: f64| v.abs() + 1e-9 >= thresholds.of(axis) && v != 0.0;
    let yaw_deg = d.get(Axis::Yaw);
    let psi = if passes(Axis::Yaw, yaw_deg) {
        yaw_deg.to_radians()
    } else {
        0.0
    };
    let (f, l) = (d.get(Axis::Forward), d.get(Axis::Lateral));
    // The displacement in the heading after the turn.
    let (s, c) = psi.sin_cos();
    let (f_turned, l_turned) = (f * c + l * s, -f * s + l * c);
    let mut parts: Vec<(Axis, f64)> = Vec::new();
    if psi != 0.0 {
        parts.push((Axis::Yaw, psi.to_degrees()));
    }
    let arc = if psi != 0.0 && f_turned > 0.0 {
        f_turned * psi / psi.sin()
    } else {
        0.0
    };
    if passes(Axis::Forward, arc) {
        // One arc, then the sidewalk along the final heading: d·chord + s·left = (f, l).
        let chord = (psi.sin() / psi, (1.0 - psi.cos()) / psi);
        let side = (chord.0 * l - chord.1 * f) / (psi.sin() / psi);
        parts.push((Axis::Forward, arc));
        parts.push((Axis::Lateral, side));
    } else {
        parts.push((Axis::Forward, f_turned));
        parts.push((Axis::Lateral, l_turned));
    }
    parts.push((Axis::Pitch, d.get(Axis::Pitch)));
    parts.push((Axis::Height, d.get(Axis::Height)));
    parts
        .into_iter()
        .filter(|(axis, v)| *axis == Axis::Yaw || passes(*axis, *v))
        .filter_map(|(axis, v)| Motion::along(axis, v))
        .filter(|m| m.magnitude() > 0.0)
        .map(Action::Motion)
        .collect()
}

/// Whether the relative motion is inside the sampling ranges.
fn in_range(d: &MotionDelta) -> bool {
    d.get(Axis::Yaw).abs() <= MAX_TURN_DEG
        && d.get(Axis::Forward).hypot(d.get(Axis::Lateral)) <= MAX_DISTANCE_M
        && d.get(Axis::Pitch).abs() <= MAX_PITCH_DEG
}

fn unit_samples(config: &MovementPosesConfig, cx: &mut UnitContext<'_>) -> Result<()> {
    let posed = read_posed_frames(&config.source, config.max_gap, cx)?;
    let (poses, images) = (&posed.poses, &posed.images);
    let run_of: Vec<usize> = {
        let mut v = vec![0; poses.len()];
        for (r, run) in posed.runs.iter().enumerate() {
            for i in run.clone() {
                v[i] = r;
            }
        }
        v
    };
    let h = cx.options().recent_height;
    let unit = cx.unit().to_string();
    // The robot's executor with its default decision budget: a target it would cut
    // short does not take the first view to the second.
    let executor = Executor::new(ExecutorConfig::default())
        .map_err(|e| Error::Option(format!("the default executor: {e}")))?;
    // First frames known to have no second: a failed draw costs nothing the second
    // time, so a still recording cannot cost pairs × TRIES × window evaluations.
    let mut without_second = vec![false; poses.len()];
    for k in 0..config.pairs {
        let mut rng = Rng::derive(config.seed, &format!("{unit}/movement"), k as u64);
        let mut found = None;
        for _ in 0..TRIES {
            let i = rng.index(poses.len());
            if without_second[i] {
                continue;
            }
            let run_end = posed.runs[run_of[i]].end;
            let candidates: Vec<(usize, String)> = (i + 1..run_end)
                .take_while(|&j| poses[j].t - poses[i].t <= MAX_SPAN_S)
                .filter_map(|j| {
                    let d = motion_between(&poses[i], &poses[j], config.frame, posed.down);
                    if !in_range(&d) {
                        return None;
                    }
                    let actions = movement_actions(&d, &config.thresholds);
                    let whole = executor.budget(&actions).truncation.is_none();
                    (!actions.is_empty() && whole).then(|| (j, ego_action::print(&actions)))
                })
                .collect();
            if candidates.is_empty() {
                without_second[i] = true;
                continue;
            }
            let (j, text) = candidates[rng.index(candidates.len())].clone();
            found = Some((i, j, text));
            break;
        }
        let Some((i, j, text)) = found else {
            cx.skip("no_moving_pair");
            continue;
        };
        let name = |n: usize| {
            images[n]
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let key = |n: usize| {
            images[n]
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let first = cx.file_image(&key(i), &images[i], h)?;
        let second = cx.file_image(&key(j), &images[j], h)?;
        let mut sample = movement_sample(first, second, text)?;
        let meta = &mut sample.meta;
        meta.insert("from".into(), "poses".into());
        meta.insert("video".into(), unit.clone().into());
        meta.insert("pair".into(), k.into());
        meta.insert("frames".into(), serde_json::json!([name(i), name(j)]));
        meta.insert("dt".into(), (poses[j].t - poses[i].t).into());
        cx.push(sample)?;
    }
    Ok(())
}

/// Builds (or resumes) a movement dataset from one trajectory in `dir`.
pub fn build_movement_poses(
    dir: &Path,
    config: &MovementPosesConfig,
    part: ego_shard::Shard,
    progress: &dyn Progress,
) -> Result<Manifest> {
    check_pairs(config.pairs)?;
    if !(config.max_gap.is_finite() && config.max_gap > 0.0) {
        return Err(Error::Option(format!(
            "--max-gap must be a positive number of seconds, got {:?}",
            config.max_gap
        )));
    }
    let src = &config.source;
    src.validate()?;
    let spec = BuildSpec {
        source: "movement".into(),
        params: src.manifest_params(serde_json::json!({
            "from": "poses",
            "pairs": config.pairs,
            "frame": format!("{:?}", config.frame).to_lowercase(),
            "thresholds": config.thresholds,
            "max_gap": config.max_gap,
            "max_span_s": MAX_SPAN_S,
            "max_turn_deg": MAX_TURN_DEG,
            "max_distance_m": MAX_DISTANCE_M,
            "max_pitch_deg": MAX_PITCH_DEG,
        })),
        seed: Some(config.seed),
        shard_size: 1,
        part,
        images: ImageOptions::default(),
        inputs: src.input_files(),
    };
    build(
        dir,
        &spec,
        &[(src.unit_name(), ())],
        &|(), cx| unit_samples(config, cx),
        progress,
    )
}

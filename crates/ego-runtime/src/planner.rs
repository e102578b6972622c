//! Action → velocity-segment planning: calibrated speeds per axis, the
//! forward-distance factor, and the `merged` and `sequential` motion modes.

use std::str::FromStr;

use ego_action::{Action, Axis, Motion, MotionKind};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::segment::Segment;

/// How consecutive SLAs become segments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionMode {
    /// A turn followed by a forward move becomes one constant (vx, yaw-rate)
    /// segment: an arc whose length is the distance and whose total turn is
    /// the angle (the paper's deployment). Everything else runs on its own.
    #[default]
    Merged,
    /// Each action is its own segment, in order.
    Sequential,
}

impl MotionMode {
    /// The lowercase name used on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            MotionMode::Merged => "merged",
            MotionMode::Sequential => "sequential",
        }
    }
}

impl FromStr for MotionMode {
    type Err = Error;

    fn from_str(s: &str) -> Result<MotionMode> {
        match s.trim().to_ascii_lowercase().as_str() {
            "merged" => Ok(MotionMode::Merged),
            "sequential" => Ok(MotionMode::Sequential),
            _ => Err(Error::UnknownMotionMode(s.to_string())),
        }
    }
}

/// Calibrated speed per axis: the magnitude each segment is executed at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Speeds {
    /// Forward walking speed, m/s (default 0.5).
    pub forward: f64,
    /// Backward walking speed, m/s (default 0.3).
    pub backward: f64,
    /// Sidewalk speed, m/s (default 0.3).
    pub lateral: f64,
    /// Turning rate, rad/s (default 45 deg/s).
    pub yaw: f64,
    /// Head pitch rate, rad/s (default 60 deg/s).
    pub pitch: f64,
    /// Body height rate, m/s (default 0.2).
    pub height: f64,
}

impl Default for Speeds {
    fn default() -> Speeds {
        Speeds {
            forward: 0.5,
            backward: 0.3,
            lateral: 0.3,
            yaw: 45f64.to_radians(),
            pitch: 60f64.to_radians(),
            height: 0.2,
        }
    }
}

/// Planner settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Speeds per axis.
    pub speeds: Speeds,
    /// Factor applied to `Move forward` distances (default 1.0; the paper's
    /// G1 deployment uses 1.2). Backward and sideways moves are not scaled.
    pub forward_factor: f64,
    /// How consecutive actions become segments (default `merged`).
    pub mode: MotionMode,
}

impl Default for PlannerConfig {
    fn default() -> PlannerConfig {
        PlannerConfig {
            speeds: Speeds::default(),
            forward_factor: 1.0,
            mode: MotionMode::Merged,
        }
    }
}

/// One step of an executable plan: a motion segment, a natural language
/// action for the skills, or the stop.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanStep {
    /// Hold this velocity command.
    Move(Segment),
    /// Run this NLA (speech, preset interaction, manipulation).
    Nla(Action),
    /// `Stop and no action`.
    Stop,
}

/// Turns actions into velocity segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Planner {
    config: PlannerConfig,
}

impl Planner {
    /// A planner with validated settings: every speed and the forward factor
    /// must be finite and positive.
    pub fn new(config: PlannerConfig) -> Result<Planner> {
        let s = &config.speeds;
        for (field, value) in [
            ("speeds.forward", s.forward),
            ("speeds.backward", s.backward),
            ("speeds.lateral", s.lateral),
            ("speeds.yaw", s.yaw),
            ("speeds.pitch", s.pitch),
            ("speeds.height", s.height),
            ("forward_factor", config.forward_factor),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::InvalidConfig {
                    field,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(Planner { config })
    }

    /// The settings.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The velocity segments of the SLAs among `actions`, in order; NLAs and
    /// stops are skipped (see [`Planner::plan_steps`] to keep them).
    pub fn plan(&self, actions: &[Action]) -> Vec<Segment> {
        self.plan_steps(actions)
            .into_iter()
            .filter_map(|s| match s {
                PlanStep::Move(seg) => Some(seg),
                _ => None,
            })
            .collect()
    }

    /// The whole sequence as executable steps. Only adjacent motions merge.
    pub fn plan_steps(&self, actions: &[Action]) -> Vec<PlanStep> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < actions.len() {
            match &actions[i] {
                Action::Motion(m) => {
                    let next = actions.get(i + 1).and_then(Action::as_motion);
                    if let Some(seg) = next.and_then(|n| self.merge(*m, n)) {
                        out.push(PlanStep::Move(seg));
                        i += 2;
                        continue;
                    }
                    if let Some(seg) = self.segment(*m) {
                        out.push(PlanStep::Move(seg));
                    }
                }
                Action::Stop => out.push(PlanStep::Stop),
                other => out.push(PlanStep::Nla(other.clone())),
            }
            i += 1;
        }
        out
    }

    /// The segment of one motion on its own (`None` for a zero amount).
    pub fn segment(&self, m: Motion) -> Option<Segment> {
        let s = &self.config.speeds;
        let amount = m.signed_si();
        let (amount, speed) = match m.kind() {
            MotionKind::MoveForward => (amount * self.config.forward_factor, s.forward),
            MotionKind::MoveBackward => (amount, s.backward),
            _ => (amount, axis_speed(s, m.axis())),
        };
        if amount == 0.0 {
            return None;
        }
        let duration = amount.abs() / speed;
        let rate = amount.signum() * speed;
        let mut seg = Segment {
            duration,
            ..Segment::default()
        };
        match m.axis() {
            Axis::Yaw => seg.wz = rate,
            Axis::Pitch => seg.pitch_rate = rate,
            Axis::Forward => seg.vx = rate,
            Axis::Lateral => seg.vy = rate,
            Axis::Height => seg.vz = rate,
        }
        Some(seg)
    }

    /// In merged mode, a turn followed by a forward move as one arc.
    fn merge(&self, first: Motion, second: Motion) -> Option<Segment> {
        if self.config.mode != MotionMode::Merged
            || first.axis() != Axis::Yaw
            || second.kind() != MotionKind::MoveForward
        {
            return None;
        }
        let s = &self.config.speeds;
        let angle = first.signed_si();
        let distance = second.signed_si() * self.config.forward_factor;
        if angle == 0.0 || distance == 0.0 {
            return None;
        }
        let duration = (distance / s.forward).max(angle.abs() / s.yaw);
        Some(Segment {
            vx: distance / duration,
            wz: angle / duration,
            duration,
            ..Segment::default()
        })
    }
}

fn axis_speed(s: &Speeds, axis: Axis) -> f64 {
    match axis {
        Axis::Yaw => s.yaw,
        Axis::Pitch => s.pitch,
        Axis::Forward => s.forward,
        Axis::Lateral => s.lateral,
        Axis::Height => s.height,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str, mode: MotionMode, factor: f64) -> Vec<Segment> {
        let config = PlannerConfig {
            mode,
            forward_factor: factor,
            ..PlannerConfig::default()
        };
        Planner::new(config)
            .unwrap()
            .plan(&ego_action::parse(text).unwrap())
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn merged_turn_then_forward_is_one_arc() {
        let segs = plan(
            "Turn left 20.0 degrees; Move forward 0.60 meters",
            MotionMode::Merged,
            1.0,
        );
        assert_eq!(segs.len(), 1);
        let s = segs[0];
        assert!(close(s.duration, 1.2));
        assert!(close(s.vx * s.duration, 0.6));
        assert!(close(s.wz * s.duration, 20f64.to_radians()));
    }

    #[test]
    fn merged_long_turn_sets_the_duration() {
        let s = plan(
            "Turn right 90.0 degrees; Move forward 0.20 meters",
            MotionMode::Merged,
            1.0,
        )[0];
        assert!(close(s.duration, 2.0));
        assert!(close(s.wz * s.duration, -90f64.to_radians()));
        assert!(close(s.vx * s.duration, 0.2));
    }

    #[test]
    fn sequential_keeps_each_action() {
        let segs = plan(
            "Turn left 20.0 degrees; Move forward 0.60 meters",
            MotionMode::Sequential,
            1.0,
        );
        assert_eq!(segs.len(), 2);
        assert!(close(segs[0].wz * segs[0].duration, 20f64.to_radians()));
        assert!(close(segs[1].vx, 0.5) && close(segs[1].duration, 1.2));
    }

    #[test]
    fn forward_factor_scales_forward_only() {
        let segs = plan(
            "Move forward 1.00 meters; Move backward 1.00 meters",
            MotionMode::Merged,
            1.2,
        );
        assert!(close(segs[0].vx * segs[0].duration, 1.2));
        assert!(close(segs[1].vx * segs[1].duration, -1.0));
    }

    #[test]
    fn every_axis_has_its_sign() {
        let segs = plan(
            "Look up 10.0 degrees; Lower down 0.10 meters; Right sidewalk 0.30 meters; Turn right 5.0 degrees",
            MotionMode::Merged,
            1.0,
        );
        assert!(segs[0].pitch_rate > 0.0);
        assert!(segs[1].vz < 0.0);
        assert!(segs[2].vy < 0.0);
        assert!(segs[3].wz < 0.0);
    }

    #[test]
    fn nlas_and_stop_stay_in_steps() {
        let planner = Planner::new(PlannerConfig::default()).unwrap();
        let steps = planner.plan_steps(
            &ego_action::parse("Move forward 0.30 meters; Say hi to the boy; Stop and no action")
                .unwrap(),
        );
        assert_eq!(steps.len(), 3);
        assert!(matches!(steps[1], PlanStep::Nla(_)));
        assert_eq!(steps[2], PlanStep::Stop);
    }

    #[test]
    fn bad_config_names_the_field() {
        let mut config = PlannerConfig::default();
        config.speeds.lateral = 0.0;
        let err = Planner::new(config).unwrap_err().to_string();
        assert!(err.contains("speeds.lateral"), "{err}");
    }

    #[test]
    fn segments_serialize_with_the_contract_keys() {
        let s = Segment {
            vx: 0.5,
            duration: 1.0,
            ..Segment::default()
        };
        let v = serde_json::to_value(s).unwrap();
        for k in ["vx", "vy", "wz", "vz", "pitch_rate", "duration"] {
            assert!(v.get(k).is_some(), "{k}");
        }
    }
}

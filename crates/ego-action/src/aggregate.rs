//! Motion aggregation: sum per axis with opposite directions cancelling, then
//! drop negligible motions (the paper's 5 degrees and 0.1 metres).

use crate::action::Action;
use crate::motion::{Axis, Motion};

/// Magnitudes under which a summed motion is negligible.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Turning, degrees (paper: 5).
    pub yaw_deg: f64,
    /// Looking up/down, degrees (paper: 5).
    pub pitch_deg: f64,
    /// Forward/backward, metres (paper: 0.1).
    pub forward_m: f64,
    /// Sidewalk, metres (paper: 0.1).
    pub lateral_m: f64,
    /// Rise/lower, metres (paper: 0.1 for all translations).
    pub height_m: f64,
}

impl Default for Thresholds {
    fn default() -> Thresholds {
        Thresholds {
            yaw_deg: 5.0,
            pitch_deg: 5.0,
            forward_m: 0.1,
            lateral_m: 0.1,
            height_m: 0.1,
        }
    }
}

impl Thresholds {
    /// No motion is negligible.
    pub const NONE: Thresholds = Thresholds {
        yaw_deg: 0.0,
        pitch_deg: 0.0,
        forward_m: 0.0,
        lateral_m: 0.0,
        height_m: 0.0,
    };

    /// The threshold of one axis, in degrees or metres.
    pub fn of(&self, axis: Axis) -> f64 {
        match axis {
            Axis::Yaw => self.yaw_deg,
            Axis::Pitch => self.pitch_deg,
            Axis::Forward => self.forward_m,
            Axis::Lateral => self.lateral_m,
            Axis::Height => self.height_m,
        }
    }
}

/// A continuous motion along all five axes (degrees and metres), before
/// quantization: what the data builders read off camera poses.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotionDelta {
    amounts: [f64; 5],
}

fn index(axis: Axis) -> usize {
    match axis {
        Axis::Yaw => 0,
        Axis::Pitch => 1,
        Axis::Forward => 2,
        Axis::Lateral => 3,
        Axis::Height => 4,
    }
}

impl MotionDelta {
    /// Adds a signed amount along an axis.
    pub fn add(&mut self, axis: Axis, amount: f64) {
        self.amounts[index(axis)] += amount;
    }

    /// Adds a motion.
    pub fn add_motion(&mut self, motion: Motion) {
        self.add(motion.axis(), motion.signed());
    }

    /// The signed amount along an axis.
    pub fn get(&self, axis: Axis) -> f64 {
        self.amounts[index(axis)]
    }

    /// Whether nothing was added (or everything cancelled exactly).
    pub fn is_zero(&self) -> bool {
        self.amounts.iter().all(|a| *a == 0.0)
    }

    /// The motions that are not negligible, in axis order (turn, look, move,
    /// sidewalk, height). Non-finite amounts are dropped.
    pub fn to_motions(&self, thresholds: &Thresholds) -> Vec<Motion> {
        Axis::ALL
            .into_iter()
            .filter_map(|axis| {
                let v = self.get(axis);
                // A tiny tolerance so that 0.07 + 0.03 counts as 0.1.
                if v.abs() + 1e-9 < thresholds.of(axis) || v == 0.0 {
                    return None;
                }
                Motion::along(axis, v).filter(|m| m.magnitude() > 0.0)
            })
            .collect()
    }
}

/// Sums each run of consecutive motions per axis (opposite directions
/// cancel), drops the negligible sums, and keeps NLAs where they stand.
/// Within a run the sums come out in axis order: turn, look, move, sidewalk,
/// height.
pub fn aggregate(actions: &[Action], thresholds: &Thresholds) -> Vec<Action> {
    let mut out = Vec::with_capacity(actions.len());
    let mut run = MotionDelta::default();
    for a in actions {
        if let Action::Motion(m) = a {
            run.add_motion(*m);
        } else {
            out.extend(run.to_motions(thresholds).into_iter().map(Action::Motion));
            run = MotionDelta::default();
            out.push(a.clone());
        }
    }
    out.extend(run.to_motions(thresholds).into_iter().map(Action::Motion));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::print;
    use crate::parse::parse;

    fn agg(s: &str) -> String {
        print(&aggregate(&parse(s).unwrap(), &Thresholds::default()))
    }

    #[test]
    fn opposite_motions_cancel_before_the_threshold() {
        assert_eq!(
            agg("Turn left 30 degrees; Turn right 27 degrees; Move forward 0.5 m"),
            "Move forward 0.50 meters"
        );
        assert_eq!(
            agg("Turn left 30 degrees; Turn right 20 degrees"),
            "Turn left 10.0 degrees"
        );
        assert_eq!(agg("Move forward 0.3 m; Move backward 0.25 m"), "");
    }

    #[test]
    fn sums_per_axis_in_axis_order() {
        assert_eq!(
            agg(
                "Move forward 0.3 m; Turn left 10 degrees; Move forward 0.3 m; Turn left 10 degrees"
            ),
            "Turn left 20.0 degrees; Move forward 0.60 meters"
        );
    }

    #[test]
    fn threshold_is_inclusive() {
        assert_eq!(agg("Turn left 5 degrees"), "Turn left 5.0 degrees");
        assert_eq!(agg("Turn left 4.9 degrees"), "");
        assert_eq!(
            agg("Move forward 0.07 m; Move forward 0.03 m"),
            "Move forward 0.10 meters"
        );
        assert_eq!(agg("Move forward 0.09 m"), "");
    }

    #[test]
    fn nlas_split_runs() {
        assert_eq!(
            agg(
                "Turn left 3 degrees; Pick up the cup; Turn left 3 degrees; Turn left 3 degrees; Stop"
            ),
            "Pick up the cup; Turn left 6.0 degrees; Stop and no action"
        );
    }

    #[test]
    fn delta_from_continuous_values() {
        let mut d = MotionDelta::default();
        d.add(Axis::Yaw, 29.96);
        d.add(Axis::Forward, 1.004);
        d.add(Axis::Lateral, 0.05);
        let m: Vec<String> = d
            .to_motions(&Thresholds::default())
            .iter()
            .map(ToString::to_string)
            .collect();
        assert_eq!(m, ["Turn left 30.0 degrees", "Move forward 1.00 meters"]);
    }
}

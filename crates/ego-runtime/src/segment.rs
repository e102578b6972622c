//! Velocity segments: what the walking controller executes.

use serde::{Deserialize, Serialize};

/// A constant velocity command held for a duration, in the body frame.
///
/// Units: m/s for `vx` (forward), `vy` (left) and `vz` (body height rate),
/// rad/s for `wz` (yaw rate, positive turns left) and `pitch_rate` (positive
/// looks up), seconds for `duration`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Forward velocity, m/s.
    pub vx: f64,
    /// Lateral velocity (positive left), m/s.
    pub vy: f64,
    /// Yaw rate (positive left), rad/s.
    pub wz: f64,
    /// Body height rate (positive up), m/s.
    pub vz: f64,
    /// Head pitch rate (positive up), rad/s.
    pub pitch_rate: f64,
    /// How long the command is held, s.
    pub duration: f64,
}

impl Segment {
    /// A segment that holds still for `duration` seconds.
    pub fn idle(duration: f64) -> Segment {
        Segment {
            duration,
            ..Segment::default()
        }
    }

    /// Whether the segment commands any motion at all.
    pub fn is_still(&self) -> bool {
        self.duration <= 0.0
            || (self.vx == 0.0
                && self.vy == 0.0
                && self.wz == 0.0
                && self.vz == 0.0
                && self.pitch_rate == 0.0)
    }
}

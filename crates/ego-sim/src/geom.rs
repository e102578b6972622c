//! Small geometry helpers: vectors, angles, poses.

use serde::{Deserialize, Serialize};

/// An angle wrapped to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r -= t;
    }
    r
}

/// The agent's pose: where the body stands and where the head looks.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Body yaw, radians, counter-clockwise from +x, in (-π, π].
    pub yaw: f64,
    /// Head pitch, radians, positive up.
    #[serde(default)]
    pub pitch: f64,
    /// Body height offset, m (0 standing, down to -0.4 crouched).
    #[serde(default)]
    pub height: f64,
}

impl Pose {
    /// A standing pose looking level.
    pub fn new(x: f64, y: f64, yaw: f64) -> Pose {
        Pose {
            x,
            y,
            yaw: wrap_angle(yaw),
            pitch: 0.0,
            height: 0.0,
        }
    }
    /// Horizontal distance to a point.
    pub fn distance_to(&self, x: f64, y: f64) -> f64 {
        (x - self.x).hypot(y - self.y)
    }
    /// Bearing of a point relative to the heading, radians in (-π, π]
    /// (positive: to the left).
    pub fn bearing_to(&self, x: f64, y: f64) -> f64 {
        wrap_angle((y - self.y).atan2(x - self.x) - self.yaw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_stays_in_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(0.1) - 0.1).abs() < 1e-12);
    }
}

//! The one pose type, and the frames it is given in.
//!
//! Frames, all right-handed with z up and yaw counter-clockwise from +x:
//! - **world** (`pose_in_world`): the simulator's scene frame; episodes' start
//!   and goal poses and the metrics are in it.
//! - **odom** (`pose_in_odom`, [`Odometry`](crate::Odometry)): where a body
//!   believes it is. The simulated body knows its world pose exactly, so its
//!   odom frame is the world frame. The G1 body dead-reckons from the
//!   velocities it commanded (Unitree's high-level API reports no pose here):
//!   its odom frame is the body's pose when it was made (x forward, y left),
//!   it drifts with the walking controller's tracking error, and its yaw is
//!   wrapped like every yaw here.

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

/// A body's pose in some frame (the name of the value says which): where it
/// stands and where its head looks.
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

    /// This pose after holding body-frame velocities `vx` (forward), `vy`
    /// (left) and `wz` (yaw rate) for `dt` seconds, integrated at the start
    /// heading (one step of dead reckoning); yaw stays wrapped.
    #[must_use]
    pub fn advanced(self, vx: f64, vy: f64, wz: f64, dt: f64) -> Pose {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        Pose {
            x: self.x + (vx * c - vy * s) * dt,
            y: self.y + (vx * s + vy * c) * dt,
            yaw: wrap_angle(self.yaw + wz * dt),
            ..self
        }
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

    #[test]
    fn dead_reckoning_keeps_yaw_wrapped() {
        let mut p = Pose::default();
        for _ in 0..100 {
            p = p.advanced(0.0, 0.0, 1.0, 0.1); // 10 rad in all
        }
        assert!(p.yaw > -PI && p.yaw <= PI, "{}", p.yaw);
        assert!((p.yaw - wrap_angle(10.0)).abs() < 1e-9);
        let q = Pose::new(1.0, 2.0, PI / 2.0).advanced(1.0, 0.0, 0.0, 2.0);
        assert!((q.x - 1.0).abs() < 1e-12 && (q.y - 4.0).abs() < 1e-12);
    }
}

//! The G1 29-DoF joints the arm driver commands and their limits.
//!
//! Body motor indices as unitree_sdk2's G1 examples number them (left arm
//! 15–21, right arm 22–28, waist 12–14, the arm_sdk weight in slot 29); arm
//! limits from Unitree's G1 URDF (`g1_body29_hand14.urdf`), Dex3-1 limits
//! from the same URDF and unitree_sdk2's Dex3 example. Hand joints are in the
//! hand's motor order (thumb 0–2, then two fingers of two joints each);
//! fingers close toward negative angles on the left hand and positive on the
//! right.

use crate::hg::Side;

/// The left arm's body motors: shoulder pitch, roll, yaw, elbow, wrist roll, pitch, yaw.
pub(crate) const LEFT_ARM: [usize; 7] = [15, 16, 17, 18, 19, 20, 21];
/// The right arm's body motors, in the same joint order.
pub(crate) const RIGHT_ARM: [usize; 7] = [22, 23, 24, 25, 26, 27, 28];
/// The waist (yaw, roll, pitch): held where it is while the arms are driven.
pub(crate) const WAIST: [usize; 3] = [12, 13, 14];
/// The slot whose `q` is arm_sdk's blend weight (0: walking controller, 1: arm_sdk).
pub(crate) const ARM_SDK_WEIGHT: usize = 29;
/// Motors per Dex3-1 hand.
pub(crate) const HAND_MOTORS: usize = 7;

/// Joint names, for messages.
pub(crate) const ARM_JOINTS: [&str; 7] = [
    "shoulder_pitch",
    "shoulder_roll",
    "shoulder_yaw",
    "elbow",
    "wrist_roll",
    "wrist_pitch",
    "wrist_yaw",
];

/// (lower, upper) in rad per arm joint.
#[allow(
    clippy::approx_constant,
    reason = "the URDF's limits as written there, to 4 decimals"
)]
pub(crate) fn arm_limits(side: Side) -> [(f64, f64); 7] {
    let roll = match side {
        Side::Left => (-1.5882, 2.2515),
        Side::Right => (-2.2515, 1.5882),
    };
    [
        (-3.0892, 2.6704),
        roll,
        (-2.618, 2.618),
        (-1.0472, 2.0944),
        (-1.9722, 1.9722),
        (-1.6144, 1.6144),
        (-1.6144, 1.6144),
    ]
}

/// (lower, upper) in rad per Dex3-1 motor.
#[allow(
    clippy::approx_constant,
    reason = "the URDF's limits as written there, to 4 decimals"
)]
pub(crate) fn hand_limits(side: Side) -> [(f64, f64); HAND_MOTORS] {
    match side {
        Side::Left => [
            (-1.0472, 1.0472),
            (-0.7243, 1.0472),
            (0.0, 1.7453),
            (-1.5708, 0.0),
            (-1.7453, 0.0),
            (-1.5708, 0.0),
            (-1.7453, 0.0),
        ],
        Side::Right => [
            (-1.0472, 1.0472),
            (-1.0472, 0.7243),
            (-1.7453, 0.0),
            (0.0, 1.5708),
            (0.0, 1.7453),
            (0.0, 1.5708),
            (0.0, 1.7453),
        ],
    }
}

/// The body motors of one arm.
pub(crate) fn arm_motors(side: Side) -> [usize; 7] {
    match side {
        Side::Left => LEFT_ARM,
        Side::Right => RIGHT_ARM,
    }
}

/// Dex3 `mode` byte for motor `id`: `id | status << 4 | timeout << 7`, status 1
/// (enabled) and no timeout, as Unitree's teleoperation code sends.
pub(crate) fn dex3_mode(id: usize) -> u8 {
    debug_assert!(id < HAND_MOTORS);
    (id as u8 & 0x0F) | (0x01 << 4)
}

/// Moves `from` toward `to` so that no joint moves more than `max_step`,
/// scaling every joint's step by the same factor (the direction is kept, as
/// Unitree's arm controller limits its targets).
pub(crate) fn rate_limited(from: &[f64], to: &[f64], max_step: f64) -> Vec<f64> {
    let largest = from
        .iter()
        .zip(to)
        .map(|(a, b)| (b - a).abs())
        .fold(0.0, f64::max);
    let scale = if largest > max_step {
        max_step / largest
    } else {
        1.0
    };
    from.iter()
        .zip(to)
        .map(|(a, b)| a + (b - a) * scale)
        .collect()
}

/// Each value clamped into its (lower, upper).
pub(crate) fn clamped(values: &[f64], limits: &[(f64, f64)]) -> Vec<f64> {
    values
        .iter()
        .zip(limits)
        .map(|(v, (lo, hi))| v.clamp(*lo, *hi))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limit_keeps_the_direction_and_the_bound() {
        let next = rate_limited(&[0.0, 0.0, 1.0], &[1.0, -0.5, 1.0], 0.1);
        assert!((next[0] - 0.1).abs() < 1e-12);
        assert!((next[1] + 0.05).abs() < 1e-12);
        assert!((next[2] - 1.0).abs() < 1e-12);
        assert_eq!(rate_limited(&[0.0], &[0.05], 0.1), vec![0.05]);
    }

    #[test]
    fn limits_are_ordered_and_mirrored() {
        for side in Side::BOTH {
            for (lo, hi) in arm_limits(side).into_iter().chain(hand_limits(side)) {
                assert!(lo < hi);
            }
        }
        let (l, r) = (hand_limits(Side::Left), hand_limits(Side::Right));
        for i in 0..HAND_MOTORS {
            if i != 0 {
                assert_eq!(l[i], (-r[i].1, -r[i].0), "motor {i} mirrored");
            }
        }
        assert_eq!(
            clamped(&[5.0, -5.0], &[(-1.0, 1.0), (0.0, 2.0)]),
            vec![1.0, 0.0]
        );
        assert_eq!(dex3_mode(0), 0x10);
        assert_eq!(dex3_mode(6), 0x16);
    }
}

//! The safety layer, always on: per-axis velocity clamps, acceleration
//! limits, a maximum command duration, and the watchdog period.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_range};
use crate::segment::Segment;

/// Limits every command obeys before it reaches a body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyLimits {
    /// Largest forward or backward speed, m/s.
    pub max_vx: f64,
    /// Largest lateral speed, m/s.
    pub max_vy: f64,
    /// Largest yaw rate, rad/s.
    pub max_wz: f64,
    /// Largest body-height rate, m/s.
    pub max_vz: f64,
    /// Largest head pitch rate, rad/s.
    pub max_pitch_rate: f64,
    /// Largest change of forward/lateral speed, m/s².
    pub max_accel: f64,
    /// Largest change of yaw rate, rad/s².
    pub max_yaw_accel: f64,
    /// Longest single command sent to a body, seconds: plans are cut into
    /// commands of at most this long, so each is a fresh command.
    pub max_command_s: f64,
    /// The watchdog stops the body when no fresh command arrives within this
    /// period while a plan runs, seconds.
    pub watchdog_s: f64,
}

impl Default for SafetyLimits {
    fn default() -> SafetyLimits {
        SafetyLimits {
            max_vx: 1.0,
            max_vy: 0.6,
            max_wz: 1.5,
            max_vz: 0.3,
            max_pitch_rate: 2.0,
            max_accel: 2.0,
            max_yaw_accel: 6.0,
            max_command_s: 0.1,
            watchdog_s: 0.5,
        }
    }
}

impl SafetyLimits {
    /// Checks that every limit is finite and in its range (speeds 0.01..=10
    /// m/s or rad/s, accelerations 0.01..=100, commands 0.005..=1 s, the
    /// watchdog 0.01..=10 s), and that commands are shorter than the watchdog
    /// period.
    pub fn validate(&self) -> Result<()> {
        for (field, value, min, max) in [
            ("max_vx", self.max_vx, 0.01, 10.0),
            ("max_vy", self.max_vy, 0.01, 10.0),
            ("max_wz", self.max_wz, 0.01, 10.0),
            ("max_vz", self.max_vz, 0.01, 10.0),
            ("max_pitch_rate", self.max_pitch_rate, 0.01, 10.0),
            ("max_accel", self.max_accel, 0.01, 100.0),
            ("max_yaw_accel", self.max_yaw_accel, 0.01, 100.0),
            ("max_command_s", self.max_command_s, 0.005, 1.0),
            ("watchdog_s", self.watchdog_s, 0.01, 10.0),
        ] {
            check_range(field, value, min, max)?;
        }
        if self.max_command_s >= self.watchdog_s {
            return Err(Error::InvalidLimit {
                field: "max_command_s (must be below watchdog_s)",
                value: self.max_command_s,
            });
        }
        Ok(())
    }

    /// The segment with its velocity scaled down uniformly so that every axis
    /// is within its limit, and its duration stretched so the displacement is
    /// unchanged (the path keeps its shape). Non-finite fields become a still
    /// segment of zero duration.
    pub fn clamp(&self, s: &Segment) -> Segment {
        let fields = [s.vx, s.vy, s.wz, s.vz, s.pitch_rate, s.duration];
        if fields.iter().any(|v| !v.is_finite()) || s.duration <= 0.0 {
            return Segment::idle(0.0);
        }
        let mut factor: f64 = 1.0;
        for (v, limit) in [
            (s.vx, self.max_vx),
            (s.vy, self.max_vy),
            (s.wz, self.max_wz),
            (s.vz, self.max_vz),
            (s.pitch_rate, self.max_pitch_rate),
        ] {
            if v.abs() > limit {
                factor = factor.min(limit / v.abs());
            }
        }
        Segment {
            vx: s.vx * factor,
            vy: s.vy * factor,
            wz: s.wz * factor,
            vz: s.vz * factor,
            pitch_rate: s.pitch_rate * factor,
            duration: s.duration / factor,
        }
    }
}

/// The commands that hold `target` (already clamped) under the acceleration
/// limits with exactly its displacement: a trapezoid of `max_command_s` ticks
/// from rest to rest, scaled down uniformly so that the commanded velocity
/// integrates to `target`'s velocity × duration on every axis, then one
/// command at rest. Every axis keeps its ratio, so an arc stays an arc; each
/// command changes the velocity by at most the acceleration limits over its
/// own duration. Height and head pitch are position-controlled joints and
/// are not ramped.
pub fn profile(target: &Segment, limits: &SafetyLimits) -> Vec<Segment> {
    let dt = limits.max_command_s;
    let total = target.duration;
    if !(total.is_finite() && total > 0.0) || target.is_still() {
        return Vec::new();
    }
    // Largest change of the speed fraction u in one tick.
    let mut step = f64::INFINITY;
    for (v, accel) in [
        (target.vx, limits.max_accel),
        (target.vy, limits.max_accel),
        (target.wz, limits.max_yaw_accel),
    ] {
        if v != 0.0 {
            step = step.min(accel * dt / v.abs());
        }
    }
    // Full-speed seconds of `n` ticks of the unscaled trapezoid.
    let shape = |k: usize, n: usize| (step * k as f64).min(step * (n + 1 - k) as f64).min(1.0);
    let covered = |n: usize| dt * (1..=n).map(|k| shape(k, n)).sum::<f64>();
    let ramp_ticks = if step.is_finite() {
        (1.0 / step).ceil() as usize
    } else {
        0
    };
    let mut hi = (total / dt).ceil() as usize + 2 * ramp_ticks + 2;
    while covered(hi) < total {
        hi *= 2;
    }
    let mut lo = 1;
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if covered(mid) >= total {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    let n = lo;
    let scale = total / covered(n);
    let mut out: Vec<Segment> = (1..=n)
        .map(|k| {
            let u = shape(k, n) * scale;
            Segment {
                vx: target.vx * u,
                vy: target.vy * u,
                wz: target.wz * u,
                vz: target.vz * u,
                pitch_rate: target.pitch_rate * u,
                duration: dt,
            }
        })
        .collect();
    out.push(Segment::idle(dt));
    out
}

/// Limits how fast the commanded velocity changes: each command moves from
/// the previous one toward the target by at most the acceleration limits over
/// its duration, scaling the whole change uniformly so an arc stays an arc.
#[derive(Debug, Clone, Copy, Default)]
pub struct Ramp {
    last: Segment,
}

impl Ramp {
    /// The velocity last commanded.
    pub fn last(&self) -> Segment {
        self.last
    }

    /// Records `s` as the velocity last commanded.
    pub fn set_last(&mut self, s: Segment) {
        self.last = s;
    }

    /// Forgets the last command (after a stop, the body is still).
    pub fn reset(&mut self) {
        self.last = Segment::default();
    }

    /// The command to send for `dt` seconds toward `target`'s velocity.
    pub fn toward(&mut self, target: &Segment, dt: f64, limits: &SafetyLimits) -> Segment {
        let d = [
            target.vx - self.last.vx,
            target.vy - self.last.vy,
            target.wz - self.last.wz,
            target.vz - self.last.vz,
            target.pitch_rate - self.last.pitch_rate,
        ];
        let caps = [
            limits.max_accel * dt,
            limits.max_accel * dt,
            limits.max_yaw_accel * dt,
            // Height and head pitch are position-controlled joints: no ramp.
            f64::INFINITY,
            f64::INFINITY,
        ];
        let mut factor: f64 = 1.0;
        for (delta, cap) in d.iter().zip(caps) {
            if delta.abs() > cap {
                factor = factor.min(cap / delta.abs());
            }
        }
        let next = Segment {
            vx: self.last.vx + d[0] * factor,
            vy: self.last.vy + d[1] * factor,
            wz: self.last.wz + d[2] * factor,
            vz: self.last.vz + d[3] * factor,
            pitch_rate: self.last.pitch_rate + d[4] * factor,
            duration: dt,
        };
        self.last = next;
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(vx: f64, wz: f64, duration: f64) -> Segment {
        Segment {
            vx,
            wz,
            duration,
            ..Segment::default()
        }
    }

    #[test]
    fn clamp_keeps_displacement_and_shape() {
        let l = SafetyLimits {
            max_vx: 0.3,
            max_wz: 0.3,
            ..SafetyLimits::default()
        };
        let c = l.clamp(&seg(0.6, 0.2, 2.0));
        assert!((c.vx - 0.3).abs() < 1e-12);
        assert!((c.wz - 0.1).abs() < 1e-12);
        assert!((c.vx * c.duration - 1.2).abs() < 1e-12);
        assert!((c.wz * c.duration - 0.4).abs() < 1e-12);
    }

    #[test]
    fn clamp_rejects_non_finite() {
        let l = SafetyLimits::default();
        assert!(l.clamp(&seg(f64::NAN, 0.0, 1.0)).is_still());
        assert!(l.clamp(&seg(0.5, 0.0, f64::INFINITY)).is_still());
        assert!(l.clamp(&seg(0.5, 0.0, -1.0)).is_still());
    }

    #[test]
    fn ramp_limits_acceleration_uniformly() {
        let l = SafetyLimits {
            max_accel: 1.0,
            max_yaw_accel: 10.0,
            ..SafetyLimits::default()
        };
        let mut r = Ramp::default();
        let first = r.toward(&seg(0.5, 0.5, 1.0), 0.1, &l);
        assert!((first.vx - 0.1).abs() < 1e-12);
        assert!(
            (first.wz - 0.1).abs() < 1e-12,
            "the arc keeps its curvature"
        );
        for _ in 0..10 {
            r.toward(&seg(0.5, 0.5, 1.0), 0.1, &l);
        }
        assert!((r.last().vx - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_profile_keeps_the_displacement_exactly_within_the_limits() {
        let l = SafetyLimits::default();
        for target in [
            seg(0.5, 0.0, 2.0),
            seg(0.3, -0.4, 1.37),
            seg(0.0, 0.785, 2.0),
            seg(0.5, 0.0, 0.05),
        ] {
            let cmds = profile(&target, &l);
            let moved: f64 = cmds.iter().map(|c| c.vx * c.duration).sum();
            let turned: f64 = cmds.iter().map(|c| c.wz * c.duration).sum();
            assert!(
                (moved - target.vx * target.duration).abs() < 1e-9,
                "{moved}"
            );
            assert!(
                (turned - target.wz * target.duration).abs() < 1e-9,
                "{turned}"
            );
            let mut prev = Segment::default();
            for c in &cmds {
                assert!(c.duration <= l.max_command_s + 1e-12);
                assert!((c.vx - prev.vx).abs() <= l.max_accel * c.duration + 1e-9);
                assert!((c.wz - prev.wz).abs() <= l.max_yaw_accel * c.duration + 1e-9);
                assert!(c.vx.abs() <= target.vx.abs() + 1e-12);
                if c.vx != 0.0 {
                    assert!(
                        (c.wz / c.vx - target.wz / target.vx).abs() < 1e-9,
                        "an arc stays an arc"
                    );
                }
                prev = *c;
            }
            assert!(cmds.last().unwrap().is_still() || is_rest(cmds.last().unwrap()));
        }
        assert!(profile(&Segment::idle(1.0), &l).is_empty());
    }

    fn is_rest(s: &Segment) -> bool {
        s.vx == 0.0 && s.vy == 0.0 && s.wz == 0.0 && s.vz == 0.0 && s.pitch_rate == 0.0
    }

    #[test]
    fn validate_names_the_field() {
        let e = SafetyLimits {
            max_vy: -1.0,
            ..SafetyLimits::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("max_vy"), "{e}");
        assert!(
            SafetyLimits {
                max_command_s: 1.0,
                watchdog_s: 0.5,
                ..SafetyLimits::default()
            }
            .validate()
            .is_err()
        );
        assert!(SafetyLimits::default().validate().is_ok());
    }
}

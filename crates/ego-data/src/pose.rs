//! Camera trajectories: TUM and KITTI pose files, and the motion between two
//! camera poses in the body terms of the action language.
//!
//! Poses are camera-to-world with `OpenCV` camera axes (x right, y down, z
//! forward). Two ways to read the motion between poses `a` and `b`:
//!
//! - [`MotionFrame::Camera`]: in camera `a`'s own axes. Forward is `t_z`, left
//!   is `−t_x`, up is `−t_y` of `b`'s centre seen from `a`; the yaw (turn left
//!   positive) and pitch (look up positive) are those of `b`'s optical axis
//!   seen from `a`: `yaw = atan2(−f_x, f_z)`, `pitch = atan2(−f_y, √(f_x²+f_z²))`.
//!   Exact for a level camera; a pitched head leaks forward motion into "up".
//! - [`MotionFrame::Gravity`]: in a gravity-aligned body frame. "Down" is the
//!   mean of the cameras' y axes in world coordinates (a hand-held or
//!   head-mounted camera is on average upright), normalised. The body's
//!   forward is the camera's optical axis projected on the horizontal plane;
//!   yaw is the change of that heading about "up", pitch the change of the
//!   optical axis's elevation, and the translation is split into horizontal
//!   forward/left (in `a`'s heading) and vertical up.

use std::path::Path;

use ego_action::{Axis, MotionDelta};

use crate::error::{Error, Result};

/// A 3-vector.
pub type Vec3 = [f64; 3];

/// A camera-to-world pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Seconds.
    pub t: f64,
    /// Rotation, row-major; its columns are the camera axes in world coordinates.
    pub r: [[f64; 3]; 3],
    /// The camera centre in world coordinates.
    pub c: Vec3,
}

/// How the motion between two poses is read (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MotionFrame {
    /// In the earlier camera's axes.
    #[default]
    Camera,
    /// Gravity-aligned, "down" from the mean camera y axis.
    Gravity,
}

impl std::str::FromStr for MotionFrame {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "camera" => Ok(Self::Camera),
            "gravity" => Ok(Self::Gravity),
            other => Err(Error::Option(format!(
                "unknown motion frame `{other}` (expected camera or gravity)"
            ))),
        }
    }
}

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn scale(a: Vec3, k: f64) -> Vec3 {
    [a[0] * k, a[1] * k, a[2] * k]
}
fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

impl CameraPose {
    /// Camera axis `i` (0 x right, 1 y down, 2 z forward) in world coordinates.
    pub fn axis(&self, i: usize) -> Vec3 {
        [self.r[0][i], self.r[1][i], self.r[2][i]]
    }

    /// A world vector in this camera's axes (`Rᵀ v`).
    fn local(&self, v: Vec3) -> Vec3 {
        [
            dot(self.axis(0), v),
            dot(self.axis(1), v),
            dot(self.axis(2), v),
        ]
    }

    /// From a TUM line's translation and unit quaternion (x, y, z, w).
    pub fn from_quaternion(t: f64, c: Vec3, q: [f64; 4]) -> Option<CameraPose> {
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if !(n.is_finite() && n > 1e-9) {
            return None;
        }
        let [x, y, z, w] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
            ],
            [
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
            ],
            [
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        Some(CameraPose { t, r, c })
    }
}

/// The estimated world "down": the normalised mean of the cameras' y axes.
pub fn mean_down(poses: &[CameraPose]) -> Vec3 {
    let mut d = [0.0; 3];
    for p in poses {
        let y = p.axis(1);
        d = [d[0] + y[0], d[1] + y[1], d[2] + y[2]];
    }
    let n = norm(d);
    if n > 1e-9 {
        scale(d, 1.0 / n)
    } else {
        [0.0, 1.0, 0.0]
    }
}

/// The motion from `a` to `b` (degrees and metres) in the given frame;
/// `down` is used by [`MotionFrame::Gravity`] only.
pub fn motion_between(
    a: &CameraPose,
    b: &CameraPose,
    frame: MotionFrame,
    down: Vec3,
) -> MotionDelta {
    let mut d = MotionDelta::default();
    let dc = sub(b.c, a.c);
    match frame {
        MotionFrame::Camera => {
            let t = a.local(dc);
            let f = a.local(b.axis(2));
            d.add(Axis::Yaw, (-f[0]).atan2(f[2]).to_degrees());
            d.add(Axis::Pitch, (-f[1]).atan2(f[0].hypot(f[2])).to_degrees());
            d.add(Axis::Forward, t[2]);
            d.add(Axis::Lateral, -t[0]);
            d.add(Axis::Height, -t[1]);
        }
        MotionFrame::Gravity => {
            let up = scale(down, -1.0);
            let horizontal = |v: Vec3| {
                let h = sub(v, scale(up, dot(v, up)));
                let n = norm(h);
                if n > 1e-9 {
                    Some(scale(h, 1.0 / n))
                } else {
                    None
                }
            };
            let elevation = |v: Vec3| dot(v, up).clamp(-1.0, 1.0).asin();
            let (fa, fb) = (a.axis(2), b.axis(2));
            // Looking straight up or down has no heading: fall back to the camera's up axis.
            let ha = horizontal(fa).or_else(|| horizontal(scale(a.axis(1), -1.0)));
            let hb = horizontal(fb).or_else(|| horizontal(scale(b.axis(1), -1.0)));
            if let (Some(ha), Some(hb)) = (ha, hb) {
                let left = cross(up, ha);
                d.add(Axis::Yaw, dot(hb, left).atan2(dot(hb, ha)).to_degrees());
                d.add(Axis::Forward, dot(dc, ha));
                d.add(Axis::Lateral, dot(dc, left));
            }
            d.add(Axis::Pitch, (elevation(fb) - elevation(fa)).to_degrees());
            d.add(Axis::Height, dot(dc, up));
        }
    }
    d
}

/// Adds `b` to `a` per axis.
pub fn add_delta(a: &mut MotionDelta, b: &MotionDelta) {
    for axis in Axis::ALL {
        a.add(axis, b.get(axis));
    }
}

/// The format of a pose file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseFormat {
    /// `timestamp tx ty tz qx qy qz qw` per line, `#` comments. Time stamps
    /// are seconds; a file of nanoseconds is recognised and converted (see
    /// [`parse_trajectory`]).
    Tum,
    /// 12 numbers per line, the row-major 3×4 `[R | t]`; time is `line / fps`.
    Kitti {
        /// Frames per second.
        fps: f64,
    },
}

/// Reads a TUM or KITTI trajectory. Errors name the file and line.
pub fn read_trajectory(path: &Path, format: PoseFormat) -> Result<Vec<CameraPose>> {
    let text = crate::files::read_text(path)?;
    parse_trajectory(&text, path, format)
}

/// Integer TUM time stamps from this value up are nanoseconds: as seconds
/// they would be past the year 30000; as nanoseconds, 1e12 is 16.7 minutes.
pub const TUM_NANOSECONDS_FROM: i64 = 1_000_000_000_000;

/// Integer TUM time stamps whose median step is at least this are
/// nanoseconds (a step of 11.6 days between poses, read as seconds; one
/// millisecond, read as nanoseconds).
pub const TUM_NANOSECOND_STEP: i64 = 1_000_000;

/// Integer TUM time stamps whose median step is from this up to
/// [`TUM_NANOSECOND_STEP`] are refused: as seconds a pose every 10 s or more (no
/// trajectory a builder can label), so milliseconds or microseconds from the
/// recording's start (33 or 33,333 at 30 Hz).
pub const TUM_AMBIGUOUS_STEP: i64 = 10;

/// The earliest nanosecond time stamp since the Unix epoch (1e17 ns: 1973);
/// integer stamps from [`TUM_NANOSECONDS_FROM`] up to this are refused as
/// ambiguous (milliseconds or microseconds since the epoch).
const NANOSECONDS_SINCE_EPOCH_FROM: i64 = 100_000_000_000_000_000;

/// What unit a TUM file's time stamps are in.
enum TumUnit {
    Seconds,
    Nanoseconds,
}

/// The unit of a TUM file's time stamps, from their text (`stamps`: the
/// integer value of each one written as a plain integer, `None` otherwise).
fn tum_unit(stamps: &[Option<i64>], path: &Path, first_line: usize) -> Result<TumUnit> {
    let Some(ints) = stamps.iter().copied().collect::<Option<Vec<i64>>>() else {
        return Ok(TumUnit::Seconds);
    };
    let Some(&first) = ints.first() else {
        return Ok(TumUnit::Seconds);
    };
    let mut steps: Vec<i128> = ints
        .windows(2)
        .map(|w| i128::from(w[1]) - i128::from(w[0]))
        .collect();
    steps.sort_unstable();
    let median_step = steps.get(steps.len() / 2).copied();
    let magnitude = first.unsigned_abs();
    let large = magnitude >= TUM_NANOSECONDS_FROM.unsigned_abs();
    if large && magnitude < NANOSECONDS_SINCE_EPOCH_FROM.unsigned_abs() {
        return Err(Error::line(
            path,
            first_line,
            format!(
                "time stamp {first} is neither seconds (past the year 30000) nor nanoseconds since 1970 \
                 (before 1973): milliseconds or microseconds? TUM time stamps are seconds; convert the file"
            ),
        ));
    }
    if large || median_step.is_some_and(|m| m >= i128::from(TUM_NANOSECOND_STEP)) {
        return Ok(TumUnit::Nanoseconds);
    }
    if let Some(m) = median_step.filter(|&m| m >= i128::from(TUM_AMBIGUOUS_STEP)) {
        return Err(Error::line(
            path,
            first_line,
            format!(
                "time stamps are integers {m} apart (the median step): as seconds a pose every \
                 {m} s, so milliseconds or microseconds? TUM time stamps are seconds; convert the file"
            ),
        ));
    }
    Ok(TumUnit::Seconds)
}

/// Seconds of an integer nanosecond count, split so the fraction keeps its digits.
fn seconds_of_nanos(ns: i64) -> f64 {
    let (s, frac) = (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000));
    s as f64 + frac as f64 * 1e-9
}

/// Parses trajectory text (`path` only names it in errors).
///
/// TUM time stamps are seconds (`1311868164.363181`). A file whose stamps are
/// all written as plain integers is read as nanoseconds (the ROS and `EuRoC`
/// habit: `1311868164363181000`) when the first is at least
/// [`TUM_NANOSECONDS_FROM`] (1e12) or their median step is at least
/// [`TUM_NANOSECOND_STEP`] (1e6); integer stamps from 1e12 to 1e17 are
/// refused as ambiguous (milliseconds or microseconds since 1970), and so are
/// integer stamps whose median step is from [`TUM_AMBIGUOUS_STEP`] (10) to 1e6
/// (milliseconds or microseconds from the recording's start).
pub fn parse_trajectory(text: &str, path: &Path, format: PoseFormat) -> Result<Vec<CameraPose>> {
    let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut stamps: Vec<Option<i64>> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |m: String| Error::line(path, i + 1, m);
        let nums = (line.split_whitespace().enumerate())
            .map(|(k, w)| {
                w.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(format!("field {} `{w}` is not a finite number", k + 1)))
            })
            .collect::<Result<Vec<f64>>>()?;
        match format {
            PoseFormat::Tum if nums.len() != 8 => {
                return Err(err(format!(
                    "a TUM pose line has 8 numbers (timestamp tx ty tz qx qy qz qw), found {}",
                    nums.len()
                )));
            }
            PoseFormat::Kitti { .. } if nums.len() != 12 => {
                return Err(err(format!(
                    "a KITTI pose line has 12 numbers (row-major 3x4 [R|t]), found {}",
                    nums.len()
                )));
            }
            _ => {}
        }
        let stamp = line.split_whitespace().next().unwrap_or_default();
        stamps.push(stamp.parse::<i64>().ok());
        rows.push((i + 1, nums));
    }
    let first_line = rows.first().map_or(0, |(l, _)| *l);
    let nanos = matches!(format, PoseFormat::Tum)
        && matches!(tum_unit(&stamps, path, first_line)?, TumUnit::Nanoseconds);
    let mut out: Vec<CameraPose> = Vec::with_capacity(rows.len());
    let mut repeated = 0usize;
    for ((line, nums), stamp) in rows.iter().zip(&stamps) {
        let err = |m: String| Error::line(path, *line, m);
        let pose = match format {
            PoseFormat::Tum => {
                let t = match stamp {
                    Some(ns) if nanos => seconds_of_nanos(*ns),
                    _ => nums[0],
                };
                CameraPose::from_quaternion(
                    t,
                    [nums[1], nums[2], nums[3]],
                    [nums[4], nums[5], nums[6], nums[7]],
                )
                .ok_or_else(|| err("the quaternion has zero length".into()))?
            }
            PoseFormat::Kitti { fps } => {
                let r = [
                    [nums[0], nums[1], nums[2]],
                    [nums[4], nums[5], nums[6]],
                    [nums[8], nums[9], nums[10]],
                ];
                CameraPose {
                    t: out.len() as f64 / fps,
                    r,
                    c: [nums[3], nums[7], nums[11]],
                }
            }
        };
        // A repeated stamp (motion capture writes them at its 0.1 ms resolution) is the
        // same instant: the first line's pose stands.
        if out
            .last()
            .is_some_and(|prev: &CameraPose| pose.t.to_bits() == prev.t.to_bits())
        {
            repeated += 1;
            continue;
        }
        if let Some(prev) = out.last()
            && pose.t < prev.t
        {
            let unit = if nanos {
                " (read as nanoseconds, in seconds)"
            } else {
                ""
            };
            return Err(err(format!(
                "timestamp {} is before the previous one ({}){unit}",
                pose.t, prev.t
            )));
        }
        out.push(pose);
    }
    if repeated > 0 {
        tracing::info!(
            "{}: {repeated} repeated time stamps, the first pose of each kept",
            path.display()
        );
    }
    if out.is_empty() {
        return Err(Error::input(path, "the trajectory holds no pose"));
    }
    Ok(out)
}

/// Line numbers (from 1) of the data lines of a trajectory text, in order.
pub(crate) fn data_lines(text: &str) -> Vec<usize> {
    (text.lines().enumerate())
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim().starts_with('#'))
        .map(|(i, _)| i + 1)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ego_action::Thresholds;

    fn yaw_pose(t: f64, yaw_left_deg: f64, c: Vec3) -> CameraPose {
        // OpenCV camera in a y-down world: turning left is a rotation about −y.
        let a = yaw_left_deg.to_radians();
        let (s, co) = a.sin_cos();
        // columns: x right, y down, z forward
        let x = [co, 0.0, s];
        let z = [-s, 0.0, co];
        let y = [0.0, 1.0, 0.0];
        let r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
        CameraPose { t, r, c }
    }

    fn text(d: &MotionDelta) -> String {
        let m: Vec<String> = d
            .to_motions(&Thresholds::NONE)
            .iter()
            .map(ToString::to_string)
            .collect();
        m.join("; ")
    }

    #[test]
    fn camera_and_gravity_frames_agree_on_a_level_camera() {
        let a = yaw_pose(0.0, 0.0, [0.0, 0.0, 0.0]);
        let b = yaw_pose(1.0, 30.0, [0.0, 0.0, 0.0]);
        let c = yaw_pose(2.0, 30.0, [-0.5, 0.0, 0.866_025_403_784_438_6]);
        for frame in [MotionFrame::Camera, MotionFrame::Gravity] {
            let down = mean_down(&[a, b, c]);
            assert_eq!(
                text(&motion_between(&a, &b, frame, down)),
                "Turn left 30.0 degrees"
            );
            assert_eq!(
                text(&motion_between(&b, &c, frame, down)),
                "Move forward 1.00 meters"
            );
        }
    }

    #[test]
    fn gravity_frame_ignores_head_pitch_in_forward_motion() {
        // camera pitched down 30 degrees, walking 1 m along world +z
        let p = (-30f64).to_radians();
        let (s, co) = p.sin_cos();
        // forward axis tilted down (y is down): z = (0, -sin p, cos p)
        let z = [0.0, -s, co];
        let y = [0.0, co, s];
        let x = [1.0, 0.0, 0.0];
        let r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
        let a = CameraPose {
            t: 0.0,
            r,
            c: [0.0; 3],
        };
        let b = CameraPose {
            t: 1.0,
            r,
            c: [0.0, 0.0, 1.0],
        };
        let cam = motion_between(&a, &b, MotionFrame::Camera, [0.0, 1.0, 0.0]);
        assert!((cam.get(Axis::Forward) - co).abs() < 1e-9);
        let g = motion_between(&a, &b, MotionFrame::Gravity, [0.0, 1.0, 0.0]);
        assert!((g.get(Axis::Forward) - 1.0).abs() < 1e-9, "{g:?}");
        assert!(g.get(Axis::Height).abs() < 1e-9);
    }

    #[test]
    fn quaternion_of_a_left_turn() {
        // rotation about camera −y by 30°: q = (0, −sin 15°, 0, cos 15°)
        let h = 15f64.to_radians();
        let q = CameraPose::from_quaternion(0.0, [0.0; 3], [0.0, -h.sin(), 0.0, h.cos()]).unwrap();
        let a = yaw_pose(0.0, 0.0, [0.0; 3]);
        let d = motion_between(&a, &q, MotionFrame::Camera, [0.0, 1.0, 0.0]);
        assert_eq!(text(&d), "Turn left 30.0 degrees");
    }
}

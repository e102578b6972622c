//! `--frames-list`: frames recorded at their own rate with their own time stamps (TUM's
//! `rgb.txt`, one `timestamp filename` a line, names relative to the list's folder), each
//! matched to the camera pose at its time.
//!
//! A frame takes the pose interpolated between the poses before and after it (linear in
//! position, spherical-linear in rotation) when both are within `max_time_diff` (0.02 s
//! by default, as TUM's own association tool), else the nearest pose within the limit.
//! A frame with no pose that close is left out and counted: outside the trajectory's
//! time span, inside a tracking gap, or in a shorter dropout of the poses. When as many
//! frames inside the trajectory lack a pose as have one, the clocks or the rates do
//! not match, and the build stops with the first such frame and its nearest pose.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::pose::CameraPose;

/// `--max-time-diff`'s default, seconds (TUM's `associate.py`).
pub const DEFAULT_MAX_TIME_DIFF: f64 = 0.02;

/// One frame of a list.
#[derive(Debug, Clone, PartialEq)]
pub struct TimedFrame {
    /// Its time stamp, seconds.
    pub t: f64,
    /// The image.
    pub path: PathBuf,
    /// Its line in the list (1-based).
    pub line: usize,
}

/// Reads a frame list; the error names the file and line.
pub fn read_frame_list(path: &Path) -> Result<Vec<TimedFrame>> {
    let text = crate::files::read_text(path)?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut frames: Vec<TimedFrame> = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let mut f = l.split_whitespace();
        let (Some(t), Some(name)) = (f.next(), f.next()) else {
            return Err(Error::line(path, i + 1, "expected `timestamp filename`"));
        };
        let t: f64 = t
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| Error::line(path, i + 1, format!("time stamp {t:?} is not a number")))?;
        if let Some(prev) = frames.last()
            && t < prev.t
        {
            return Err(Error::line(
                path,
                i + 1,
                format!("time stamp {t} is before the previous line's {}", prev.t),
            ));
        }
        let image =
            crate::files::inside(base, name).map_err(|why| Error::line(path, i + 1, why))?;
        frames.push(TimedFrame {
            t,
            path: image,
            line: i + 1,
        });
    }
    if frames.is_empty() {
        return Err(Error::input(path, "the frame list holds no frames"));
    }
    Ok(frames)
}

/// Frames matched to poses: the pose at each kept frame's time, its image, and how many
/// frames had no pose close enough.
#[derive(Debug, Clone)]
pub struct Matched {
    /// One pose per kept frame, at the frame's time.
    pub poses: Vec<CameraPose>,
    /// The kept frames' images.
    pub images: Vec<PathBuf>,
    /// Frames left out: outside the trajectory's span, in a tracking gap or a dropout.
    pub without_pose: usize,
}

fn quaternion(r: &[[f64; 3]; 3]) -> [f64; 4] {
    // Shepperd's method: the largest of w, x, y, z first, for accuracy.
    let trace = r[0][0] + r[1][1] + r[2][2];
    let q = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        [
            (r[2][1] - r[1][2]) / s,
            (r[0][2] - r[2][0]) / s,
            (r[1][0] - r[0][1]) / s,
            s / 4.0,
        ]
    } else if r[0][0] > r[1][1] && r[0][0] > r[2][2] {
        let s = (1.0 + r[0][0] - r[1][1] - r[2][2]).sqrt() * 2.0;
        [
            s / 4.0,
            (r[0][1] + r[1][0]) / s,
            (r[0][2] + r[2][0]) / s,
            (r[2][1] - r[1][2]) / s,
        ]
    } else if r[1][1] > r[2][2] {
        let s = (1.0 + r[1][1] - r[0][0] - r[2][2]).sqrt() * 2.0;
        [
            (r[0][1] + r[1][0]) / s,
            s / 4.0,
            (r[1][2] + r[2][1]) / s,
            (r[0][2] - r[2][0]) / s,
        ]
    } else {
        let s = (1.0 + r[2][2] - r[0][0] - r[1][1]).sqrt() * 2.0;
        [
            (r[0][2] + r[2][0]) / s,
            (r[1][2] + r[2][1]) / s,
            s / 4.0,
            (r[1][0] - r[0][1]) / s,
        ]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

fn slerp(a: [f64; 4], b: [f64; 4], s: f64) -> [f64; 4] {
    let mut d: f64 = (0..4).map(|i| a[i] * b[i]).sum();
    let b = if d < 0.0 {
        d = -d;
        b.map(|v| -v)
    } else {
        b
    };
    let (wa, wb) = if d > 0.9995 {
        (1.0 - s, s)
    } else {
        let theta = d.clamp(-1.0, 1.0).acos();
        let sin = theta.sin();
        (((1.0 - s) * theta).sin() / sin, (s * theta).sin() / sin)
    };
    let q = [0, 1, 2, 3].map(|i| wa * a[i] + wb * b[i]);
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// The pose between `a` and `b` at time `t`.
pub fn interpolate(a: &CameraPose, b: &CameraPose, t: f64) -> CameraPose {
    let span = b.t - a.t;
    let s = if span > 0.0 {
        ((t - a.t) / span).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let c = [0, 1, 2].map(|i| a.c[i] + (b.c[i] - a.c[i]) * s);
    let q = slerp(quaternion(&a.r), quaternion(&b.r), s);
    CameraPose::from_quaternion(t, c, q).unwrap_or(CameraPose { t, ..*a })
}

/// Matches each frame of `list` (read from `list_path`) to `poses` (sorted by time).
pub fn match_frames(
    list: &[TimedFrame],
    list_path: &Path,
    poses: &[CameraPose],
    max_time_diff: f64,
    max_gap: f64,
) -> Result<Matched> {
    let mut out = Matched {
        poses: Vec::new(),
        images: Vec::new(),
        without_pose: 0,
    };
    let (Some(first), Some(last)) = (poses.first(), poses.last()) else {
        return Err(Error::input(list_path, "the trajectory holds no poses"));
    };
    let (mut inside_matched, mut inside_unmatched) = (0usize, 0usize);
    let mut first_unmatched: Option<(&TimedFrame, f64)> = None;
    for f in list {
        let next = poses.partition_point(|p| p.t < f.t);
        let before = next.checked_sub(1).map(|i| &poses[i]);
        let after = poses.get(next);
        let close = |p: &&CameraPose| (p.t - f.t).abs() <= max_time_diff;
        let pose = match (before.filter(close), after.filter(close)) {
            (Some(a), Some(b)) => interpolate(a, b, f.t),
            (Some(p), None) | (None, Some(p)) => CameraPose { t: f.t, ..*p },
            (None, None) => {
                let outside = f.t < first.t - max_time_diff || f.t > last.t + max_time_diff;
                let in_gap = matches!((before, after), (Some(a), Some(b)) if b.t - a.t > max_gap);
                out.without_pose += 1;
                if !(outside || in_gap) {
                    // A short dropout; many of them mean the clocks or rates do not match.
                    inside_unmatched += 1;
                    if first_unmatched.is_none() {
                        let nearest = [before, after]
                            .into_iter()
                            .flatten()
                            .min_by(|a, b| (a.t - f.t).abs().total_cmp(&(b.t - f.t).abs()))
                            .map_or(f64::NAN, |p| p.t);
                        first_unmatched = Some((f, nearest));
                    }
                }
                continue;
            }
        };
        inside_matched += 1;
        out.poses.push(pose);
        out.images.push(f.path.clone());
    }
    if let Some((f, nearest)) = first_unmatched
        && inside_unmatched >= inside_matched
    {
        return Err(Error::line(
            list_path,
            f.line,
            format!(
                "no pose within --max-time-diff {max_time_diff} s of frame {} at {}: the nearest is at {nearest} ({:.3} s away); {inside_unmatched} of {} frames inside the trajectory have none (clocks or rates that do not match?)",
                f.path.display(),
                f.t,
                (nearest - f.t).abs(),
                inside_unmatched + inside_matched
            ),
        ));
    }
    if out.poses.is_empty() {
        return Err(Error::input(
            list_path,
            format!(
                "no frame has a pose within --max-time-diff {max_time_diff} s (the trajectory spans {} to {})",
                first.t, last.t
            ),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t: f64, x: f64, yaw: f64) -> CameraPose {
        let (s, c) = ((yaw / 2.0).sin(), (yaw / 2.0).cos());
        CameraPose::from_quaternion(t, [x, 0.0, 0.0], [0.0, s, 0.0, c]).unwrap()
    }

    #[test]
    fn a_listed_image_outside_the_lists_folder_is_refused_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let list = dir.path().join("rgb.txt");
        for name in ["../secret.png", "/etc/hostname", "rgb/../../x.png"] {
            std::fs::write(
                &list,
                format!("# timestamp filename\n0.0 rgb/0.png\n0.1 {name}\n"),
            )
            .unwrap();
            let e = read_frame_list(&list).unwrap_err().to_string();
            assert!(
                e.contains("rgb.txt") && e.contains('3') && e.contains(name),
                "{e}"
            );
        }
        std::fs::write(&list, "0.0 rgb/0.png\n0.1 ./rgb/1.png\n").unwrap();
        let frames = read_frame_list(&list).unwrap();
        assert_eq!(frames[1].path, dir.path().join("./rgb/1.png"));
    }

    #[test]
    fn a_frame_between_two_poses_takes_the_interpolated_one() {
        let (a, b) = (pose(0.0, 0.0, 0.0), pose(0.01, 0.1, 0.2));
        let m = interpolate(&a, &b, 0.0025);
        assert!((m.c[0] - 0.025).abs() < 1e-12);
        let half = interpolate(&a, &b, 0.005);
        assert!(
            half.r
                .iter()
                .flatten()
                .zip(pose(0.005, 0.05, 0.1).r.iter().flatten())
                .all(|(x, y)| (x - y).abs() < 1e-12)
        );
        // Quaternion round trip of an arbitrary rotation.
        let p = CameraPose::from_quaternion(0.0, [0.0; 3], [0.3, -0.5, 0.2, 0.78]).unwrap();
        let back = CameraPose::from_quaternion(0.0, [0.0; 3], quaternion(&p.r)).unwrap();
        assert!(
            p.r.iter()
                .flatten()
                .zip(back.r.iter().flatten())
                .all(|(x, y)| (x - y).abs() < 1e-12)
        );
    }

    #[test]
    fn frames_in_gaps_or_outside_are_left_out_and_sparse_poses_are_an_error() {
        let poses: Vec<CameraPose> = (0..10)
            .map(|k| pose(f64::from(k) * 0.01, 0.0, 0.0))
            .chain((0..10).map(|k| pose(1.0 + f64::from(k) * 0.01, 0.0, 0.0)))
            .collect();
        let frame = |t: f64, line: usize| TimedFrame {
            t,
            path: PathBuf::from(format!("{line}.png")),
            line,
        };
        let list = [
            frame(-0.5, 1),
            frame(0.033, 2),
            frame(0.5, 3),
            frame(1.05, 4),
            frame(3.0, 5),
        ];
        let m = match_frames(&list, Path::new("rgb.txt"), &poses, 0.02, 0.3).unwrap();
        assert_eq!(m.images, [PathBuf::from("2.png"), PathBuf::from("4.png")]);
        assert_eq!(m.without_pose, 3);
        // Poses every 0.1 s with a 0.02 s limit: a frame at 0.05 s has none near.
        let sparse: Vec<CameraPose> = (0..5).map(|k| pose(f64::from(k) * 0.1, 0.0, 0.0)).collect();
        let e = match_frames(&[frame(0.05, 7)], Path::new("rgb.txt"), &sparse, 0.02, 0.3)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("7.png") && e.contains("nearest is at 0") && e.contains("rgb.txt:7"),
            "{e}"
        );
    }
}

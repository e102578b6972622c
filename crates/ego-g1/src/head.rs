//! The head: the paper's custom 2-DoF head is not part of Unitree's API, so it
//! sits behind [`Head`]. [`LineHead`] writes pitch targets as JSON lines to a
//! device (a serial port, a FIFO a head bridge reads); [`NoHead`] makes
//! `Look` a logged no-op.

use std::io::Write;

use crate::error::{Error, Result};

/// A head with a pitch joint.
pub trait Head: Send {
    /// Moves the pitch at `rate` rad/s for `duration` s (positive looks up).
    fn pitch_for(&mut self, rate: f64, duration: f64) -> Result<()>;
    /// The pitch the head was last sent to, radians.
    fn pitch(&self) -> f64;
}

/// No head: `Look` actions are logged and ignored.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoHead;

impl Head for NoHead {
    fn pitch_for(&mut self, rate: f64, duration: f64) -> Result<()> {
        if rate != 0.0 && duration > 0.0 {
            tracing::info!(
                degrees = (rate * duration).to_degrees(),
                "no head configured: Look ignored"
            );
        }
        Ok(())
    }
    fn pitch(&self) -> f64 {
        0.0
    }
}

/// Sends pitch targets as `{"pitch": rad, "duration": s}` lines to a writer,
/// clamped to `[min, max]`.
pub struct LineHead<W: Write + Send> {
    out: W,
    name: String,
    pitch: f64,
    min: f64,
    max: f64,
}

impl LineHead<std::fs::File> {
    /// Opens a device or file for writing (e.g. `/dev/ttyUSB0`).
    pub fn open(path: &std::path::Path, min: f64, max: f64) -> Result<LineHead<std::fs::File>> {
        let f = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(path)
            .map_err(|source| Error::Io {
                what: "opening the head device",
                path: path.display().to_string(),
                source,
            })?;
        LineHead::new(f, &path.display().to_string(), min, max)
    }
}

impl<W: Write + Send> LineHead<W> {
    /// A head writing to `out`, its pitch limited to `[min, max]` radians.
    pub fn new(out: W, name: &str, min: f64, max: f64) -> Result<LineHead<W>> {
        if !(min.is_finite() && max.is_finite() && min <= 0.0 && max >= 0.0) {
            return Err(Error::Config {
                field: "head pitch limits",
                message: format!("need finite min <= 0 <= max, got [{min}, {max}]"),
            });
        }
        Ok(LineHead {
            out,
            name: name.to_string(),
            pitch: 0.0,
            min,
            max,
        })
    }

    /// The writer (tests read what was sent).
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write + Send> Head for LineHead<W> {
    fn pitch_for(&mut self, rate: f64, duration: f64) -> Result<()> {
        if !(rate.is_finite() && duration.is_finite()) || duration <= 0.0 || rate == 0.0 {
            return Ok(());
        }
        let target = (self.pitch + rate * duration).clamp(self.min, self.max);
        let line = serde_json::json!({"pitch": target, "duration": duration}).to_string();
        writeln!(self.out, "{line}")
            .and_then(|()| self.out.flush())
            .map_err(|source| Error::Io {
                what: "writing to the head",
                path: self.name.clone(),
                source,
            })?;
        self.pitch = target;
        Ok(())
    }

    fn pitch(&self) -> f64 {
        self.pitch
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_head_sends_clamped_targets() {
        let mut h = LineHead::new(Vec::new(), "mem", -0.5, 0.5).unwrap();
        h.pitch_for(0.2, 1.0).unwrap();
        h.pitch_for(1.0, 1.0).unwrap();
        assert!((h.pitch() - 0.5).abs() < 1e-12);
        let text = String::from_utf8(h.into_inner()).unwrap();
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 2);
        assert!((lines[0]["pitch"].as_f64().unwrap() - 0.2).abs() < 1e-12);
        assert!((lines[1]["pitch"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn no_head_is_a_no_op() {
        let mut h = NoHead;
        h.pitch_for(0.5, 1.0).unwrap();
        assert!(h.pitch().abs() < f64::EPSILON);
        assert!(LineHead::new(Vec::new(), "x", 0.1, 0.5).is_err());
    }
}

//! The G1-like body: its dimensions, limits, integration rate and the
//! optional actuation-noise model.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;
use ego_rng::Rng;

/// Body dimensions and limits (defaults: Unitree G1 with a head camera).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// Collision cylinder radius, m (0.25).
    pub radius: f64,
    /// Camera height when standing, m (1.25).
    pub camera_height: f64,
    /// Top of the head above the camera, m (0.1): standing, the body fills
    /// z in [0, 1.35].
    pub head_above_camera: f64,
    /// Lowest body height offset, m (-0.4).
    pub min_height: f64,
    /// Highest body height offset, m (0).
    pub max_height: f64,
    /// Lowest head pitch, radians (-60 deg).
    pub min_pitch: f64,
    /// Highest head pitch, radians (+30 deg).
    pub max_pitch: f64,
    /// Integration rate, Hz (50).
    pub rate_hz: f64,
    /// Slide along what blocks the motion instead of stopping (default false).
    pub sliding: bool,
}

impl Default for BodyConfig {
    fn default() -> BodyConfig {
        BodyConfig {
            radius: 0.25,
            camera_height: 1.25,
            head_above_camera: 0.1,
            min_height: -0.4,
            max_height: 0.0,
            min_pitch: (-60f64).to_radians(),
            max_pitch: 30f64.to_radians(),
            rate_hz: 50.0,
            sliding: false,
        }
    }
}

impl BodyConfig {
    /// The top of the body at a height offset.
    pub fn top(&self, height: f64) -> f64 {
        self.camera_height + self.head_above_camera + height
    }
}

/// Actuation noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseMode {
    /// Commands execute exactly (default).
    #[default]
    Off,
    /// The paper's calibration: each segment's translation and turn are
    /// scaled by a gain drawn from N(1, 0.1²) (clamped to ±30%), i.e. about
    /// 5 cm on a 0.5 m move and 5 degrees on a 45-degree turn.
    Paper,
}

impl FromStr for NoiseMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<NoiseMode, Error> {
        match s.trim().to_ascii_lowercase().as_str() {
            "off" => Ok(NoiseMode::Off),
            "paper" => Ok(NoiseMode::Paper),
            _ => Err(Error::UnknownNoiseMode(s.to_string())),
        }
    }
}

/// The seeded noise model.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Noise {
    mode: NoiseMode,
    rng: Rng,
}

impl Noise {
    pub(crate) fn new(mode: NoiseMode, seed: u64) -> Noise {
        Noise {
            mode,
            rng: Rng::derive(seed, "actuation-noise", 0),
        }
    }

    /// Gains (translation, turn) for the next segment.
    pub(crate) fn gains(&mut self) -> (f64, f64) {
        match self.mode {
            NoiseMode::Off => (1.0, 1.0),
            NoiseMode::Paper => {
                let g = |r: &mut Rng| (1.0 + 0.1 * r.normal()).clamp(0.7, 1.3);
                (g(&mut self.rng), g(&mut self.rng))
            }
        }
    }
}

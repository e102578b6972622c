//! What the executor drives: body, head, camera and skills. The simulator
//! implements these now; the robot drivers implement the same traits, so the
//! executor that runs in the benchmark is the executor that runs on the robot.

use std::sync::Arc;

use ego_action::{Interaction, Manipulation, Speech};
use image::RgbImage;

use crate::error::Result;
use crate::pose::Pose;
use crate::segment::Segment;
use crate::stop::{StopCause, StopHandle};

/// Where the body believes it is, in its odometry frame (see [`crate::pose`]
/// for the frames), with the time of the reading. Its JSON form is flat:
/// `{"x","y","yaw","height","pitch","t"}`, plus `"tilt_deg"` where the body measures it.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(from = "OdometryJson", into = "OdometryJson")]
pub struct Odometry {
    /// The pose in the body's odometry frame.
    pub pose_in_odom: Pose,
    /// Time of the reading, seconds on the body's clock.
    pub t: f64,
    /// How far the body leans from upright, degrees, where it measures that (a robot's
    /// IMU); `None` for bodies that do not (the simulator's stays upright).
    pub tilt_deg: Option<f64>,
}

#[derive(Clone, Copy, serde::Serialize, serde::Deserialize)]
struct OdometryJson {
    x: f64,
    y: f64,
    yaw: f64,
    height: f64,
    pitch: f64,
    t: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tilt_deg: Option<f64>,
}

impl From<OdometryJson> for Odometry {
    fn from(j: OdometryJson) -> Odometry {
        Odometry {
            pose_in_odom: Pose {
                x: j.x,
                y: j.y,
                yaw: j.yaw,
                pitch: j.pitch,
                height: j.height,
            },
            t: j.t,
            tilt_deg: j.tilt_deg,
        }
    }
}

impl From<Odometry> for OdometryJson {
    fn from(o: Odometry) -> OdometryJson {
        let p = o.pose_in_odom;
        OdometryJson {
            x: p.x,
            y: p.y,
            yaw: p.yaw,
            height: p.height,
            pitch: p.pitch,
            t: o.t,
            tilt_deg: o.tilt_deg,
        }
    }
}

/// What happened while a velocity command was held.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandOutcome {
    /// Seconds of the command actually executed.
    pub executed_s: f64,
    /// The body touched something and stopped (or slid) there.
    pub collided: bool,
    /// The command was cut short by a stop request.
    pub preempted: bool,
}

/// A walking body with head pitch and adjustable height.
pub trait Body: Send {
    /// Holds a velocity command for its duration (body frame, SI units), or
    /// until the stop handle fires. Blocks until then: real time on a robot,
    /// simulated time in the simulator.
    fn command(&mut self, segment: &Segment) -> Result<CommandOutcome>;

    /// Stops all motion now.
    fn stop(&mut self, cause: &StopCause) -> Result<()>;

    /// The current odometry.
    fn odometry(&mut self) -> Result<Odometry>;

    /// A handle that stops this body from another thread (the watchdog).
    fn stop_handle(&self) -> StopHandle;

    /// The body's clock, seconds (simulated time in the simulator).
    fn now(&self) -> f64;
}

/// An egocentric RGB frame with its capture time.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Increasing frame number.
    pub id: u64,
    /// Capture time, seconds on the body's clock.
    pub t: f64,
    /// The pixels.
    pub image: Arc<RgbImage>,
    /// The JPEG the camera sent, when it sent one (`image` is its decoding): a
    /// frame-driven policy passes it on untouched.
    pub jpeg: Option<Arc<[u8]>>,
}

/// The head camera.
pub trait Camera: Send {
    /// The newest frame.
    fn capture(&mut self) -> Result<Frame>;
}

/// The result of a skill call.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SkillOutcome {
    /// Whether the skill did what was asked.
    pub success: bool,
    /// What it resolved to, or why it failed.
    pub reason: String,
}

impl SkillOutcome {
    /// A success with its description.
    pub fn ok(reason: impl Into<String>) -> SkillOutcome {
        SkillOutcome {
            success: true,
            reason: reason.into(),
        }
    }

    /// A failure with its reason.
    pub fn failed(reason: impl Into<String>) -> SkillOutcome {
        SkillOutcome {
            success: false,
            reason: reason.into(),
        }
    }
}

/// The natural-language skills: speech, preset interactions, manipulation.
/// They get the parsed actions themselves, never text to parse again.
pub trait Skills: Send {
    /// Says an utterance ([`Speech::verb`] is `ask`, `speak`, …).
    fn speak(&mut self, speech: &Speech) -> Result<SkillOutcome>;
    /// Runs a preset interaction ([`Interaction::preset`] is `say_hi`,
    /// `shake_hands`, …; its text names whom it is for).
    fn interact(&mut self, interaction: &Interaction) -> Result<SkillOutcome>;
    /// Runs a manipulation command (`Pick up the cup`; [`Manipulation::verb`]
    /// is the keyword-table verb it starts with).
    fn manipulate(&mut self, manipulation: &Manipulation) -> Result<SkillOutcome>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_json_is_flat_and_carries_a_tilt_only_where_measured() {
        let mut o = Odometry {
            pose_in_odom: Pose {
                x: 1.0,
                y: -2.0,
                yaw: 0.5,
                pitch: -0.1,
                height: 1.2,
            },
            t: 3.0,
            tilt_deg: None,
        };
        let flat = serde_json::to_value(o).unwrap();
        assert_eq!(
            flat,
            serde_json::json!({"x": 1.0, "y": -2.0, "yaw": 0.5, "height": 1.2, "pitch": -0.1, "t": 3.0})
        );
        assert_eq!(serde_json::from_value::<Odometry>(flat).unwrap(), o);
        o.tilt_deg = Some(4.5);
        let flat = serde_json::to_value(o).unwrap();
        assert_eq!(flat["tilt_deg"], 4.5);
        assert_eq!(serde_json::from_value::<Odometry>(flat).unwrap(), o);
    }
}

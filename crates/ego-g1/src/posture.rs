//! The body's posture from its IMU: how far it leans from upright, read from
//! `rt/lowstate` (`LowState_.imu_state.quaternion`), so the body stops walking when
//! the robot tips or its state stops coming.

use rustdds::no_key::DataReader;
use rustdds::{CDRDeserializerAdapter, DomainParticipant, TopicKind};

use crate::dds::{dds_err, qos};
use crate::error::Result;
use crate::hg::{LOW_STATE_TOPIC, LOW_STATE_TYPE, LowState};

/// The newest posture reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tilt {
    /// Angle between the body's up axis and the world's, degrees (0 upright).
    pub deg: f64,
    /// When it was read, seconds on the body's clock.
    pub at: f64,
}

/// Where the body's tilt comes from.
pub trait Posture: Send {
    /// Takes what arrived since the last call and returns the newest reading (stamped
    /// `now` when it arrived since), or `None` before the first.
    fn latest(&mut self, now: f64) -> Option<Tilt>;
    /// The topic or source, for messages.
    fn source(&self) -> &str;
}

/// The tilt of a unit quaternion `[w, x, y, z]` (body to world): the angle between the
/// body's z axis and the world's, whose cosine is the rotation matrix's `R[2][2]` =
/// 1 − 2(x² + y²). Yaw does not count. A quaternion that is not finite or far from unit
/// length is `None`: no reading rather than a wrong one.
pub fn tilt_deg(q: [f32; 4]) -> Option<f64> {
    let [w, x, y, z] = q.map(f64::from);
    let norm2 = w * w + x * x + y * y + z * z;
    if !norm2.is_finite() || (norm2 - 1.0).abs() > 0.1 {
        return None;
    }
    let cos = 1.0 - 2.0 * (x * x + y * y) / norm2;
    Some(cos.clamp(-1.0, 1.0).acos().to_degrees())
}

type LowReader = DataReader<LowState, CDRDeserializerAdapter<LowState>>;

/// [`Posture`] from the robot's `rt/lowstate` (best effort, as the robot publishes it).
pub struct LowStatePosture {
    reader: LowReader,
    // Kept alive with the reader, as the other endpoints do: a reader dropped after the
    // participant's event loop ended logs an error from rustdds.
    _participant: DomainParticipant,
    newest: Option<Tilt>,
    bad_logged: bool,
}

impl LowStatePosture {
    /// A reader on `rt/lowstate` on `participant`.
    pub fn new(participant: &DomainParticipant) -> Result<LowStatePosture> {
        let q = qos(false, 5, 1);
        let subscriber = participant
            .create_subscriber(&q)
            .map_err(|e| dds_err("subscriber", LOW_STATE_TOPIC, e))?;
        let topic = participant
            .create_topic(
                LOW_STATE_TOPIC.into(),
                LOW_STATE_TYPE.into(),
                &q,
                TopicKind::NoKey,
            )
            .map_err(|e| dds_err("topic", LOW_STATE_TOPIC, e))?;
        let reader = subscriber
            .create_datareader_no_key_cdr::<LowState>(&topic, Some(q))
            .map_err(|e| dds_err("reader", LOW_STATE_TOPIC, e))?;
        Ok(LowStatePosture {
            reader,
            _participant: participant.clone(),
            newest: None,
            bad_logged: false,
        })
    }
}

impl Posture for LowStatePosture {
    fn latest(&mut self, now: f64) -> Option<Tilt> {
        while let Ok(Some(s)) = self.reader.take_next_sample() {
            match tilt_deg(s.value().imu_state.quaternion) {
                Some(deg) => self.newest = Some(Tilt { deg, at: now }),
                None if !self.bad_logged => {
                    tracing::warn!(
                        quaternion = ?s.value().imu_state.quaternion,
                        "{LOW_STATE_TOPIC}: an IMU quaternion that is not a rotation, ignored"
                    );
                    self.bad_logged = true;
                }
                None => {}
            }
        }
        self.newest
    }

    fn source(&self) -> &str {
        LOW_STATE_TOPIC
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn about_x(deg: f64) -> [f32; 4] {
        let h = deg.to_radians() / 2.0;
        [h.cos() as f32, h.sin() as f32, 0.0, 0.0]
    }

    #[test]
    fn tilt_is_the_lean_from_upright_whatever_the_heading() {
        assert!(tilt_deg([1.0, 0.0, 0.0, 0.0]).unwrap().abs() < 1e-9);
        for deg in [5.0, 25.0, 60.0, 120.0] {
            let got = tilt_deg(about_x(deg)).unwrap();
            assert!((got - deg).abs() < 1e-4, "{deg}: {got}");
        }
        // Pitch 30° (about y) after a 90° yaw (about z): still 30° from upright.
        let (hp, hy) = (15f64.to_radians(), 45f64.to_radians());
        let (w, x, y, z) = (
            hy.cos() * hp.cos(),
            -hy.sin() * hp.sin(),
            hy.cos() * hp.sin(),
            hy.sin() * hp.cos(),
        );
        let got = tilt_deg([w as f32, x as f32, y as f32, z as f32]).unwrap();
        assert!((got - 30.0).abs() < 1e-4, "{got}");
        // A yaw alone is upright.
        assert!(tilt_deg([hy.cos() as f32, 0.0, 0.0, hy.sin() as f32]).unwrap() < 1e-4);
    }

    #[test]
    fn quaternions_that_are_not_rotations_give_no_reading() {
        assert_eq!(tilt_deg([0.0; 4]), None);
        assert_eq!(tilt_deg([f32::NAN, 0.0, 0.0, 0.0]), None);
        assert_eq!(tilt_deg([2.0, 0.0, 0.0, 0.0]), None);
    }
}

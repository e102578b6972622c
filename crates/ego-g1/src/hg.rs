//! The G1's low-level messages (`unitree_hg::msg::dds_`, the IDL of
//! unitree_sdk2 and unitree_sdk2_python): the arm command on `rt/arm_sdk`, the
//! body state on `rt/lowstate`, the Dex3-1 hand command and state on
//! `rt/dex3/<side>/cmd|state`. Fields are in declaration order, which is the
//! CDR order; fixed arrays have no length on the wire, sequences do.
//!
//! `LowCmd_` carries a CRC computed as unitree_sdk2 does: over the C layout
//! of the struct (not the CDR bytes), 32-bit little-endian words, all but the
//! last (the `crc` itself), with the SDK's MSB-first CRC-32 (polynomial
//! 0x04C11DB7, initial 0xFFFFFFFF, no final XOR) — which is CRC-32/MPEG-2 fed
//! each word big-endian.

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

/// `LowCmd_`'s type name on the wire.
pub(crate) const LOW_CMD_TYPE: &str = "unitree_hg::msg::dds_::LowCmd_";
/// `LowState_`'s type name on the wire.
pub(crate) const LOW_STATE_TYPE: &str = "unitree_hg::msg::dds_::LowState_";
/// `HandCmd_`'s type name on the wire.
pub(crate) const HAND_CMD_TYPE: &str = "unitree_hg::msg::dds_::HandCmd_";
/// `HandState_`'s type name on the wire.
pub(crate) const HAND_STATE_TYPE: &str = "unitree_hg::msg::dds_::HandState_";
/// The arm command topic: blended with the walking controller's arms by the
/// weight in `motor_cmd[ARM_SDK_WEIGHT].q`.
pub(crate) const ARM_SDK_TOPIC: &str = "rt/arm_sdk";
/// The body state topic.
pub(crate) const LOW_STATE_TOPIC: &str = "rt/lowstate";
/// Motors in `LowCmd_` / `LowState_`.
pub(crate) const BODY_MOTORS: usize = 35;

/// A Dex3-1 hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(crate) enum Side {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
}

impl Side {
    /// Both hands, left first (the GR00T `unitree_g1` order).
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// `left` or `right`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// `rt/dex3/<side>/cmd`.
    pub fn cmd_topic(self) -> String {
        format!("rt/dex3/{}/cmd", self.name())
    }

    /// The topics a hand's state may come on: `rt/dex3/<side>/state` (the robot's
    /// hand service as the Python SDK reads it) and `rt/lf/dex3/<side>/state` (the
    /// low-frequency copy Unitree's C++ Dex3 example subscribes to). The driver reads
    /// both and uses the newest sample.
    pub fn state_topics(self) -> [String; 2] {
        [
            format!("rt/dex3/{}/state", self.name()),
            format!("rt/lf/dex3/{}/state", self.name()),
        ]
    }
}

/// `MotorCmd_`: one motor's PD target.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct MotorCmd {
    /// Body: 1 enables the motor. Dex3: `id | status << 4 | timeout << 7`.
    pub mode: u8,
    /// Position target, rad.
    pub q: f32,
    /// Velocity target, rad/s.
    pub dq: f32,
    /// Feed-forward torque, N·m.
    pub tau: f32,
    /// Position gain.
    pub kp: f32,
    /// Velocity gain.
    pub kd: f32,
    /// Reserved.
    pub reserve: u32,
}

/// `LowCmd_`: every body motor's command (arm_sdk reads the arms and waist,
/// and the weight in motor 29).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct LowCmd {
    /// Parallel-ankle mode (0: PR).
    pub mode_pr: u8,
    /// The robot's type, copied from `LowState_`.
    pub mode_machine: u8,
    /// Per motor.
    #[serde(with = "BigArray")]
    pub motor_cmd: [MotorCmd; BODY_MOTORS],
    /// Reserved.
    pub reserve: [u32; 4],
    /// [`LowCmd::crc`] of the rest.
    pub crc: u32,
}

impl Default for LowCmd {
    fn default() -> LowCmd {
        LowCmd {
            mode_pr: 0,
            mode_machine: 0,
            motor_cmd: [MotorCmd::default(); BODY_MOTORS],
            reserve: [0; 4],
            crc: 0,
        }
    }
}

const MPEG2: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_MPEG_2);

impl LowCmd {
    /// The SDK's CRC of this command (the `crc` field itself excluded).
    pub fn crc(&self) -> u32 {
        // The C struct: 2 bytes + 2 padding, 35 × (u8 + 3 padding, 5 f32, u32),
        // 4 u32 reserved; then the crc word, which is not summed.
        let mut words: Vec<u32> = Vec::with_capacity(250);
        words.push(u32::from(self.mode_pr) | (u32::from(self.mode_machine) << 8));
        for m in &self.motor_cmd {
            words.push(u32::from(m.mode));
            words.extend([m.q, m.dq, m.tau, m.kp, m.kd].map(f32::to_bits));
            words.push(m.reserve);
        }
        words.extend(self.reserve);
        let mut digest = MPEG2.digest();
        for w in words {
            digest.update(&w.to_be_bytes());
        }
        digest.finalize()
    }

    /// Sets `crc` to [`LowCmd::crc`].
    #[must_use]
    pub fn sealed(mut self) -> LowCmd {
        self.crc = self.crc();
        self
    }
}

/// `IMUState_`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct ImuState {
    /// Orientation quaternion (w, x, y, z).
    pub quaternion: [f32; 4],
    /// Angular rate, rad/s.
    pub gyroscope: [f32; 3],
    /// Acceleration, m/s².
    pub accelerometer: [f32; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f32; 3],
    /// Temperature.
    pub temperature: i16,
}

/// `MotorState_`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct MotorState {
    /// Mode.
    pub mode: u8,
    /// Position, rad.
    pub q: f32,
    /// Velocity, rad/s.
    pub dq: f32,
    /// Acceleration.
    pub ddq: f32,
    /// Estimated torque, N·m.
    pub tau_est: f32,
    /// Temperatures.
    pub temperature: [i16; 2],
    /// Voltage.
    pub vol: f32,
    /// Sensor words.
    pub sensor: [u32; 2],
    /// Status word.
    pub motorstate: u32,
    /// Reserved.
    pub reserve: [u32; 4],
}

/// `LowState_`: the body's state, published by the robot at a high rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct LowState {
    /// Firmware version.
    pub version: [u32; 2],
    /// Parallel-ankle mode.
    pub mode_pr: u8,
    /// The robot's type (copied into commands).
    pub mode_machine: u8,
    /// Robot tick, ms.
    pub tick: u32,
    /// The body IMU.
    pub imu_state: ImuState,
    /// Per motor.
    #[serde(with = "BigArray")]
    pub motor_state: [MotorState; BODY_MOTORS],
    /// The remote's bytes.
    #[serde(with = "BigArray")]
    pub wireless_remote: [u8; 40],
    /// Reserved.
    pub reserve: [u32; 4],
    /// CRC.
    pub crc: u32,
}

impl Default for LowState {
    fn default() -> LowState {
        LowState {
            version: [0; 2],
            mode_pr: 0,
            mode_machine: 0,
            tick: 0,
            imu_state: ImuState::default(),
            motor_state: [MotorState::default(); BODY_MOTORS],
            wireless_remote: [0; 40],
            reserve: [0; 4],
            crc: 0,
        }
    }
}

/// `HandCmd_`: a Dex3-1 hand's motor commands (7), no CRC.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct HandCmd {
    /// Per hand motor, in the hand's motor order.
    pub motor_cmd: Vec<MotorCmd>,
    /// Reserved.
    pub reserve: [u32; 4],
}

/// `PressSensorState_`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct PressSensorState {
    /// Pressures.
    pub pressure: [f32; 12],
    /// Temperatures.
    pub temperature: [f32; 12],
    /// Lost count.
    pub lost: u32,
    /// Reserved.
    pub reserve: u32,
}

/// `HandState_`: a Dex3-1 hand's state.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub(crate) struct HandState {
    /// Per hand motor.
    pub motor_state: Vec<MotorState>,
    /// Tactile sensors.
    pub press_sensor_state: Vec<PressSensorState>,
    /// The hand's IMU.
    pub imu_state: ImuState,
    /// Power voltage.
    pub power_v: f32,
    /// Power current.
    pub power_a: f32,
    /// System voltage.
    pub system_v: f32,
    /// Device voltage.
    pub device_v: f32,
    /// Error words.
    pub error: [u32; 2],
    /// Reserved.
    pub reserve: [u32; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cdr<T: Serialize>(v: &T) -> Vec<u8> {
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(v).unwrap()
    }

    #[test]
    fn crc_matches_the_sdk_loop_on_known_commands() {
        // Vectors from the SDK's bit loop (unitree_sdk2_python utils/crc.py,
        // `_crc_py`, over its `'<2B2x' + 'B3x5fI' * 35 + '5I'` packing).
        let mut cmd = LowCmd::default();
        assert_eq!(cmd.crc(), 0xfe17_2f9f);
        cmd.motor_cmd[29].q = 1.0;
        assert_eq!(cmd.crc(), 0xc6e5_768d);
        for m in &mut cmd.motor_cmd[15..29] {
            *m = MotorCmd {
                mode: 1,
                kp: 60.0,
                kd: 1.5,
                ..MotorCmd::default()
            };
        }
        assert_eq!(cmd.crc(), 0xa0a2_c1df);
        let sealed = cmd.clone().sealed();
        assert_eq!(sealed.crc, 0xa0a2_c1df);
        assert_eq!(sealed.crc(), sealed.crc, "the crc word is not summed");
    }

    #[test]
    fn cdr_sizes_follow_the_idl() {
        // Classic CDR, each primitive aligned to its size.
        assert_eq!(cdr(&LowCmd::default()).len(), 1000);
        assert_eq!(cdr(&LowState::default()).len(), 2088);
        let hand = HandCmd {
            motor_cmd: vec![MotorCmd::default(); 7],
            reserve: [0; 4],
        };
        assert_eq!(cdr(&hand).len(), 216);
        let state = HandState {
            motor_state: vec![MotorState::default(); 7],
            press_sensor_state: vec![PressSensorState::default(); 9],
            ..HandState::default()
        };
        assert_eq!(cdr(&state).len(), 1424);
        let back: LowCmd =
            cdr_encoding::from_bytes::<LowCmd, byteorder::LittleEndian>(&cdr(&LowCmd::default()))
                .unwrap()
                .0;
        assert_eq!(back, LowCmd::default());
    }
}

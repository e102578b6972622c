//! The Unitree G1 driver: body over DDS RPC, head, camera, speech, presets, the GR00T
//! manipulation client, and the arms and Dex3-1 hands that execute its action chunks.

// The docs name the SDK's identifiers (unitree_sdk2, SetVelocity, StopMove) on every page.
#![allow(clippy::doc_markdown)]

mod api;
mod arm;
mod arm_sdk;
mod body;
mod camera;
mod dds;
mod error;
mod gr00t;
mod head;
mod hg;
mod joints;
mod network;
mod npy;
mod posture;
mod presets;
mod profile;
mod rpc;
mod skills;
mod speech;
#[cfg(feature = "v4l2")]
mod v4l2cam;

pub use self::api::{Loco, RpcRequest, arm_action, tts};
pub use self::arm::{ArmHand, Gr00tManipulator, RecordingArm};
pub use self::arm_sdk::{ArmConfig, G1ArmHand};
pub use self::body::{Arming, BodyConfig, DEFAULT_WALKING_FSM, G1Body};
pub use self::camera::ImageServerCamera;
pub use self::dds::{DdsRpc, Request, Response};
pub use self::error::{Error, Result};
pub use self::gr00t::{ActionChunk, G1DataConfig, Gr00tClient, Observation};
pub use self::head::{Head, LineHead, NoHead};
pub use self::network::DdsNetwork;
pub use self::posture::{LowStatePosture, Posture, Tilt, tilt_deg};
pub use self::presets::{MAX_PRESET_STEPS, MAX_PRESET_WAIT_S, PresetStep, PresetTable};
pub use self::profile::{G1_MAX_SPEED, G1_MAX_YAW_RATE, g1_executor_config};
pub use self::rpc::{LOCO_SERVICES, Recorder, Reply, Rpc, Scripted, call_ok, probe_loco_service};
pub use self::skills::{G1Skills, MAX_UTTERANCE_CHARS, Manipulator};
pub use self::speech::{Espeak, Mute, Speaker, VoiceService};
#[cfg(feature = "v4l2")]
pub use self::v4l2cam::V4l2Camera;
pub use rustdds::DomainParticipant;

//! The G1 RPC vocabulary: services, api ids, FSM ids, arm presets and status
//! codes, as unitree_sdk2 defines them, and the requests built from them.

use serde_json::{Value, json};

/// The locomotion service. unitree_sdk2 (C++) names it `sport`; some
/// unitree_sdk2_python versions name it `loco`, so it is configurable.
pub(crate) const SPORT_SERVICE: &str = "sport";
/// The arm action service.
pub(crate) const ARM_SERVICE: &str = "arm";
/// The voice (audio) service.
pub(crate) const VOICE_SERVICE: &str = "voice";

/// Loco: read the FSM id.
pub(crate) const API_GET_FSM_ID: i64 = 7001;
/// Loco: set the FSM id, `{"data": id}`.
pub(crate) const API_SET_FSM_ID: i64 = 7101;
/// Loco: set the stand height, `{"data": h}`.
#[allow(dead_code)] // the SDK's id, named here; stand height is not sent yet (README)
pub(crate) const API_SET_STAND_HEIGHT: i64 = 7104;
/// Loco: velocity for a duration, `{"velocity": [vx, vy, omega], "duration": s}`.
pub(crate) const API_SET_VELOCITY: i64 = 7105;
/// Loco: arm task, `{"data": id}` (0 wave hand, 1 wave and turn, 2/3 shake hand start/end).
pub(crate) const API_SET_ARM_TASK: i64 = 7106;
/// Arm: run a preset action, `{"action_id": id, "data": id}` ([`arm_action`]).
pub(crate) const API_ARM_EXECUTE_ACTION: i64 = 7106;
/// Voice: text to speech, `{"index", "speaker_id", "text"}`.
pub(crate) const API_VOICE_TTS: i64 = 1001;

/// FSM: zero torque (limp).
pub(crate) const FSM_ZERO_TORQUE: i64 = 0;
/// FSM: damp (the emergency stop: joints damped, the robot sinks).
pub(crate) const FSM_DAMP: i64 = 1;
/// FSM: squat (`G1LocoClient::Squat`).
pub(crate) const FSM_SQUAT: i64 = 2;
/// FSM: sit (`G1LocoClient::Sit`).
pub(crate) const FSM_SIT: i64 = 3;
/// FSM: stand up.
pub(crate) const FSM_STAND_UP: i64 = 4;
/// The modes unitree_sdk2's `g1_loco_client.hpp` names that are not walking (zero torque,
/// damp, squat, sit, stand up): never accepted as walking modes.
pub(crate) const FSM_NOT_WALKING: [i64; 5] =
    [FSM_ZERO_TORQUE, FSM_DAMP, FSM_SQUAT, FSM_SIT, FSM_STAND_UP];
/// FSM: start (the walking controller).
pub(crate) const FSM_START: i64 = 500;

/// Arm preset: wave at face height.
pub(crate) const ARM_FACE_WAVE: i64 = 25;
/// Arm preset: high wave.
pub(crate) const ARM_HIGH_WAVE: i64 = 26;
/// Arm preset: shake hand (holds until released).
pub(crate) const ARM_SHAKE_HAND: i64 = 27;
/// Arm preset: release the arm.
pub(crate) const ARM_RELEASE: i64 = 99;

/// What a status code means (unitree_sdk2's `rpc/internal` and the arm
/// action errors).
pub(crate) fn status_meaning(code: i32) -> &'static str {
    match code {
        0 => "ok",
        3001 => "unknown error",
        3102 => "client send failed (no matched reader)",
        3103 => "api not registered on the client",
        3104 => "client api timeout",
        3105 => "reply api id does not match",
        3106 => "bad reply data",
        3107 => "lease invalid",
        3201 => "server send failed",
        3202 => "server internal error",
        3203 => "api not implemented by the server",
        3204 => "bad parameter",
        3205 => "lease denied",
        3206 => "lease does not exist",
        3207 => "lease already exists",
        7301..=7303 => "robot fault (FSM or arm action state forbids it)",
        _ => "unrecognised code",
    }
}

/// One RPC request as the robot receives it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RpcRequest {
    /// The service (`sport`, `arm`, `voice`).
    pub service: String,
    /// The api id.
    pub api_id: i64,
    /// The parameter, sent as its JSON text.
    pub parameter: Value,
    /// Ask the server not to answer.
    #[serde(skip)]
    pub noreply: bool,
}

impl RpcRequest {
    /// A request expecting a reply.
    pub fn new(service: &str, api_id: i64, parameter: Value) -> RpcRequest {
        RpcRequest {
            service: service.to_string(),
            api_id,
            parameter,
            noreply: false,
        }
    }

    /// The topic the request is written to.
    pub fn topic(&self) -> String {
        request_topic(&self.service)
    }

    /// The parameter as the JSON text on the wire.
    pub fn parameter_text(&self) -> String {
        self.parameter.to_string()
    }

    /// The dry-run line: `{"service", "topic", "api_id", "parameter"}`.
    pub fn to_json_line(&self) -> String {
        json!({
            "service": self.service,
            "topic": self.topic(),
            "api_id": self.api_id,
            "parameter": self.parameter,
        })
        .to_string()
    }
}

/// `rt/api/<service>/request`.
pub(crate) fn request_topic(service: &str) -> String {
    format!("rt/api/{service}/request")
}

/// `rt/api/<service>/response`.
pub(crate) fn response_topic(service: &str) -> String {
    format!("rt/api/{service}/response")
}

/// Builds the requests of the loco service (named `service`).
#[derive(Debug, Clone)]
pub struct Loco {
    service: String,
}

impl Default for Loco {
    fn default() -> Loco {
        Loco::new(SPORT_SERVICE)
    }
}

impl Loco {
    /// Requests for the loco service called `service`.
    pub fn new(service: &str) -> Loco {
        Loco {
            service: service.to_string(),
        }
    }

    /// The service name.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// 7105 with a finite duration (never the SDK's continuous mode).
    /// Values are rounded to 0.1 mm/s, 0.1 mrad/s and 0.1 ms.
    pub fn set_velocity(&self, vx: f64, vy: f64, omega: f64, duration: f64) -> RpcRequest {
        let r = |v: f64| (v * 1e4).round() / 1e4;
        RpcRequest::new(
            &self.service,
            API_SET_VELOCITY,
            json!({"velocity": [r(vx), r(vy), r(omega)], "duration": r(duration)}),
        )
    }

    /// StopMove: SetVelocity(0, 0, 0) for the SDK's default 1 s.
    pub fn stop_move(&self) -> RpcRequest {
        self.set_velocity(0.0, 0.0, 0.0, 1.0)
    }

    /// 7101 `{"data": fsm}`.
    pub fn set_fsm(&self, fsm: i64) -> RpcRequest {
        RpcRequest::new(&self.service, API_SET_FSM_ID, json!({ "data": fsm }))
    }

    /// Damp, the emergency stop.
    pub fn damp(&self) -> RpcRequest {
        self.set_fsm(FSM_DAMP)
    }

    /// 7001 `{}`.
    pub fn get_fsm(&self) -> RpcRequest {
        RpcRequest::new(&self.service, API_GET_FSM_ID, json!({}))
    }

    /// 7106 `{"data": task}` (0 wave hand, 2/3 shake hand start/end).
    pub fn arm_task(&self, task: i64) -> RpcRequest {
        RpcRequest::new(&self.service, API_SET_ARM_TASK, json!({ "data": task }))
    }
}

/// Arm service 7106 with the id under both keys, `{"action_id": id, "data": id}`:
/// unitree_sdk2's C++ `G1ArmActionClient` sends `action_id` and the Python SDK's
/// `G1ArmActionClient.ExecuteAction` sends `data`, and a service reads its own key, so
/// one request serves firmware that follows either.
pub fn arm_action(action_id: i64) -> RpcRequest {
    RpcRequest::new(
        ARM_SERVICE,
        API_ARM_EXECUTE_ACTION,
        json!({ "action_id": action_id, "data": action_id }),
    )
}

/// Voice service 1001 TtsMaker.
pub fn tts(index: i64, speaker_id: i64, text: &str) -> RpcRequest {
    RpcRequest::new(
        VOICE_SERVICE,
        API_VOICE_TTS,
        json!({"index": index, "speaker_id": speaker_id, "text": text}),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_carry_the_sdk_ids_and_json() {
        let l = Loco::default();
        let v = l.set_velocity(0.2, 0.0, -0.1, 0.3);
        assert_eq!(v.topic(), "rt/api/sport/request");
        assert_eq!(v.api_id, 7105);
        assert_eq!(
            v.parameter,
            json!({"velocity": [0.2, 0.0, -0.1], "duration": 0.3})
        );
        assert_eq!(l.damp().parameter, json!({"data": 1}));
        assert_eq!(arm_action(26).topic(), "rt/api/arm/request");
        assert_eq!(
            arm_action(26).parameter,
            json!({"action_id": 26, "data": 26})
        );
        assert_eq!(tts(1, 0, "hi").api_id, 1001);
        assert_eq!(response_topic("voice"), "rt/api/voice/response");
        assert!(status_meaning(3204).contains("parameter"));
    }
}

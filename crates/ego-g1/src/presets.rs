//! Preset interactions: the keyword table's preset ids (`say_hi`,
//! `shake_hands`, …) mapped to G1 requests, with waits between them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::api::{
    ARM_FACE_WAVE, ARM_HIGH_WAVE, ARM_RELEASE, ARM_SHAKE_HAND, RpcRequest, arm_action,
};
use crate::error::{Error, Result};

/// One request of a preset, then a pause.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetStep {
    /// The service (`arm`, `sport`).
    pub service: String,
    /// The api id.
    pub api_id: i64,
    /// The parameter object.
    pub parameter: Value,
    /// Seconds to wait after it (default 0).
    #[serde(default)]
    pub wait_s: f64,
}

impl PresetStep {
    /// The request.
    pub fn request(&self) -> RpcRequest {
        RpcRequest::new(&self.service, self.api_id, self.parameter.clone())
    }
}

/// Preset id → steps. Read from TOML as `[[preset.<id>]]` tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetTable {
    /// The presets.
    pub preset: BTreeMap<String, Vec<PresetStep>>,
}

fn arm(action_id: i64, wait_s: f64) -> PresetStep {
    let request = arm_action(action_id);
    PresetStep {
        service: request.service,
        api_id: request.api_id,
        parameter: request.parameter,
        wait_s,
    }
}

impl Default for PresetTable {
    /// `say_hi`: high wave; `wave`: face wave; `shake_hands`: shake hand, hold
    /// 3 s, release; `deny`: the "reject" gesture (22). `confirm` and `nod`
    /// have no G1 arm preset and are left out.
    fn default() -> PresetTable {
        let mut preset = BTreeMap::new();
        preset.insert("say_hi".into(), vec![arm(ARM_HIGH_WAVE, 0.0)]);
        preset.insert("wave".into(), vec![arm(ARM_FACE_WAVE, 0.0)]);
        preset.insert(
            "shake_hands".into(),
            vec![arm(ARM_SHAKE_HAND, 3.0), arm(ARM_RELEASE, 0.0)],
        );
        preset.insert("deny".into(), vec![arm(22, 0.0)]);
        PresetTable { preset }
    }
}

/// Most steps in one preset.
pub const MAX_PRESET_STEPS: usize = 16;
/// Longest wait after one preset step, seconds (the longest built-in is 3 s).
pub const MAX_PRESET_WAIT_S: f64 = 30.0;

impl PresetTable {
    /// Reads a table from TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<PresetTable> {
        let t: PresetTable = toml::from_str(text).map_err(|e| Error::Config {
            field: "presets",
            message: format!("{e} ({origin})"),
        })?;
        for (id, steps) in &t.preset {
            // A preset runs with the executor's watchdog disarmed: its waits are
            // bounded here, or one number could hold the robot mid-gesture for years.
            let refuse = |what: String| Error::Config {
                field: "presets",
                message: format!("preset `{id}`: {what} ({origin})"),
            };
            if steps.is_empty() || steps.len() > MAX_PRESET_STEPS {
                return Err(refuse(format!(
                    "{} steps; a preset has 1 to {MAX_PRESET_STEPS}",
                    steps.len()
                )));
            }
            if let Some((k, step)) = (steps.iter().enumerate()).find(|(_, s)| {
                !(s.wait_s.is_finite() && (0.0..=MAX_PRESET_WAIT_S).contains(&s.wait_s))
            }) {
                return Err(refuse(format!(
                    "step {} has wait_s = {}; it must be in [0, {MAX_PRESET_WAIT_S}] seconds",
                    k + 1,
                    step.wait_s
                )));
            }
        }
        Ok(t)
    }

    /// The steps of `id`.
    pub fn get(&self, id: &str) -> Option<&[PresetStep]> {
        self.preset.get(id).map(Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_toml() {
        let t = PresetTable::default();
        assert_eq!(t.get("say_hi").unwrap()[0].parameter["action_id"], 26);
        assert_eq!(t.get("say_hi").unwrap()[0].parameter["data"], 26);
        assert_eq!(t.get("shake_hands").unwrap().len(), 2);
        assert!(t.get("nod").is_none());
        let t = PresetTable::from_toml(
            "[[preset.say_hi]]\nservice = \"sport\"\napi_id = 7106\nparameter = { data = 0 }\n",
            "test",
        )
        .unwrap();
        assert_eq!(t.get("say_hi").unwrap()[0].request().api_id, 7106);
        assert!(
            PresetTable::from_toml("[preset]\nx = 1", "bad.toml")
                .unwrap_err()
                .to_string()
                .contains("bad.toml")
        );
    }

    #[test]
    fn regression_a_preset_wait_is_bounded() {
        // wait_s = 1e20 panicked in the sleep after the arm request went out; 1e9
        // slept 31 years with the watchdog disarmed for the skill.
        let step = |wait: &str| {
            format!(
                "[[preset.wave]]\nservice = \"arm\"\napi_id = 7106\nparameter = {{ data = 0 }}\nwait_s = {wait}\n"
            )
        };
        for wait in ["1e20", "1e9", "30.5", "-1.0", "nan", "inf"] {
            let e = PresetTable::from_toml(&step(wait), "p.toml")
                .unwrap_err()
                .to_string();
            let value = wait.parse::<f64>().unwrap();
            assert!(
                e.contains(&format!("step 1 has wait_s = {value}"))
                    && e.contains("in [0, 30] seconds")
                    && e.contains("p.toml"),
                "{wait}: {e}"
            );
        }
        assert!(PresetTable::from_toml(&step("30.0"), "p.toml").is_ok());
        let e = PresetTable::from_toml(&step("1.0").repeat(MAX_PRESET_STEPS + 1), "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("17 steps; a preset has 1 to 16"), "{e}");
    }
}

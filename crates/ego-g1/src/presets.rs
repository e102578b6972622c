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

impl PresetTable {
    /// Reads a table from TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<PresetTable> {
        let t: PresetTable = toml::from_str(text).map_err(|e| Error::Config {
            field: "presets",
            message: format!("{e} ({origin})"),
        })?;
        for (id, steps) in &t.preset {
            if steps.is_empty()
                || steps
                    .iter()
                    .any(|s| !(s.wait_s.is_finite() && s.wait_s >= 0.0))
            {
                return Err(Error::Config {
                    field: "presets",
                    message: format!(
                        "preset `{id}` needs steps with finite wait_s >= 0 ({origin})"
                    ),
                });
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
}

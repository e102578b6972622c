//! The JSON form of actions (DESIGN.md "Action JSON"), serde both ways.
//!
//! One object per action with the canonical `text` always present and the
//! `route` that follows from `type`:
//!
//! ```json
//! {"type":"turn","direction":"left","degrees":30.5,"text":"Turn left 30.5 degrees","route":"motion"}
//! {"type":"speech","verb":"ask","utterance":"Where is the bathroom?","text":"Ask \"Where is the bathroom?\"","route":"speech"}
//! ```
//!
//! Reading accepts objects without `route`; a `route` that disagrees with
//! `type`, or an SLA whose `text` disagrees with its fields, is an error.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::action::{Action, Interaction, Manipulation, Route, Speech};
use crate::motion::{Motion, MotionKind};

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionJson {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    direction: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    degrees: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    meters: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    verb: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    utterance: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    preset: Option<String>,
    #[serde(default)]
    text: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    route: Option<Route>,
}

impl Serialize for Action {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut j = ActionJson {
            kind: String::new(),
            direction: None,
            degrees: None,
            meters: None,
            verb: None,
            utterance: None,
            preset: None,
            text: Some(self.to_string()),
            route: Some(self.route()),
        };
        match self {
            Action::Motion(m) => {
                j.kind = m.kind().json_type().into();
                j.direction = Some(m.kind().direction_word().into());
                if m.axis().is_angular() {
                    j.degrees = Some(m.magnitude());
                } else {
                    j.meters = Some(m.magnitude());
                }
            }
            Action::Speech(s) => {
                j.kind = "speech".into();
                j.verb = Some(s.verb.clone());
                j.utterance = Some(s.utterance.clone());
            }
            Action::Interaction(i) => {
                j.kind = "interaction".into();
                j.preset = Some(i.preset.clone());
            }
            Action::Manipulation(_) => j.kind = "manipulation".into(),
            Action::Stop => j.kind = "stop".into(),
        }
        j.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Action {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Action, D::Error> {
        let j = ActionJson::deserialize(deserializer)?;
        from_json(j).map_err(serde::de::Error::custom)
    }
}

fn required<T>(v: Option<T>, field: &str, kind: &str) -> Result<T, String> {
    v.ok_or_else(|| format!("`{field}` is required for type `{kind}`"))
}

fn required_text(v: Option<String>, kind: &str) -> Result<String, String> {
    let t = required(v, "text", kind)?;
    if t.trim().is_empty() || t.trim() != t {
        return Err(format!(
            "`text` of type `{kind}` must be non-empty without surrounding white space"
        ));
    }
    Ok(t)
}

fn from_json(j: ActionJson) -> Result<Action, String> {
    let action = match j.kind.as_str() {
        "turn" | "look" | "move" | "sidewalk" | "height" => {
            let direction = required(j.direction, "direction", &j.kind)?;
            let kind = MotionKind::from_json(&j.kind, &direction).ok_or_else(|| {
                format!("direction `{direction}` is not one of type `{}`", j.kind)
            })?;
            let (value, field) = if kind.axis().is_angular() {
                (j.degrees, "degrees")
            } else {
                (j.meters, "meters")
            };
            let value = required(value, field, &j.kind)?;
            if value < 0.0 {
                return Err(format!("`{field}` must not be negative, got {value}"));
            }
            let m = Motion::new(kind, value)
                .ok_or_else(|| format!("`{field}` is not a usable magnitude: {value}"))?;
            if let Some(text) = &j.text {
                let parsed = crate::parse::parse(text).map_err(|e| format!("`text`: {e}"))?;
                if parsed != [Action::Motion(m)] {
                    return Err(format!("`text` {text:?} disagrees with the fields ({m})"));
                }
            }
            Action::Motion(m)
        }
        "speech" => {
            let text = required_text(j.text, "speech")?;
            let verb = required(j.verb, "verb", "speech")?;
            let utterance = required(j.utterance, "utterance", "speech")?;
            if verb.trim().is_empty() || utterance.trim().is_empty() {
                return Err("`verb` and `utterance` of a speech must be non-empty".into());
            }
            Action::Speech(Speech {
                verb,
                utterance,
                text,
            })
        }
        "interaction" => {
            let text = required_text(j.text, "interaction")?;
            let preset = required(j.preset, "preset", "interaction")?;
            if preset.trim().is_empty() {
                return Err("`preset` must be non-empty".into());
            }
            Action::Interaction(Interaction { preset, text })
        }
        "manipulation" => {
            let text = required_text(j.text, "manipulation")?;
            let verb = match crate::keywords::KeywordTable::default().classify(&text) {
                crate::keywords::Class::Manipulation(v) => v.to_string(),
                _ => String::new(),
            };
            Action::Manipulation(Manipulation { verb, text })
        }
        "stop" => Action::Stop,
        other => return Err(format!("unknown action type `{other}`")),
    };
    if let Some(route) = j.route
        && route != action.route()
    {
        return Err(format!(
            "route `{route}` disagrees with type `{}` (route `{}`)",
            j.kind,
            action.route()
        ));
    }
    Ok(action)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse::parse;

    fn json(s: &str) -> String {
        serde_json::to_string(&parse(s).unwrap()[0]).unwrap()
    }

    #[test]
    fn design_examples() {
        assert_eq!(
            json("Turn left 30.5 degrees"),
            r#"{"type":"turn","direction":"left","degrees":30.5,"text":"Turn left 30.5 degrees","route":"motion"}"#
        );
        assert_eq!(
            json("Left sidewalk 0.40 meters"),
            r#"{"type":"sidewalk","direction":"left","meters":0.4,"text":"Left sidewalk 0.40 meters","route":"motion"}"#
        );
        assert_eq!(
            json("Rise up 0.12 meters"),
            r#"{"type":"height","direction":"up","meters":0.12,"text":"Rise up 0.12 meters","route":"motion"}"#
        );
        assert_eq!(
            json("Ask \"Where is the bathroom?\""),
            r#"{"type":"speech","verb":"ask","utterance":"Where is the bathroom?","text":"Ask \"Where is the bathroom?\"","route":"speech"}"#
        );
        assert_eq!(
            json("Say hi to the boy"),
            r#"{"type":"interaction","preset":"say_hi","text":"Say hi to the boy","route":"preset"}"#
        );
        assert_eq!(
            json("Pick up the water bottle"),
            r#"{"type":"manipulation","text":"Pick up the water bottle","route":"manipulation"}"#
        );
        assert_eq!(
            json("Stop and no action"),
            r#"{"type":"stop","text":"Stop and no action","route":"stop"}"#
        );
    }

    #[test]
    fn reads_design_form_without_route() {
        let a: Action =
            serde_json::from_str(r#"{"type":"move","direction":"forward","meters":0.26,"text":"Move forward 0.26 meters"}"#)
                .unwrap();
        assert_eq!(a.to_string(), "Move forward 0.26 meters");
        let a: Action = serde_json::from_str(r#"{"type":"stop"}"#).unwrap();
        assert_eq!(a, Action::Stop);
    }

    #[test]
    fn rejects_inconsistent_objects() {
        for (bad, why) in [
            (
                r#"{"type":"turn","direction":"up","degrees":3}"#,
                "direction",
            ),
            (r#"{"type":"turn","direction":"left"}"#, "degrees"),
            (
                r#"{"type":"turn","direction":"left","degrees":-3}"#,
                "negative",
            ),
            (
                r#"{"type":"turn","direction":"left","degrees":30,"text":"Turn right 30 degrees"}"#,
                "disagrees",
            ),
            (r#"{"type":"stop","route":"motion"}"#, "route"),
            (r#"{"type":"jump"}"#, "unknown action type"),
            (r#"{"type":"manipulation","text":""}"#, "non-empty"),
            (r#"{"type":"stop","colour":"red"}"#, "colour"),
        ] {
            let e = serde_json::from_str::<Action>(bad).unwrap_err().to_string();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}

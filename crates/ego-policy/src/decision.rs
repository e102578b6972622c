//! The `Policy` trait and what it returns.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use ego_action::{Action, ParseError};
use ego_context::Sample;
use serde::{Serialize, Serializer};

use crate::error::{Error, Result};

/// Who decides the next actions from an EgoActing sample: the native engine,
/// an HTTP server, an oracle. Object-safe: the runner holds a
/// `Box<dyn Policy + Send>`.
pub trait Policy {
    /// The model's name, as reported in decisions.
    fn model(&self) -> &str;

    /// Asks for the next actions. A transport or server failure is an `Err`;
    /// text that does not parse is returned inside the [`Decision`] (see
    /// [`Decision::actions`]) so that the raw answer is never lost.
    fn decide(&mut self, sample: &Sample) -> Result<Decision>;

    /// A new episode begins with `seed` (the agent passes it before the first
    /// decision). A sampling policy derives one seed per decision step from it
    /// ([`ego_rng::derive_seed`]`(seed, "step", k)`), so runs with different
    /// seeds differ and a rerun with the same seed repeats. Deterministic
    /// policies ignore it.
    fn begin_episode(&mut self, seed: u64) {
        let _ = seed;
    }

    /// Whether this policy decides from the newest frame alone ([`Policy::decide_frame`])
    /// and keeps the episode itself (a server-side session). The agent then builds no
    /// sample: it hands over each camera frame as it came.
    fn wants_frames(&self) -> bool {
        false
    }

    /// Decides from the newest frame of the episode (only asked of a policy whose
    /// [`Policy::wants_frames`] is true).
    fn decide_frame(&mut self, step: &FrameStep) -> Result<Decision> {
        let _ = step;
        Err(crate::Error::Config(format!(
            "policy {} decides from samples, not frames",
            self.model()
        )))
    }
}

/// One camera frame of an episode, for a policy that keeps the episode itself.
#[derive(Debug, Clone)]
pub struct FrameStep {
    /// The episode's instruction.
    pub instruction: std::sync::Arc<str>,
    /// The frame's index in the episode, from 0.
    pub index: u64,
    /// Capture time, seconds since the episode began.
    pub t: f64,
    /// The frame.
    pub image: CameraImage,
    /// Canonical text of the actions executed after the previous frame (`None` for the
    /// first frame; empty when none were).
    pub executed: Option<String>,
}

/// A camera frame as the camera delivered it.
#[derive(Debug, Clone)]
pub enum CameraImage {
    /// Decoded pixels (a simulator's frame).
    Pixels(std::sync::Arc<image::RgbImage>),
    /// The JPEG the camera sent, untouched.
    Jpeg(std::sync::Arc<[u8]>),
}

/// Where the time of one decision went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    /// Rendering the request (images, prompt, JSON body).
    #[serde(rename = "build_ms", serialize_with = "ms")]
    pub build: Duration,
    /// Waiting for the model, retries and backoff included.
    #[serde(rename = "model_ms", serialize_with = "ms")]
    pub model: Duration,
    /// Parsing the answer into actions.
    #[serde(rename = "parse_ms", serialize_with = "ms")]
    pub parse: Duration,
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's serialize_with signature
fn ms<S: Serializer>(d: &Duration, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_f64((d.as_secs_f64() * 1e6).round() / 1e3)
}

impl Timings {
    /// The sum of all phases.
    pub fn total(&self) -> Duration {
        self.build + self.model + self.parse
    }
}

/// One decision: what the model said, what it means, how long it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The model that answered.
    pub model: String,
    /// The model's text, as it came.
    pub raw: String,
    /// The parsed actions, or why the text does not parse.
    pub parsed: std::result::Result<Vec<Action>, ParseError>,
    /// Time spent in each phase.
    pub timings: Timings,
    /// Requests sent (1 without retries).
    pub attempts: u32,
}

impl Decision {
    /// Parses `raw` with the default parser, timing the parse.
    pub fn from_text(
        model: impl Into<String>,
        raw: impl Into<String>,
        build: Duration,
        model_time: Duration,
        attempts: u32,
    ) -> Self {
        let raw = raw.into();
        let start = Instant::now();
        let parsed = ego_action::parse(&raw);
        let timings = Timings {
            build,
            model: model_time,
            parse: start.elapsed(),
        };
        Self {
            model: model.into(),
            raw,
            parsed,
            timings,
            attempts,
        }
    }

    /// The actions, or [`Error::Parse`] with the raw text when it does not parse.
    pub fn actions(&self) -> Result<&[Action]> {
        match &self.parsed {
            Ok(a) => Ok(a),
            Err(e) => Err(Error::Parse {
                raw: self.raw.clone(),
                source: e.clone(),
            }),
        }
    }

    /// The decision as JSON: `{"model", "raw", "actions": [Action JSON] | null,
    /// "parse_error": str | null, "timings": {"build_ms", "model_ms", "parse_ms",
    /// "total_ms"}, "attempts"}`.
    pub fn to_json(&self) -> serde_json::Value {
        let (actions, parse_error) = match &self.parsed {
            Ok(a) => (
                serde_json::to_value(a).unwrap_or(serde_json::Value::Null),
                serde_json::Value::Null,
            ),
            Err(e) => (serde_json::Value::Null, e.to_string().into()),
        };
        let mut timings = serde_json::to_value(self.timings).unwrap_or_default();
        if let Some(t) = timings.as_object_mut() {
            t.insert(
                "total_ms".into(),
                ((self.timings.total().as_secs_f64() * 1e6).round() / 1e3).into(),
            );
        }
        serde_json::json!({
            "model": self.model,
            "raw": self.raw,
            "actions": actions,
            "parse_error": parse_error,
            "timings": timings,
            "attempts": self.attempts,
        })
    }
}

/// A policy that answers a fixed script of texts, one per decision (for
/// tests, demos and replaying logged answers).
#[derive(Debug, Clone)]
pub struct ScriptedPolicy {
    name: String,
    answers: VecDeque<String>,
}

impl ScriptedPolicy {
    /// A policy named `name` answering `answers` in order.
    pub fn new(
        name: impl Into<String>,
        answers: impl IntoIterator<Item = impl Into<String>>,
    ) -> Self {
        Self {
            name: name.into(),
            answers: answers.into_iter().map(Into::into).collect(),
        }
    }
}

impl Policy for ScriptedPolicy {
    fn model(&self) -> &str {
        &self.name
    }

    fn decide(&mut self, sample: &Sample) -> Result<Decision> {
        sample.validate()?;
        let raw = self
            .answers
            .pop_front()
            .ok_or_else(|| Error::Exhausted(self.name.clone()))?;
        Ok(Decision::from_text(
            self.name.clone(),
            raw,
            Duration::ZERO,
            Duration::ZERO,
            0,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Sample {
        Sample::from_json(
            r#"{"instruction":"x","recent":[{"image":"a.jpg","t":0,"actions":null}]}"#,
        )
        .unwrap()
    }

    #[test]
    fn policy_is_object_safe_and_send() {
        let mut p: Box<dyn Policy + Send> = Box::new(ScriptedPolicy::new(
            "script",
            ["Turn left 30 degrees", "Turn left"],
        ));
        let d = p.decide(&sample()).unwrap();
        assert_eq!(
            d.actions().unwrap()[0].to_string(),
            "Turn left 30.0 degrees"
        );
        assert_eq!(d.model, "script");
        // a parse error is returned with the raw text, not hidden
        let d = p.decide(&sample()).unwrap();
        let e = d.actions().unwrap_err();
        assert!(
            matches!(&e, Error::Parse { raw, .. } if raw == "Turn left"),
            "{e}"
        );
        assert!(d.to_json()["parse_error"].is_string());
        assert!(d.to_json()["actions"].is_null());
        assert!(matches!(p.decide(&sample()), Err(Error::Exhausted(_))));
    }

    #[test]
    fn decision_json_shape() {
        let d = Decision::from_text(
            "m",
            "Move forward 0.5 meters",
            Duration::from_micros(1500),
            Duration::from_millis(20),
            1,
        );
        let v = d.to_json();
        assert_eq!(v["actions"][0]["text"], "Move forward 0.50 meters");
        assert_eq!(v["timings"]["build_ms"], 1.5);
        assert_eq!(v["timings"]["model_ms"], 20.0);
        assert!(v["timings"]["total_ms"].as_f64().unwrap() >= 21.5);
        assert_eq!(v["attempts"], 1);
        assert!(v["parse_error"].is_null());
    }
}

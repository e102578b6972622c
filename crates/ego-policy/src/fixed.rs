//! Policies that need no model and no simulator, so a robot can run them:
//! a constant answer (`stop`), a replay of logged answers, and one loaded
//! model shared by every episode.

use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use ego_context::Sample;

use crate::decision::{Decision, FrameStep, Policy, ScriptedPolicy};
use crate::error::{Error, Result};

/// A policy that always answers the same text (`stop` answers `Stop and no
/// action`; the benchmark's `forward` answers `Move forward 5.00 meters`).
#[derive(Debug, Clone)]
pub struct ConstantPolicy {
    name: String,
    text: String,
}

impl ConstantPolicy {
    /// A policy named `name` that always answers `text`.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> ConstantPolicy {
        ConstantPolicy {
            name: name.into(),
            text: text.into(),
        }
    }

    /// The `stop` policy: `Stop and no action` at once.
    pub fn stop() -> ConstantPolicy {
        ConstantPolicy::new("stop", ego_action::STOP_TEXT)
    }
}

impl Policy for ConstantPolicy {
    fn model(&self) -> &str {
        &self.name
    }

    fn decide(&mut self, _sample: &Sample) -> Result<Decision> {
        Ok(Decision::from_text(
            self.name.clone(),
            self.text.clone(),
            Duration::ZERO,
            Duration::ZERO,
            1,
        ))
    }
}

impl ScriptedPolicy {
    /// `replay:FILE`: one logged answer per non-empty line of `path`, in order.
    pub fn from_file(path: &Path) -> Result<ScriptedPolicy> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let lines: Vec<String> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(str::to_string)
            .collect();
        Ok(ScriptedPolicy::new(
            format!("replay:{}", path.display()),
            lines,
        ))
    }
}

/// A policy behind a lock, so one loaded model serves every episode.
#[derive(Clone)]
pub struct SharedPolicy {
    name: String,
    stochastic: bool,
    inner: Arc<Mutex<Box<dyn Policy + Send>>>,
}

impl std::fmt::Debug for SharedPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SharedPolicy")
            .field("name", &self.name)
            .field("stochastic", &self.stochastic)
            .finish_non_exhaustive()
    }
}

impl SharedPolicy {
    /// Shares `policy` under `name`; `stochastic` when it samples.
    pub fn new(
        name: impl Into<String>,
        stochastic: bool,
        policy: Box<dyn Policy + Send>,
    ) -> SharedPolicy {
        SharedPolicy {
            name: name.into(),
            stochastic,
            inner: Arc::new(Mutex::new(policy)),
        }
    }

    /// Whether two runs can differ.
    pub fn is_stochastic(&self) -> bool {
        self.stochastic
    }
}

impl Policy for SharedPolicy {
    fn model(&self) -> &str {
        &self.name
    }

    fn decide(&mut self, sample: &Sample) -> Result<Decision> {
        self.inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .decide(sample)
    }

    fn begin_episode(&mut self, seed: u64) {
        self.inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .begin_episode(seed);
    }

    fn wants_frames(&self) -> bool {
        self.inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .wants_frames()
    }

    fn decide_frame(&mut self, step: &FrameStep) -> Result<Decision> {
        self.inner
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .decide_frame(step)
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
    fn stop_always_stops_and_replay_reads_lines() {
        let mut p = ConstantPolicy::stop();
        for _ in 0..3 {
            assert_eq!(p.decide(&sample()).unwrap().raw, "Stop and no action");
        }
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("log.txt");
        std::fs::write(&file, "Turn left 10 degrees\n\n  Stop  \n").unwrap();
        let mut p = ScriptedPolicy::from_file(&file).unwrap();
        assert_eq!(p.decide(&sample()).unwrap().raw, "Turn left 10 degrees");
        assert_eq!(p.decide(&sample()).unwrap().raw, "Stop");
        assert!(p.decide(&sample()).is_err());
        let e = ScriptedPolicy::from_file(&dir.path().join("missing")).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }
}

//! The G1's skills: speech through a [`Speaker`], preset interactions from a
//! [`PresetTable`], manipulation through a [`Manipulator`].

use std::sync::Arc;

use ego_action::{Interaction, Manipulation, Speech};
use ego_runtime::{SkillOutcome, Skills, StopHandle};

use crate::api::{ARM_RELEASE, arm_action};
use crate::body::Arming;
use crate::presets::PresetTable;
use crate::rpc::{Rpc, call_ok};
use crate::speech::Speaker;
use ego_runtime::Clock;

/// Longest utterance the robot speaks, characters: about 40 s at espeak-ng's 160 words
/// a minute (an EgoActing question or greeting is a sentence).
pub const MAX_UTTERANCE_CHARS: usize = 600;

/// Runs a manipulation command to its end (a VLA on the arms and hands).
pub trait Manipulator: Send {
    /// Runs `task` (the NLA text, e.g. `Pick up the cup`).
    fn run(&mut self, task: &str) -> crate::Result<SkillOutcome>;
}

/// The skills of a G1.
pub struct G1Skills {
    rpc: Arc<dyn Rpc>,
    clock: Arc<dyn Clock>,
    speaker: Box<dyn Speaker>,
    presets: PresetTable,
    manipulator: Option<Box<dyn Manipulator>>,
    timeout_s: f64,
    arming: Arming,
    stop: StopHandle,
}

impl G1Skills {
    /// Skills whose presets go through `rpc`, waiting up to `timeout_s` per reply. Presets
    /// and manipulation move the arms, so they run only while `arming` says the body is
    /// armed (the body's own, [`crate::G1Body::arming`]); speech always runs. A preset
    /// ends within 10 ms of `stop` being raised (the body's stop handle,
    /// `ego_runtime::Body::stop_handle`), releasing the arm (arm action 99) if it moved it.
    pub fn new(
        rpc: Arc<dyn Rpc>,
        clock: Arc<dyn Clock>,
        speaker: Box<dyn Speaker>,
        presets: PresetTable,
        timeout_s: f64,
        arming: Arming,
        stop: StopHandle,
    ) -> G1Skills {
        G1Skills {
            rpc,
            clock,
            speaker,
            presets,
            manipulator: None,
            timeout_s,
            arming,
            stop,
        }
    }

    /// A preset stopped after `sent` of its requests: the arm released if one moved it.
    fn stopped(&self, preset: &str, sent: usize, moved_arm: bool, cause: &str) -> SkillOutcome {
        let what = format!("preset `{preset}` stopped after {sent} requests ({cause})");
        if !moved_arm {
            return SkillOutcome::failed(what);
        }
        match call_ok(self.rpc.as_ref(), &arm_action(ARM_RELEASE), self.timeout_s) {
            Ok(_) => SkillOutcome::failed(format!("{what}; the arm released")),
            Err(e) => SkillOutcome::failed(format!("{what}; releasing the arm failed: {e}")),
        }
    }

    /// Why an arm motion is refused now, if it is.
    fn disarmed(&self, what: &str) -> Option<SkillOutcome> {
        (!self.arming.is_armed()).then(|| {
            SkillOutcome::failed(format!(
                "{what} refused: the body is disarmed (no --enable, or a fault disarmed it)"
            ))
        })
    }

    /// Adds the manipulation policy.
    #[must_use]
    pub fn with_manipulator(mut self, m: Box<dyn Manipulator>) -> G1Skills {
        self.manipulator = Some(m);
        self
    }
}

impl Skills for G1Skills {
    fn speak(&mut self, speech: &Speech) -> ego_runtime::Result<SkillOutcome> {
        let verb = speech.verb();
        let chars = speech.utterance().chars().count();
        if chars > MAX_UTTERANCE_CHARS {
            // The model's text is untrusted: a 64 KiB answer would talk for an hour.
            return Ok(SkillOutcome::failed(format!(
                "{verb}: an utterance of {chars} characters is over the {MAX_UTTERANCE_CHARS} the robot says at once"
            )));
        }
        Ok(match self.speaker.say(speech.utterance()) {
            Ok(how) => SkillOutcome::ok(format!("{verb}: {how}")),
            Err(e) => SkillOutcome::failed(e.to_string()),
        })
    }

    fn interact(&mut self, interaction: &Interaction) -> ego_runtime::Result<SkillOutcome> {
        let (preset, text) = (interaction.preset(), interaction.text());
        let Some(steps) = self.presets.get(preset) else {
            return Ok(SkillOutcome::failed(format!(
                "no G1 preset mapped for `{preset}` ({text})"
            )));
        };
        // Checked once, before the first request: a preset that has begun runs to its
        // end, whose request puts the arm back down (release, 99), unless it is stopped.
        if let Some(refused) = self.disarmed(&format!("preset `{preset}`")) {
            return Ok(refused);
        }
        let mut moved_arm = false;
        for (sent, step) in steps.iter().enumerate() {
            if let Some(cause) = self.stop.cause() {
                return Ok(self.stopped(preset, sent, moved_arm, &cause.to_string()));
            }
            if let Err(e) = call_ok(self.rpc.as_ref(), &step.request(), self.timeout_s) {
                return Ok(SkillOutcome::failed(format!("preset `{preset}`: {e}")));
            }
            moved_arm |= step.service == "arm";
            if let Some(cause) = self
                .stop
                .sleep_unless_raised(self.clock.as_ref(), step.wait_s)
            {
                return Ok(self.stopped(preset, sent + 1, moved_arm, &cause.to_string()));
            }
        }
        Ok(SkillOutcome::ok(format!(
            "preset {preset} ({} requests)",
            steps.len()
        )))
    }

    fn manipulate(&mut self, manipulation: &Manipulation) -> ego_runtime::Result<SkillOutcome> {
        if let Some(refused) = self.disarmed(&format!("`{}`", manipulation.text())) {
            return Ok(refused);
        }
        match &mut self.manipulator {
            Some(m) => Ok(m
                .run(manipulation.text())
                .unwrap_or_else(|e| SkillOutcome::failed(e.to_string()))),
            None => Ok(SkillOutcome::failed(
                "no manipulation policy configured (--gr00t)",
            )),
        }
    }
}

//! Text to speech: espeak-ng (a local process: plays, or writes WAV files) or
//! the G1's voice service (TtsMaker, 1001).

use std::io::Read as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::api::tts;
use crate::error::{Error, Result};
use crate::rpc::{Rpc, call_ok};

/// Says text.
pub trait Speaker: Send {
    /// Speaks `text`; returns what was done (for the skill record).
    fn say(&mut self, text: &str) -> Result<String>;
}

/// espeak-ng as a process. With `wav_dir` it writes `utterance-NNNN.wav`
/// there instead of playing.
#[derive(Debug, Clone)]
pub struct Espeak {
    /// The program (default `espeak-ng`).
    pub program: String,
    /// The voice (`-v`), e.g. `en-us`.
    pub voice: String,
    /// Words per minute (`-s`).
    pub words_per_minute: u32,
    /// Write WAV files here instead of playing.
    pub wav_dir: Option<PathBuf>,
    /// Longest an utterance may take, seconds; past it the process is killed (it
    /// runs while the executor's watchdog is disarmed for the skill).
    pub timeout_s: f64,
    count: u32,
}

impl Espeak {
    /// espeak-ng, US English, 160 words per minute, playing aloud.
    pub fn new() -> Espeak {
        Espeak {
            program: "espeak-ng".into(),
            voice: "en-us".into(),
            words_per_minute: 160,
            wav_dir: None,
            timeout_s: 60.0,
            count: 0,
        }
    }

    /// Writes WAV files into `dir` instead of playing.
    #[must_use]
    pub fn to_wav_dir(mut self, dir: PathBuf) -> Espeak {
        self.wav_dir = Some(dir);
        self
    }
}

impl Default for Espeak {
    fn default() -> Espeak {
        Espeak::new()
    }
}

impl Speaker for Espeak {
    fn say(&mut self, text: &str) -> Result<String> {
        let mut cmd = Command::new(&self.program);
        cmd.args(["-v", &self.voice, "-s", &self.words_per_minute.to_string()]);
        let wav = self.wav_dir.as_ref().map(|d| {
            self.count += 1;
            d.join(format!("utterance-{:04}.wav", self.count))
        });
        if let Some(w) = &wav {
            cmd.arg("-w").arg(w);
        }
        // `--` so an utterance starting with '-' is not an option.
        cmd.arg("--").arg(text);
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return Err(Error::Speech(format!(
                "espeak timeout_s must be a positive number of seconds, got {}",
                self.timeout_s
            )));
        }
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                Error::Speech(format!(
                    "cannot run `{}`: {e} (install espeak-ng)",
                    self.program
                ))
            })?;
        let status = wait_within(&mut child, self.timeout_s)
            .map_err(|e| Error::Speech(format!("`{}`: {e}", self.program)))?;
        if !status.success() {
            let mut stderr = Vec::new();
            if let Some(mut pipe) = child.stderr.take() {
                // espeak-ng's messages are a line or two; read no more than a page
                let _ = (&mut pipe).take(4096).read_to_end(&mut stderr);
            }
            return Err(Error::Speech(format!(
                "`{}` exited with {status}: {}",
                self.program,
                String::from_utf8_lossy(&stderr).trim()
            )));
        }
        Ok(match wav {
            Some(w) => format!("espeak-ng wrote {}", w.display()),
            None => "espeak-ng spoke".into(),
        })
    }
}

/// Waits for `child` at most `timeout_s` seconds (polled every 10 ms); past it the
/// child is killed and reaped. Wall time, not the skills' clock: the process speaks
/// in real time whatever clock drives the agent.
fn wait_within(
    child: &mut std::process::Child,
    timeout_s: f64,
) -> std::io::Result<std::process::ExitStatus> {
    let limit = Duration::try_from_secs_f64(timeout_s).unwrap_or(Duration::MAX); // checked > 0
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(status);
        }
        if start.elapsed() >= limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                format!("still speaking after {timeout_s} s: stopped"),
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The G1's own voice service.
pub struct VoiceService {
    rpc: Arc<dyn Rpc>,
    speaker_id: i64,
    index: i64,
    timeout_s: f64,
}

impl VoiceService {
    /// TtsMaker through `rpc` with `speaker_id` (0 is the SDK examples' default).
    pub fn new(rpc: Arc<dyn Rpc>, speaker_id: i64, timeout_s: f64) -> VoiceService {
        VoiceService {
            rpc,
            speaker_id,
            index: 0,
            timeout_s,
        }
    }
}

impl Speaker for VoiceService {
    fn say(&mut self, text: &str) -> Result<String> {
        self.index += 1;
        call_ok(
            self.rpc.as_ref(),
            &tts(self.index, self.speaker_id, text),
            self.timeout_s,
        )?;
        Ok("G1 voice service".into())
    }
}

/// Speech off: every utterance is logged and reported as not spoken.
#[derive(Debug, Default, Clone, Copy)]
pub struct Mute;

impl Speaker for Mute {
    fn say(&mut self, text: &str) -> Result<String> {
        tracing::info!(text, "speech is off");
        Err(Error::Speech(
            "speech is off (no backend configured)".into(),
        ))
    }
}

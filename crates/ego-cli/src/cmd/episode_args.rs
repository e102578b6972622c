//! Options shared by `egoactor run` and `egoactor bench`: the policy and the
//! agent/executor settings.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use ego_policy::{
    ConstantPolicy, HttpConfig, HttpPolicy, Policy, ScriptedPolicy, SessionPolicy, SharedPolicy,
};
use ego_qwen3vl::{GenerateOptions, NativePolicy};
use ego_runtime::{AgentConfig, DecisionBudget, MotionMode};
use ego_sim::{NoiseMode, PolicySpec};

use super::bounds::in_range;

/// Which policy decides.
#[derive(clap::Args, Debug)]
pub struct PolicyArgs {
    /// oracle, stop, random, forward (always "Move forward 5.00 meters"),
    /// replay:FILE (one decision per line), http (an OpenAI-compatible
    /// server: --endpoint and --model), session (EgoActing sessions on
    /// `egoactor serve`, one frame up per step: --endpoint and --model), or
    /// native (Qwen3-VL in this process: --model-dir, optionally --lora).
    #[arg(long, required = true)]
    pub policy: Option<String>,
    /// Base URL of the server for `--policy http`, e.g. `http://127.0.0.1:8000/v1`.
    #[arg(long, value_name = "URL")]
    pub endpoint: Option<String>,
    /// Model name for `--policy http`.
    #[arg(long)]
    pub model: Option<String>,
    /// Environment variable holding the API key for `--policy http`.
    #[arg(long, value_name = "VAR")]
    pub api_key_env: Option<String>,
    /// Sampling temperature for `--policy http` and `native`.
    #[arg(long, default_value_t = 0.2, value_parser = in_range(0.0, 2.0))]
    pub temperature: f64,
    /// Time budget of one decision, seconds (the body stops when it passes).
    #[arg(long, default_value_t = 30.0, value_parser = in_range(0.05, 86_400.0))]
    pub decide_timeout: f64,
    /// Hugging Face Qwen3-VL checkpoint folder for `--policy native`.
    #[arg(long, value_name = "DIR")]
    pub model_dir: Option<PathBuf>,
    /// PEFT adapter folder (low-rank weights) merged into `--model-dir`.
    #[arg(long, value_name = "DIR")]
    pub lora: Option<PathBuf>,
    /// Most tokens one native decision may generate.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub max_new_tokens: u32,
    /// Run the native model on the CPU even when CUDA is available.
    #[arg(long)]
    pub cpu: bool,
    /// The native model's compute dtype.
    #[arg(long, value_enum, default_value_t = super::generate::ModelDtype::Auto)]
    pub dtype: super::generate::ModelDtype,
}

impl PolicyArgs {
    /// The `--policy` given (clap requires it, unless a subcommand such as `bench merge`
    /// runs instead).
    pub fn name(&self) -> Option<&str> {
        self.policy.as_deref().filter(|p| !p.is_empty())
    }

    /// The policy of a simulated episode or benchmark.
    pub fn spec(&self) -> anyhow::Result<PolicySpec> {
        Ok(match self.policy.as_deref().unwrap_or_default() {
            "http" => PolicySpec::Http(self.http_config()?),
            "session" => PolicySpec::Session(self.http_config()?),
            "native" => PolicySpec::Shared(self.native()?),
            other => PolicySpec::parse_simple(other)?,
        })
    }

    /// The policy of a robot episode: one that needs no simulator (http,
    /// native, replay:FILE or stop), built without the benchmark.
    pub fn robot_policy(&self) -> anyhow::Result<Box<dyn Policy + Send>> {
        Ok(match self.policy.as_deref().unwrap_or_default() {
            "http" => Box::new(HttpPolicy::new(self.http_config()?)?),
            // EgoActing sessions: the camera's JPEG goes up untouched, once.
            "session" => Box::new(SessionPolicy::new(self.http_config()?)?),
            // The native engine in this process (a GPU build on the robot's computer).
            "native" => Box::new(self.native()?),
            "stop" => Box::new(ConstantPolicy::stop()),
            other => match other.strip_prefix("replay:") {
                Some(path) if !path.is_empty() => {
                    Box::new(ScriptedPolicy::from_file(Path::new(path))?)
                }
                _ => anyhow::bail!(
                    "--policy {other} needs the simulator; on a robot use http, session, native, replay:FILE or stop"
                ),
            },
        })
    }

    fn http_config(&self) -> anyhow::Result<HttpConfig> {
        let endpoint = self
            .endpoint
            .clone()
            .context("--policy http and session need --endpoint URL")?;
        let model = self
            .model
            .clone()
            .context("--policy http and session need --model NAME")?;
        let mut c = HttpConfig::new(endpoint, model);
        c.api_key_env.clone_from(&self.api_key_env);
        c.temperature = self.temperature;
        // In range: clap checked 0.05..=86400 s.
        c.timeout = Duration::from_secs_f64(self.decide_timeout.max(0.1));
        Ok(c)
    }

    fn native(&self) -> anyhow::Result<SharedPolicy> {
        let dir = self
            .model_dir
            .as_deref()
            .context("--policy native needs --model-dir DIR")?;
        let engine = super::generate::load(&super::generate::EngineChoice {
            model_dir: dir,
            lora: self.lora.as_deref(),
            cpu: self.cpu,
            dtype: self.dtype,
        })?;
        let options = GenerateOptions {
            temperature: self.temperature,
            max_new_tokens: self.max_new_tokens as usize,
            ..GenerateOptions::default()
        };
        let policy = NativePolicy::new(engine, options);
        let name = format!("native:{}", dir.display());
        Ok(SharedPolicy::new(
            name,
            self.temperature > 0.0,
            Box::new(policy),
        ))
    }
}

/// How the agent runs episodes.
#[derive(clap::Args, Debug)]
pub struct AgentArgs {
    /// Decisions before an episode is cut off.
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub max_steps: u32,
    /// merged (a turn then a move become one arc, as the paper's deployment) or sequential.
    #[arg(long, default_value = "merged")]
    pub motion: String,
    /// Factor on forward distances (the paper's G1 uses 1.2).
    #[arg(long, default_value_t = 1.0, value_parser = in_range(0.1, 3.0))]
    pub forward_factor: f64,
    /// Actuation noise of the simulated body: off or paper (about 5 cm and 5 degrees).
    #[arg(long, default_value = "off")]
    pub noise: String,
    /// The oldest decision acted on, seconds from its camera frame to its answer; an
    /// older one stops the body and ends the episode (a simulated episode's clock
    /// stands still while the policy thinks).
    #[arg(long, default_value_t = 5.0, value_parser = in_range(0.001, 86_400.0))]
    pub max_decision_age: f64,
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// How much one decision may make the body do; the rest of an answer is
/// dropped, the step records the cut, and the agent asks again.
#[derive(clap::Args, Debug, Clone, Copy)]
#[allow(clippy::struct_field_names)] // the fields are the flags: --max-...-per-decision
pub struct BudgetArgs {
    /// Most actions executed from one answer of the model.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(1..=64))]
    pub max_actions_per_decision: u8,
    /// Most metres one answer may move the body (forward, backward, sideways, height).
    #[arg(long, default_value_t = 5.0, value_parser = in_range(0.01, 50.0))]
    pub max_meters_per_decision: f64,
    /// Most degrees one answer may turn the body and head.
    #[arg(long, default_value_t = 360.0, value_parser = in_range(0.1, 3600.0))]
    pub max_degrees_per_decision: f64,
    /// Most seconds of motion one answer may command.
    #[arg(long, default_value_t = 20.0, value_parser = in_range(0.1, 600.0))]
    pub max_seconds_per_decision: f64,
}

impl BudgetArgs {
    /// The executor's decision budget.
    pub fn budget(&self) -> DecisionBudget {
        DecisionBudget {
            max_actions: usize::from(self.max_actions_per_decision),
            max_meters: self.max_meters_per_decision,
            max_degrees: self.max_degrees_per_decision,
            max_seconds: self.max_seconds_per_decision,
        }
    }
}

impl AgentArgs {
    pub fn config(&self, decide_timeout_s: f64) -> anyhow::Result<AgentConfig> {
        let mut c = AgentConfig {
            max_steps: self.max_steps,
            decide_timeout_s,
            max_decision_age_s: self.max_decision_age,
            ..AgentConfig::default()
        };
        c.executor.planner.mode = self.motion.parse::<MotionMode>()?;
        c.executor.planner.forward_factor = self.forward_factor;
        c.executor.budget = self.budget.budget();
        Ok(c)
    }

    pub fn noise(&self) -> anyhow::Result<NoiseMode> {
        match self.noise.as_str() {
            "off" => Ok(NoiseMode::Off),
            "paper" => Ok(NoiseMode::Paper),
            other => anyhow::bail!("unknown --noise `{other}` (expected off or paper)"),
        }
    }
}

/// Which camera frames an episode keeps on disk.
#[derive(clap::Args, Debug)]
pub struct FramesArgs {
    /// Also save every camera frame as PNG.
    #[arg(long)]
    pub save_frames: bool,
    /// With --save-frames, also write each episode's frames as one animated WebP
    /// (`episode.webp`, lossy VP8, loops).
    #[arg(long, requires = "save_frames")]
    pub video: bool,
    /// How long the video shows each frame (one frame per decision step), ms.
    #[arg(long, default_value_t = ego_eval::Video::default().frame_ms, requires = "video",
          value_parser = clap::value_parser!(u32).range(
              i64::from(ego_eval::Video::MIN_FRAME_MS)..=i64::from(ego_eval::Video::MAX_FRAME_MS)))]
    pub video_frame_ms: u32,
    /// VP8 quality of the video, 0–100.
    #[arg(long, default_value_t = ego_eval::Video::default().quality, requires = "video",
          value_parser = clap::value_parser!(u8).range(0..=100))]
    pub video_quality: u8,
}

impl FramesArgs {
    /// The video settings, when `--video` asked for one.
    pub fn video(&self) -> Option<ego_eval::Video> {
        self.video.then_some(ego_eval::Video {
            frame_ms: self.video_frame_ms,
            quality: self.video_quality,
        })
    }
}

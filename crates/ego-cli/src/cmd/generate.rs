//! `egoactor generate`: run the native Qwen3-VL engine on one request.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

use super::bounds::in_range;
use ego_context::{ImageOptions, Prompt, Sample};
use ego_qwen3vl::{DType, Device, Engine, GenerateOptions, LoadOptions, Message};

/// Loads a Hugging Face Qwen3-VL checkpoint (and a PEFT low-rank adapter) and answers one
/// chat request or EgoActing sample in-process; prints the text, or with `--json`
/// `{"tokens", "text", "prompt_tokens", "image_tokens", "grid_thw", "first_token_top", "finish_reason",
/// "timings"}`.
#[derive(clap::Args)]
pub struct Args {
    /// The checkpoint folder (config.json, safetensors, tokenizer.json, chat template,
    /// `preprocessor_config.json`).
    #[arg(long, value_name = "DIR")]
    pub model_dir: PathBuf,
    /// A PEFT low-rank adapter folder, merged into the weights at load time.
    #[arg(long, value_name = "DIR")]
    pub lora: Option<PathBuf>,
    /// An OpenAI chat request body, or `{"messages": [...]}`; image paths are relative to
    /// its folder.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with = "sample",
        required_unless_present = "sample"
    )]
    pub messages: Option<PathBuf>,
    /// An EgoActing sample JSON, rendered with the bundled prompt.
    #[arg(long, value_name = "FILE")]
    pub sample: Option<PathBuf>,
    /// Most tokens to generate.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u64).range(1..=1 << 20))]
    pub max_new_tokens: u64,
    /// Sampling temperature; 0 is greedy.
    #[arg(long, default_value_t = 0.2, value_parser = in_range(0.0, 2.0))]
    pub temperature: f64,
    /// Nucleus mass, in (0, 1] (a number at most 1e-9 is refused as 0).
    #[arg(long, default_value_t = 1.0, value_parser = in_range(1e-9, 1.0))]
    pub top_p: f64,
    /// Candidates kept (0: all).
    #[arg(long, default_value_t = 0)]
    pub top_k: usize,
    /// Sampler seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Run on the CPU even when built with CUDA.
    #[arg(long)]
    pub cpu: bool,
    /// Compute dtype of the weights and activations.
    #[arg(long, value_enum, default_value_t = ModelDtype::Auto)]
    pub dtype: ModelDtype,
    /// Generate exactly `--max-new-tokens` tokens, past the end-of-turn token (for
    /// benchmarks: a random-weight model stops anywhere).
    #[arg(long)]
    pub ignore_eos: bool,
    /// Answer the request this many more times after a warm-up, each with the vision
    /// cache cleared (cold) and then warm, and print the timings' p50 and p90 as JSON
    /// instead of the answer.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: Option<u32>,
}

/// `--dtype`: the engine's precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelDtype {
    /// f32 on the CPU, bf16 on CUDA.
    Auto,
    /// 32-bit floats.
    F32,
    /// bfloat16: weights and activations on CUDA; on the CPU the matrices are stored
    /// in bf16 (half the memory) and the arithmetic is f32.
    Bf16,
    /// IEEE half precision.
    F16,
}

impl ModelDtype {
    /// The engine's dtype; `None` lets it choose by device.
    pub fn dtype(self) -> Option<DType> {
        match self {
            ModelDtype::Auto => None,
            ModelDtype::F32 => Some(DType::F32),
            ModelDtype::Bf16 => Some(DType::BF16),
            ModelDtype::F16 => Some(DType::F16),
        }
    }
}

/// How to load an engine: the options every command that runs the native model shares.
#[derive(Debug, Clone)]
pub struct EngineChoice<'a> {
    /// The checkpoint folder.
    pub model_dir: &'a Path,
    /// A low-rank adapter (`LoRA`) to merge.
    pub lora: Option<&'a Path>,
    /// CPU even with CUDA.
    pub cpu: bool,
    /// Compute dtype.
    pub dtype: ModelDtype,
}

/// The device a command runs on: CUDA 0 when built with `cuda` and present, else CPU.
pub fn device(cpu: bool) -> anyhow::Result<Device> {
    if cpu {
        return Ok(Device::Cpu);
    }
    Device::cuda_if_available(0).context("cannot open the CUDA device")
}

/// Loads the engine `choice` names, with the default vision-feature cache.
pub fn load(choice: &EngineChoice<'_>) -> anyhow::Result<Engine> {
    let d = LoadOptions::default();
    load_with(choice, d.vision_cache, d.vision_cache_bytes)
}

/// [`load`] with a vision-feature cache of at most `vision_cache` frames and
/// `vision_cache_bytes` of features.
pub fn load_with(
    choice: &EngineChoice<'_>,
    vision_cache: usize,
    vision_cache_bytes: u64,
) -> anyhow::Result<Engine> {
    let options = LoadOptions {
        lora: choice.lora.map(Path::to_path_buf),
        device: device(choice.cpu)?,
        dtype: choice.dtype.dtype(),
        vision_cache,
        vision_cache_bytes,
        ..LoadOptions::default()
    };
    Engine::load(choice.model_dir, &options)
        .with_context(|| format!("loading {}", choice.model_dir.display()))
}

fn read_messages(path: &Path) -> anyhow::Result<Vec<Message>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let request = ego_context::ChatRequest::from_json(text.as_bytes())
        .with_context(|| format!("parsing {}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let max_pixels = ego_context::ImageOptions::default().max_pixels;
    Ok(ego_qwen3vl::messages_from_chat(
        &request,
        Some(base),
        max_pixels,
    )?)
}

impl Args {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        let messages = match (&self.messages, &self.sample) {
            (Some(m), _) => read_messages(m)?,
            (None, Some(s)) => {
                let sample = Sample::read(s).with_context(|| format!("reading {}", s.display()))?;
                ego_qwen3vl::sample_messages(&sample, &Prompt::default(), &ImageOptions::default())?
            }
            (None, None) => anyhow::bail!("give --messages or --sample"),
        };
        let mut engine = load(&EngineChoice {
            model_dir: &self.model_dir,
            lora: self.lora.as_deref(),
            cpu: self.cpu,
            dtype: self.dtype,
        })?;
        let options = GenerateOptions {
            max_new_tokens: usize::try_from(self.max_new_tokens)?,
            temperature: self.temperature,
            top_p: self.top_p,
            top_k: self.top_k,
            seed: self.seed,
            stop_at_eos: !self.ignore_eos,
        };
        let mut out = std::io::stdout().lock();
        if let Some(n) = self.repeat {
            let report = super::generate_repeat::repeat(&mut engine, &messages, &options, n)?;
            serde_json::to_writer(&mut out, &report)?;
            writeln!(out)?;
            return Ok(());
        }
        let g = engine.generate(&messages, &options)?;
        if self.json {
            serde_json::to_writer(&mut out, &g)?;
            writeln!(out)?;
        } else {
            // Model text on a terminal: control sequences are escaped.
            writeln!(out, "{}", ego_action::escape_controls(&g.text))?;
        }
        Ok(())
    }
}

//! Serde mirrors of the Hugging Face JSON files: `config.json` (transformers 4.57 and 5.x
//! forms), `generation_config.json`, `preprocessor_config.json` and PEFT's
//! `adapter_config.json`.

use std::path::Path;

use candle_nn::Activation;
use serde::Deserialize;

use crate::error::{Error, Result};

pub(crate) fn read_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &'static str,
) -> Result<T> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(Error::Missing {
                what,
                path: path.to_path_buf(),
            });
        }
        Err(e) => return Err(Error::io(path, e)),
    };
    serde_json::from_str(&text).map_err(|e| Error::Json {
        what,
        message: e.to_string(),
        path: path.to_path_buf(),
    })
}

/// RoPE settings: `rope_parameters` (transformers 5.x) or `rope_scaling` (4.57, with
/// `rope_theta` beside it).
#[derive(Debug, Clone, Default, Deserialize)]
pub struct RopeParameters {
    /// `default` is the only type Qwen3-VL uses; others are refused.
    #[serde(default, alias = "type")]
    pub rope_type: Option<String>,
    /// Base of the inverse frequencies (5.x form).
    #[serde(default)]
    pub rope_theta: Option<f64>,
    /// Frequencies per axis (t, h, w); sums to head_dim / 2.
    #[serde(default)]
    pub mrope_section: Option<Vec<usize>>,
    /// Always true for Qwen3-VL (transformers ignores the flag).
    #[serde(default)]
    pub mrope_interleaved: Option<bool>,
}

/// One id or several (`eos_token_id` is either).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum TokenIds {
    /// A single id.
    One(u32),
    /// A list of ids.
    Many(Vec<u32>),
}

impl TokenIds {
    /// The ids as a list.
    pub fn to_vec(&self) -> Vec<u32> {
        match self {
            Self::One(i) => vec![*i],
            Self::Many(v) => v.clone(),
        }
    }
}

fn default_silu() -> Activation {
    Activation::Silu
}
fn default_eps() -> f64 {
    1e-6
}

/// The language model's `text_config`.
#[derive(Debug, Clone, Deserialize)]
pub struct TextConfig {
    /// Embedding rows.
    pub vocab_size: usize,
    /// Model width.
    pub hidden_size: usize,
    /// MLP width.
    pub intermediate_size: usize,
    /// Decoder layers.
    pub num_hidden_layers: usize,
    /// Query heads.
    pub num_attention_heads: usize,
    /// Key/value heads (grouped-query attention).
    pub num_key_value_heads: usize,
    /// Head width; `hidden_size / num_attention_heads` when absent.
    #[serde(default)]
    pub head_dim: Option<usize>,
    /// MLP activation.
    #[serde(default = "default_silu")]
    pub hidden_act: Activation,
    /// Longest context the model was trained for.
    #[serde(default)]
    pub max_position_embeddings: Option<usize>,
    /// RMSNorm epsilon.
    #[serde(default = "default_eps")]
    pub rms_norm_eps: f64,
    /// 4.57 form: the RoPE base.
    #[serde(default)]
    pub rope_theta: Option<f64>,
    /// 4.57 form: M-RoPE sections.
    #[serde(default)]
    pub rope_scaling: Option<RopeParameters>,
    /// 5.x form: base and sections together.
    #[serde(default)]
    pub rope_parameters: Option<RopeParameters>,
    /// Bias on q/k/v/o projections.
    #[serde(default)]
    pub attention_bias: bool,
    /// Some configs keep the tying flag here.
    #[serde(default)]
    pub tie_word_embeddings: Option<bool>,
    /// End-of-sequence ids.
    #[serde(default)]
    pub eos_token_id: Option<TokenIds>,
}

impl TextConfig {
    /// Head width.
    pub fn head_dim(&self) -> usize {
        self.head_dim
            .unwrap_or(self.hidden_size / self.num_attention_heads.max(1))
    }

    fn rope(&self) -> Option<&RopeParameters> {
        self.rope_parameters.as_ref().or(self.rope_scaling.as_ref())
    }

    /// The RoPE base, from whichever form the config uses (transformers' default 5e6).
    pub fn rope_theta(&self) -> f64 {
        self.rope_parameters
            .as_ref()
            .and_then(|r| r.rope_theta)
            .or(self.rope_theta)
            .or(self.rope_scaling.as_ref().and_then(|r| r.rope_theta))
            .unwrap_or(5_000_000.0)
    }

    /// M-RoPE sections (t, h, w), transformers' default `[24, 20, 20]`.
    pub fn mrope_section(&self) -> Vec<usize> {
        self.rope()
            .and_then(|r| r.mrope_section.clone())
            .unwrap_or_else(|| vec![24, 20, 20])
    }

    fn validate(&self) -> Result<()> {
        if let Some(t) = self.rope().and_then(|r| r.rope_type.as_deref())
            && t != "default"
            && t != "mrope"
        {
            return Err(Error::Unsupported(format!(
                "text rope_type {t:?} (only \"default\" M-RoPE)"
            )));
        }
        for (field, v) in [
            ("vocab_size", self.vocab_size),
            ("hidden_size", self.hidden_size),
            ("intermediate_size", self.intermediate_size),
            ("head_dim", self.head_dim()),
        ] {
            if !(1..=MAX_WIDTH).contains(&v) {
                return Err(Error::Unsupported(format!(
                    "text {field} {v} (1 to {MAX_WIDTH})"
                )));
            }
        }
        if !self.head_dim().is_multiple_of(2) {
            return Err(Error::Unsupported(format!(
                "text head_dim {} is odd (rotary halves)",
                self.head_dim()
            )));
        }
        positive("text rms_norm_eps", self.rms_norm_eps)?;
        positive("text rope_theta", self.rope_theta())?;
        if let Some(m) = self.max_position_embeddings
            && !(1..=MAX_POSITIONS).contains(&m)
        {
            return Err(Error::Unsupported(format!(
                "max_position_embeddings {m} (1 to {MAX_POSITIONS})"
            )));
        }
        let s = self.mrope_section();
        let sum = s.iter().try_fold(0usize, |a, &b| a.checked_add(b));
        if s.len() != 3 || sum != Some(self.head_dim() / 2) {
            return Err(Error::Unsupported(format!(
                "mrope_section {s:?} must have 3 entries summing to head_dim/2 = {}",
                self.head_dim() / 2
            )));
        }
        if self.num_attention_heads == 0
            || self.num_key_value_heads == 0
            || !self
                .num_attention_heads
                .is_multiple_of(self.num_key_value_heads)
        {
            return Err(Error::Unsupported(format!(
                "{} attention heads over {} key/value heads",
                self.num_attention_heads, self.num_key_value_heads
            )));
        }
        Ok(())
    }
}

/// Widest size a config may give (vocabulary, widths): Qwen3-VL's largest is 151,936.
const MAX_WIDTH: usize = 1 << 20;

/// Most positions a model may have: prompt and answer together (Qwen3-VL: 262,144).
pub(crate) const MAX_POSITIONS: usize = 1 << 20;

/// `v` must be a finite number above 0 that an f32 holds.
fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= f64::from(f32::MAX) {
        Ok(())
    } else {
        Err(Error::Unsupported(format!(
            "{field} {v} must be a positive finite number"
        )))
    }
}

fn default_gelu_tanh() -> Activation {
    Activation::GeluPytorchTanh
}
fn three() -> usize {
    3
}
fn sixteen() -> usize {
    16
}
fn two() -> usize {
    2
}
fn grid_2304() -> usize {
    2304
}

/// The vision tower's `vision_config`.
#[derive(Debug, Clone, Deserialize)]
pub struct VisionConfig {
    /// Transformer blocks.
    pub depth: usize,
    /// Width of the tower.
    pub hidden_size: usize,
    /// MLP activation of the blocks (the mergers always use erf GELU).
    #[serde(default = "default_gelu_tanh")]
    pub hidden_act: Activation,
    /// MLP width.
    pub intermediate_size: usize,
    /// Attention heads.
    pub num_heads: usize,
    /// Image channels.
    #[serde(default = "three")]
    pub in_channels: usize,
    /// Patch side in pixels.
    #[serde(default = "sixteen")]
    pub patch_size: usize,
    /// Patches merged per side into one LLM token.
    #[serde(default = "two")]
    pub spatial_merge_size: usize,
    /// Frames per temporal patch.
    #[serde(default = "two")]
    pub temporal_patch_size: usize,
    /// Width of the merged tokens (the LLM's hidden size).
    pub out_hidden_size: usize,
    /// Learned position-embedding grid, a square number.
    #[serde(default = "grid_2304")]
    pub num_position_embeddings: usize,
    /// Blocks whose output feeds the deepstack mergers.
    #[serde(default)]
    pub deepstack_visual_indexes: Vec<usize>,
    /// 5.x form: `{"rope_type": "axial", "rope_theta": 10000}`.
    #[serde(default)]
    pub rope_parameters: Option<RopeParameters>,
}

impl VisionConfig {
    /// The 2-D rotary base (10000 unless the config says otherwise).
    pub fn rope_theta(&self) -> f64 {
        self.rope_parameters
            .as_ref()
            .and_then(|r| r.rope_theta)
            .unwrap_or(10_000.0)
    }

    /// Side of the learned position grid.
    pub fn grid_side(&self) -> usize {
        (self.num_position_embeddings as f64).sqrt() as usize
    }

    fn validate(&self) -> Result<()> {
        if self.in_channels != 3 {
            return Err(Error::Unsupported(format!(
                "vision in_channels {} (RGB images: 3)",
                self.in_channels
            )));
        }
        for (field, v, most) in [
            ("patch_size", self.patch_size, 64),
            ("spatial_merge_size", self.spatial_merge_size, 8),
            ("temporal_patch_size", self.temporal_patch_size, 8),
            ("hidden_size", self.hidden_size, MAX_WIDTH),
            ("intermediate_size", self.intermediate_size, MAX_WIDTH),
            ("out_hidden_size", self.out_hidden_size, MAX_WIDTH),
        ] {
            if !(1..=most).contains(&v) {
                return Err(Error::Unsupported(format!(
                    "vision {field} {v} (1 to {most})"
                )));
            }
        }
        positive("vision rope_theta", self.rope_theta())?;
        if self.num_heads == 0
            || !self.hidden_size.is_multiple_of(self.num_heads)
            || !(self.hidden_size / self.num_heads).is_multiple_of(4)
        {
            return Err(Error::Unsupported(format!(
                "vision hidden_size {} over {} heads",
                self.hidden_size, self.num_heads
            )));
        }
        let side = self.grid_side();
        if side * side != self.num_position_embeddings || side < 2 {
            return Err(Error::Unsupported(format!(
                "num_position_embeddings {} is not a square",
                self.num_position_embeddings
            )));
        }
        if let Some(&i) = self
            .deepstack_visual_indexes
            .iter()
            .find(|&&i| i >= self.depth)
        {
            return Err(Error::Unsupported(format!(
                "deepstack index {i} beyond depth {}",
                self.depth
            )));
        }
        Ok(())
    }
}

fn image_token() -> u32 {
    151_655
}
fn video_token() -> u32 {
    151_656
}
fn vision_start() -> u32 {
    151_652
}
fn vision_end() -> u32 {
    151_653
}

/// `config.json` of a Qwen3-VL checkpoint.
#[derive(Debug, Clone, Deserialize)]
pub struct Config {
    /// `["Qwen3VLForConditionalGeneration"]`.
    #[serde(default)]
    pub architectures: Vec<String>,
    /// `qwen3_vl`.
    #[serde(default)]
    pub model_type: Option<String>,
    /// The language model.
    pub text_config: TextConfig,
    /// The vision tower.
    pub vision_config: VisionConfig,
    /// `<|image_pad|>`.
    #[serde(default = "image_token")]
    pub image_token_id: u32,
    /// `<|video_pad|>`.
    #[serde(default = "video_token")]
    pub video_token_id: u32,
    /// `<|vision_start|>`.
    #[serde(default = "vision_start")]
    pub vision_start_token_id: u32,
    /// `<|vision_end|>`.
    #[serde(default = "vision_end")]
    pub vision_end_token_id: u32,
    /// Whether `lm_head` shares the embedding matrix.
    #[serde(default)]
    pub tie_word_embeddings: Option<bool>,
}

impl Config {
    /// Reads and checks `config.json`.
    pub fn from_file(path: &Path) -> Result<Self> {
        let c: Self = read_json(path, "model config")?;
        c.validate()?;
        Ok(c)
    }

    /// Parses and checks a `config.json` text.
    pub fn from_json(json: &str) -> Result<Self> {
        let c: Self = serde_json::from_str(json).map_err(|e| Error::Json {
            what: "model config",
            message: e.to_string(),
            path: "<string>".into(),
        })?;
        c.validate()?;
        Ok(c)
    }

    fn validate(&self) -> Result<()> {
        if let Some(t) = self.model_type.as_deref()
            && t != "qwen3_vl"
        {
            return Err(Error::Unsupported(format!(
                "model_type {t:?} (this engine runs \"qwen3_vl\")"
            )));
        }
        if let Some(a) = self
            .architectures
            .iter()
            .find(|a| a.as_str() != "Qwen3VLForConditionalGeneration")
        {
            return Err(Error::Unsupported(format!(
                "architecture {a:?} (this engine runs Qwen3VLForConditionalGeneration)"
            )));
        }
        self.text_config.validate()?;
        self.vision_config.validate()?;
        if self.vision_config.out_hidden_size != self.text_config.hidden_size {
            return Err(Error::Unsupported(format!(
                "vision out_hidden_size {} differs from text hidden_size {}",
                self.vision_config.out_hidden_size, self.text_config.hidden_size
            )));
        }
        Ok(())
    }

    /// Whether the output projection is the embedding matrix.
    pub fn tied_embeddings(&self) -> bool {
        self.tie_word_embeddings
            .or(self.text_config.tie_word_embeddings)
            .unwrap_or(false)
    }
}

/// `generation_config.json`: the defaults a checkpoint ships for sampling and stopping.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct GenerationConfig {
    /// Stop ids.
    #[serde(default)]
    pub eos_token_id: Option<TokenIds>,
    /// Sampling temperature.
    #[serde(default)]
    pub temperature: Option<f64>,
    /// Nucleus mass.
    #[serde(default)]
    pub top_p: Option<f64>,
    /// Candidates kept.
    #[serde(default)]
    pub top_k: Option<usize>,
    /// Whether the checkpoint samples by default.
    #[serde(default)]
    pub do_sample: Option<bool>,
}

/// `size` of the preprocessor: pixel counts, not edges.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct PixelRange {
    /// The fewest pixels (`min_pixels`).
    #[serde(default)]
    pub shortest_edge: Option<u64>,
    /// The most pixels (`max_pixels`).
    #[serde(default)]
    pub longest_edge: Option<u64>,
}

/// `preprocessor_config.json` of the Qwen2-VL/Qwen3-VL image processor.
#[derive(Debug, Clone, Deserialize)]
pub struct PreprocessorConfig {
    /// Patch side in pixels.
    #[serde(default)]
    pub patch_size: Option<usize>,
    /// Frames per temporal patch.
    #[serde(default)]
    pub temporal_patch_size: Option<usize>,
    /// Patches merged per side.
    #[serde(default)]
    pub merge_size: Option<usize>,
    /// Per-channel mean after rescaling.
    #[serde(default)]
    pub image_mean: Option<Vec<f64>>,
    /// Per-channel std after rescaling.
    #[serde(default)]
    pub image_std: Option<Vec<f64>>,
    /// Pixel-count range (5.x).
    #[serde(default)]
    pub size: Option<PixelRange>,
    /// Older form of `size.shortest_edge`.
    #[serde(default)]
    pub min_pixels: Option<u64>,
    /// Older form of `size.longest_edge`.
    #[serde(default)]
    pub max_pixels: Option<u64>,
    /// PIL resampling filter; 3 (bicubic) is the only one supported.
    #[serde(default)]
    pub resample: Option<u32>,
    /// Multiplier before normalizing (1/255).
    #[serde(default)]
    pub rescale_factor: Option<f64>,
    /// Whether to resize at all.
    #[serde(default)]
    pub do_resize: Option<bool>,
    /// Whether to rescale.
    #[serde(default)]
    pub do_rescale: Option<bool>,
    /// Whether to normalize.
    #[serde(default)]
    pub do_normalize: Option<bool>,
}

/// One string or a list (`target_modules`).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Modules {
    /// `"all-linear"` or a regex.
    One(String),
    /// Module name suffixes.
    Many(Vec<String>),
}

/// PEFT's `adapter_config.json` (LoRA).
#[derive(Debug, Clone, Deserialize)]
pub struct AdapterConfig {
    /// Must be `LORA`.
    #[serde(default)]
    pub peft_type: Option<String>,
    /// Rank.
    pub r: usize,
    /// Scale numerator.
    pub lora_alpha: f64,
    /// rsLoRA: scale by alpha / sqrt(r).
    #[serde(default)]
    pub use_rslora: bool,
    /// DoRA is not supported.
    #[serde(default)]
    pub use_dora: bool,
    /// Fully trained extra modules are not supported.
    #[serde(default)]
    pub modules_to_save: Option<Vec<String>>,
    /// Bias training (`none` only).
    #[serde(default)]
    pub bias: Option<String>,
    /// Per-module ranks are not supported.
    #[serde(default)]
    pub rank_pattern: Option<serde_json::Map<String, serde_json::Value>>,
    /// Per-module alphas are not supported.
    #[serde(default)]
    pub alpha_pattern: Option<serde_json::Map<String, serde_json::Value>>,
    /// LoRA bias vectors are not supported.
    #[serde(default)]
    pub lora_bias: bool,
    /// Layer replication is not supported.
    #[serde(default)]
    pub layer_replication: Option<serde_json::Value>,
    /// Trainable token rows are not supported.
    #[serde(default)]
    pub trainable_token_indices: Option<serde_json::Value>,
    /// What the adapter targets (informational; the weights say what is there).
    #[serde(default)]
    pub target_modules: Option<Modules>,
    /// The base the adapter was trained on (informational).
    #[serde(default)]
    pub base_model_name_or_path: Option<String>,
}

impl AdapterConfig {
    /// The factor on B·A.
    pub fn scale(&self) -> f64 {
        if self.use_rslora {
            self.lora_alpha / (self.r as f64).sqrt()
        } else {
            self.lora_alpha / self.r as f64
        }
    }

    /// Why this adapter cannot be merged, if it cannot.
    pub fn unsupported(&self) -> Option<String> {
        if let Some(t) = self.peft_type.as_deref()
            && t != "LORA"
        {
            return Some(format!("peft_type {t:?} (only LORA)"));
        }
        if self.use_dora {
            return Some("use_dora (DoRA) is not supported".into());
        }
        if self.modules_to_save.as_ref().is_some_and(|m| !m.is_empty()) {
            return Some("modules_to_save is not supported".into());
        }
        if self.bias.as_deref().is_some_and(|b| b != "none") {
            return Some(format!("bias {:?} is not supported", self.bias));
        }
        if self.lora_bias {
            return Some("lora_bias is not supported".into());
        }
        if self.rank_pattern.as_ref().is_some_and(|m| !m.is_empty()) {
            return Some("rank_pattern is not supported".into());
        }
        if self.alpha_pattern.as_ref().is_some_and(|m| !m.is_empty()) {
            return Some("alpha_pattern is not supported".into());
        }
        if self
            .layer_replication
            .as_ref()
            .is_some_and(|v| !v.is_null())
        {
            return Some("layer_replication is not supported".into());
        }
        if self
            .trainable_token_indices
            .as_ref()
            .is_some_and(|v| !v.is_null())
        {
            return Some("trainable_token_indices is not supported".into());
        }
        if self.r == 0 {
            return Some("r is 0".into());
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed tiny fixture's config with the value at JSON `pointer` replaced.
    fn tiny_with(pointer: &str, value: serde_json::Value) -> Result<Config> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tiny/config.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        *v.pointer_mut(pointer).unwrap() = value;
        Config::from_json(&v.to_string())
    }

    #[test]
    fn regression_sizes_that_divide_by_zero_or_overflow_are_refused_at_load() {
        use serde_json::json;
        assert!(tiny_with("/vision_config/patch_size", json!(16)).is_ok());
        let big = usize::MAX / 2 + 1;
        for (pointer, value, says) in [
            ("/vision_config/patch_size", json!(0), "patch_size 0"),
            (
                "/vision_config/spatial_merge_size",
                json!(0),
                "spatial_merge_size 0",
            ),
            (
                "/vision_config/temporal_patch_size",
                json!(0),
                "temporal_patch_size 0",
            ),
            ("/vision_config/in_channels", json!(4), "in_channels 4"),
            (
                "/vision_config/intermediate_size",
                json!(0),
                "intermediate_size 0",
            ),
            (
                "/vision_config/rope_parameters/rope_theta",
                json!(0.0),
                "rope_theta 0",
            ),
            (
                "/text_config/intermediate_size",
                json!(0),
                "intermediate_size 0",
            ),
            ("/text_config/vocab_size", json!(0), "vocab_size 0"),
            ("/text_config/rms_norm_eps", json!(0.0), "rms_norm_eps 0"),
            (
                "/text_config/rope_parameters/rope_theta",
                json!(-1.0),
                "rope_theta -1",
            ),
            (
                "/text_config/rope_parameters/rope_theta",
                json!(1e300),
                "rope_theta",
            ),
            (
                "/text_config/max_position_embeddings",
                json!(0),
                "max_position_embeddings 0",
            ),
            // A sum that overflowed wrapped past the check in release builds.
            (
                "/text_config/rope_parameters/mrope_section",
                json!([big, big, 16]),
                "mrope_section",
            ),
        ] {
            let e = tiny_with(pointer, value).unwrap_err().to_string();
            assert!(e.contains(says), "{pointer}: {e}");
        }
    }

    #[test]
    fn rslora_scale_divides_by_sqrt_r() {
        let c: AdapterConfig =
            serde_json::from_str(r#"{"r": 16, "lora_alpha": 32, "use_rslora": true}"#).unwrap();
        assert!((c.scale() - 8.0).abs() < 1e-12);
        let c: AdapterConfig = serde_json::from_str(r#"{"r": 16, "lora_alpha": 32}"#).unwrap();
        assert!((c.scale() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn dora_and_modules_to_save_are_refused_by_name() {
        let c: AdapterConfig =
            serde_json::from_str(r#"{"r": 4, "lora_alpha": 8, "use_dora": true}"#).unwrap();
        assert!(c.unsupported().unwrap().contains("DoRA"));
        let c: AdapterConfig =
            serde_json::from_str(r#"{"r": 4, "lora_alpha": 8, "modules_to_save": ["lm_head"]}"#)
                .unwrap();
        assert!(c.unsupported().unwrap().contains("modules_to_save"));
    }
}

//! The engine: a loaded checkpoint with its tokenizer, template and processor; prompt
//! preparation with 3-D position ids; generation. Sampling, the vision-feature cache
//! and the incremental text of a stream live beside it (`sampling`, `vision_cache`,
//! `streaming`).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use candle_core::{DType, Device, Tensor};
use ego_rng::Rng;
use serde::Serialize;
use tokenizers::Tokenizer;

use crate::checkpoint::Weights;
use crate::config::{Config, GenerationConfig, read_json};
use crate::error::{Error, Result};
use crate::messages::{Message, template_view};
use crate::processor::{ChatTemplate, ImageProcessor};
use crate::prompt::Prompt;
use crate::sampling::{sample, top_n};
use crate::streaming::IncrementalText;
use crate::text::{Deepstack, TextModel};
use crate::vision::{VisionFeatures, VisionModel};
use crate::vision_cache::{CacheKey, VisionCache};

/// Patches the vision tower encodes in one batch at most (a single larger image goes
/// alone). Its largest activation is `patches × intermediate` values: 8192 × 4096 f32,
/// 128 megabytes, for Qwen3-VL's tower; a prompt's 13 EgoActing frames are 6,600.
const BATCH_PATCHES: usize = 8192;

/// Cache misses waiting to be encoded together: (image index, cache key, its patches).
#[derive(Default)]
struct MissBatch {
    images: Vec<(usize, CacheKey, crate::processor::ProcessedImage)>,
    patches: usize,
}

/// How to load a checkpoint.
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// A PEFT LoRA adapter folder to merge.
    pub lora: Option<PathBuf>,
    /// Where to run (CPU, or CUDA with the `cuda` feature).
    pub device: Device,
    /// Compute dtype; f32 on CPU and bf16 on CUDA when `None`.
    pub dtype: Option<DType>,
    /// The model name reported to clients; the folder name when `None`.
    pub name: Option<String>,
    /// Vision features kept for frames seen again (0 disables the cache).
    pub vision_cache: usize,
    /// Most bytes of vision features the cache holds ([`DEFAULT_VISION_CACHE_BYTES`]).
    pub vision_cache_bytes: u64,
}

/// [`LoadOptions::vision_cache_bytes`]' default, 2 GiB: the 13 frames of about 10
/// EgoActing sessions for the 4B model in f32 (some 90 MB each), more in bf16.
pub const DEFAULT_VISION_CACHE_BYTES: u64 = 2 << 30;

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            lora: None,
            device: Device::Cpu,
            dtype: None,
            name: None,
            vision_cache: 64,
            vision_cache_bytes: DEFAULT_VISION_CACHE_BYTES,
        }
    }
}

/// Sampling and stopping for one request.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerateOptions {
    /// Most tokens to generate.
    pub max_new_tokens: usize,
    /// 0 is greedy.
    pub temperature: f64,
    /// Nucleus mass (1 keeps everything).
    pub top_p: f64,
    /// Candidates kept (0 keeps everything).
    pub top_k: usize,
    /// Seed of the sampler.
    pub seed: u64,
    /// Stop at `<|im_end|>` or an EOS id (tests turn it off to compare fixed lengths).
    pub stop_at_eos: bool,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            max_new_tokens: 64,
            temperature: 0.2,
            top_p: 1.0,
            top_k: 0,
            seed: 0,
            stop_at_eos: true,
        }
    }
}

/// Why generation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FinishReason {
    /// A stop token.
    Stop,
    /// `max_new_tokens`.
    Length,
}

/// Where the time of one request went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct GenerationTimings {
    /// Template, tokenizer and image preprocessing (cache misses only).
    pub prepare_ms: f64,
    /// The vision tower (cache misses only).
    pub vision_ms: f64,
    /// The prompt's forward pass, to the first token's logits.
    pub prefill_ms: f64,
    /// All decode steps.
    pub decode_ms: f64,
    /// Decode steps per second.
    pub decode_tokens_per_s: f64,
    /// Images run through the tower.
    pub images_encoded: usize,
    /// Images whose features came from the cache.
    pub images_cached: usize,
}

/// The result of one request.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Generation {
    /// Generated ids (the stop token excluded).
    pub tokens: Vec<u32>,
    /// Their text, special tokens skipped.
    pub text: String,
    /// Prompt length in tokens.
    pub prompt_tokens: usize,
    /// `<|image_pad|>` tokens per image.
    pub image_tokens: Vec<usize>,
    /// `[t, h, w]` patches per image, as transformers' `image_grid_thw`.
    pub grid_thw: Vec<[usize; 3]>,
    /// The five largest first-step logits, `[id, logit]`.
    pub first_token_top: Vec<(u32, f32)>,
    /// Why it ended.
    pub finish_reason: FinishReason,
    /// Where the time went.
    pub timings: GenerationTimings,
}

/// A loaded Qwen3-VL checkpoint, ready to answer chat requests.
pub struct Engine {
    pub(crate) cfg: Config,
    vision: VisionModel,
    text: TextModel,
    pub(crate) tokenizer: Tokenizer,
    pub(crate) template: ChatTemplate,
    pub(crate) processor: ImageProcessor,
    stop_ids: Vec<u32>,
    pub(crate) image_pad: String,
    cache: VisionCache,
    name: String,
    device: Device,
    dtype: DType,
    matrix_dtype: DType,
    merged: usize,
    defaults: GenerationConfig,
    /// The most input bytes one token stands for ([`PromptLimits`]' early refusal).
    pub(crate) max_token_bytes: usize,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("name", &self.name)
            .field("device", &self.device)
            .field("dtype", &self.dtype)
            .field("matrix_dtype", &self.matrix_dtype)
            .finish_non_exhaustive()
    }
}

impl Engine {
    /// Loads the checkpoint folder `dir` (and the adapter in `options.lora`).
    pub fn load(dir: &Path, options: &LoadOptions) -> Result<Self> {
        let cfg = Config::from_file(&dir.join("config.json"))?;
        let requested = options.dtype.unwrap_or(if options.device.is_cpu() {
            DType::F32
        } else {
            DType::BF16
        });
        // candle's CPU kernels have no bf16 arithmetic (each op widens to f32 and back):
        // on the CPU, bf16 keeps the large matrices in bf16, half the memory and half the
        // bytes a decoded token streams, and computes in f32 (`crate::bf16_matrix`).
        let (dtype, matrix_dtype) = if options.device.is_cpu() && requested == DType::BF16 {
            (DType::F32, DType::BF16)
        } else {
            (requested, requested)
        };
        let tok_path = dir.join("tokenizer.json");
        if !tok_path.is_file() {
            return Err(Error::Missing {
                what: "tokenizer",
                path: tok_path,
            });
        }
        let tokenizer = Tokenizer::from_file(&tok_path)
            .map_err(|e| Error::Tokenizer(format!("{e}: {}", tok_path.display())))?;
        let mut template = ChatTemplate::from_dir(dir)?;
        let tk_cfg: serde_json::Value = if dir.join("tokenizer_config.json").is_file() {
            read_json(&dir.join("tokenizer_config.json"), "tokenizer config")?
        } else {
            serde_json::Value::Null
        };
        for key in ["bos_token", "eos_token", "pad_token", "unk_token"] {
            let v = tk_cfg.get(key);
            let s = v
                .and_then(|v| v.as_str())
                .or_else(|| v.and_then(|v| v.get("content")).and_then(|c| c.as_str()));
            if let Some(s) = s {
                template.set_special(key, s);
            }
        }
        let processor = ImageProcessor::from_dir(dir, &cfg.vision_config)?;
        let defaults: GenerationConfig = if dir.join("generation_config.json").is_file() {
            read_json(&dir.join("generation_config.json"), "generation config")?
        } else {
            GenerationConfig::default()
        };
        let mut stop_ids: Vec<u32> = Vec::new();
        if let Some(id) = tokenizer.token_to_id("<|im_end|>") {
            stop_ids.push(id);
        }
        for ids in [&defaults.eos_token_id, &cfg.text_config.eos_token_id]
            .into_iter()
            .flatten()
        {
            stop_ids.extend(ids.to_vec());
        }
        stop_ids.sort_unstable();
        stop_ids.dedup();
        let image_pad = tokenizer.id_to_token(cfg.image_token_id).ok_or_else(|| {
            Error::Tokenizer(format!(
                "image_token_id {} is not in the vocabulary",
                cfg.image_token_id
            ))
        })?;

        let weights = Weights::open(
            dir,
            options.lora.as_deref(),
            dtype,
            matrix_dtype,
            &options.device,
        )?;
        let vision = VisionModel::load(&weights, &cfg.vision_config, &options.device, dtype)?;
        let text = TextModel::load(&weights, &cfg, &options.device, dtype)?;
        weights.check_adapter_used()?;
        let merged = weights.merged_modules();
        let name = options.name.clone().unwrap_or_else(|| {
            dir.file_name()
                .map_or_else(|| "qwen3-vl".into(), |n| n.to_string_lossy().into_owned())
        });
        let max_token_bytes = crate::prompt::max_token_bytes(&tokenizer);
        tracing::debug!(%name, ?dtype, ?matrix_dtype, merged, "loaded Qwen3-VL");
        Ok(Self {
            cfg,
            vision,
            text,
            tokenizer,
            template,
            processor,
            stop_ids,
            image_pad,
            cache: VisionCache::new(options.vision_cache, options.vision_cache_bytes),
            name,
            device: options.device.clone(),
            dtype,
            matrix_dtype,
            merged,
            defaults,
            max_token_bytes,
        })
    }

    /// Renames the model as reported to clients.
    #[must_use]
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// The name reported to clients.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The checkpoint's config.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The image processor.
    pub fn processor(&self) -> &ImageProcessor {
        &self.processor
    }

    /// The tokenizer.
    pub fn tokenizer(&self) -> &Tokenizer {
        &self.tokenizer
    }

    /// The checkpoint's generation defaults.
    pub fn generation_defaults(&self) -> &GenerationConfig {
        &self.defaults
    }

    /// Ids that end generation.
    pub fn stop_ids(&self) -> &[u32] {
        &self.stop_ids
    }

    /// Modules the LoRA adapter changed (0 without one).
    pub fn merged_modules(&self) -> usize {
        self.merged
    }

    /// The compute dtype.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    /// The dtype the linear layers' and the embedding's matrices are stored in: the
    /// compute dtype, or bf16 for `--dtype bf16` on the CPU (computed in f32).
    pub fn matrix_dtype(&self) -> DType {
        self.matrix_dtype
    }

    /// Where it runs.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Forgets the vision features of every frame seen so far, so the next request
    /// encodes all its images (a cold step, as in a benchmark).
    pub fn clear_vision_cache(&mut self) {
        self.cache.clear();
    }

    /// Renders the chat template (generation prompt added).
    pub fn render(&self, messages: &[Message]) -> Result<String> {
        let (view, _) = template_view(messages);
        self.template.render(&view, true)
    }

    /// 3-D position ids as transformers' `get_rope_index`, and the offset of text
    /// positions after the prompt (`max + 1 − len`).
    pub fn rope_index(&self, prompt: &Prompt) -> Result<(Vec<[u32; 3]>, i64)> {
        let ids = &prompt.input_ids;
        let m = self.cfg.vision_config.spatial_merge_size;
        let mut pos = Vec::with_capacity(ids.len());
        let mut cur: u32 = 0;
        let mut grids = prompt.grids.iter();
        let mut i = 0;
        while i < ids.len() {
            if ids[i] == self.cfg.image_token_id {
                let g = grids.next().ok_or_else(|| {
                    Error::Request("more image tokens in the prompt than images".into())
                })?;
                let (t, h, w) = (g[0], g[1] / m, g[2] / m);
                let n = t * h * w;
                if i + n > ids.len() || ids[i..i + n].iter().any(|&x| x != self.cfg.image_token_id)
                {
                    return Err(Error::Request(
                        "image tokens do not match the image grids".into(),
                    ));
                }
                let mut max = cur;
                for tt in 0..t {
                    for hh in 0..h {
                        for ww in 0..w {
                            let p = [cur + tt as u32, cur + hh as u32, cur + ww as u32];
                            max = max.max(p[0]).max(p[1]).max(p[2]);
                            pos.push(p);
                        }
                    }
                }
                cur = max + 1;
                i += n;
            } else {
                pos.push([cur; 3]);
                cur += 1;
                i += 1;
            }
        }
        if grids.next().is_some() {
            return Err(Error::Request(
                "fewer image tokens in the prompt than images".into(),
            ));
        }
        let delta = i64::from(cur) - ids.len() as i64;
        Ok((pos, delta))
    }

    fn vision_features(
        &mut self,
        prompt: &Prompt,
        timings: &mut GenerationTimings,
    ) -> Result<Vec<Arc<VisionFeatures>>> {
        let mut out: Vec<Option<Arc<VisionFeatures>>> = vec![None; prompt.images.len()];
        let mut batch = MissBatch::default();
        for (i, (img, grid)) in prompt.images.iter().zip(&prompt.grids).enumerate() {
            let p = self.cfg.vision_config.patch_size as u32;
            let key = (img.key(), grid[2] as u32 * p, grid[1] as u32 * p);
            if let Some(f) = self.cache.get(&key) {
                timings.images_cached += 1;
                out[i] = Some(f);
                continue;
            }
            let patches = grid.iter().product::<usize>();
            if batch.patches + patches > BATCH_PATCHES {
                self.encode_misses(&mut batch, &mut out, timings)?;
            }
            let t0 = Instant::now();
            // A miss: only now are an encoded frame's pixels decoded.
            let pixels = img.pixels(i)?;
            let processed = self.processor.process(&pixels, i)?;
            timings.prepare_ms += ms(t0.elapsed());
            batch.patches += patches;
            batch.images.push((i, key, processed));
        }
        self.encode_misses(&mut batch, &mut out, timings)?;
        out.into_iter()
            .enumerate()
            .map(|(i, f)| f.ok_or_else(|| Error::Request(format!("image {i} was not encoded"))))
            .collect()
    }

    /// Encodes the batch's images together, caches them and empties the batch.
    fn encode_misses(
        &mut self,
        batch: &mut MissBatch,
        out: &mut [Option<Arc<VisionFeatures>>],
        timings: &mut GenerationTimings,
    ) -> Result<()> {
        if batch.images.is_empty() {
            return Ok(());
        }
        let inputs: Vec<(&[f32], [usize; 3])> = batch
            .images
            .iter()
            .map(|(_, _, p)| (p.pixel_values.as_slice(), p.grid_thw))
            .collect();
        let t1 = Instant::now();
        let features = self.vision.encode_batch(&inputs)?;
        self.device.synchronize()?;
        timings.vision_ms += ms(t1.elapsed());
        timings.images_encoded += features.len();
        for ((i, key, _), f) in batch.images.drain(..).zip(features) {
            let f = Arc::new(f);
            self.cache.put(key, f.clone());
            out[i] = Some(f);
        }
        batch.patches = 0;
        Ok(())
    }

    fn prefill(
        &mut self,
        prompt: &Prompt,
        capacity: usize,
        timings: &mut GenerationTimings,
    ) -> Result<(Tensor, i64)> {
        if prompt.input_ids.is_empty() {
            return Err(Error::Request("empty prompt".into()));
        }
        let feats = self.vision_features(prompt, timings)?;
        let t0 = Instant::now();
        let (positions, delta) = self.rope_index(prompt)?;
        let ids = &prompt.input_ids;
        let l = ids.len();
        let vocab = self.text.vocab() as u32;
        if let Some(&bad) = ids.iter().find(|&&i| i >= vocab) {
            return Err(Error::Request(format!(
                "token id {bad} is outside the vocabulary"
            )));
        }
        let text = self.text.embed(ids)?;
        let image_pos: Vec<u32> = ids
            .iter()
            .enumerate()
            .filter(|&(_, &t)| t == self.cfg.image_token_id)
            .map(|(i, _)| i as u32)
            .collect();
        let embeds;
        let deepstack;
        if feats.is_empty() {
            embeds = text;
            deepstack = None;
        } else {
            let vis = Tensor::cat(
                &feats.iter().map(|f| f.embeds.clone()).collect::<Vec<_>>(),
                0,
            )?;
            if vis.dim(0)? != image_pos.len() {
                return Err(Error::Request(format!(
                    "{} image tokens for {} image features",
                    image_pos.len(),
                    vis.dim(0)?
                )));
            }
            // Row i takes text row i, or image row k for the k-th image token.
            let mut k = 0u32;
            let gather: Vec<u32> = ids
                .iter()
                .enumerate()
                .map(|(i, &t)| {
                    if t == self.cfg.image_token_id {
                        k += 1;
                        l as u32 + k - 1
                    } else {
                        i as u32
                    }
                })
                .collect();
            let all = Tensor::cat(&[text, vis.to_dtype(self.dtype)?], 0)?;
            embeds = all.index_select(&Tensor::from_vec(gather, l, &self.device)?, 0)?;
            let layers = feats.first().map_or(0, |f| f.deepstack.len());
            let features = (0..layers)
                .map(|j| {
                    Tensor::cat(
                        &feats
                            .iter()
                            .map(|f| f.deepstack[j].clone())
                            .collect::<Vec<_>>(),
                        0,
                    )
                })
                .collect::<candle_core::Result<Vec<_>>>()?;
            let n = image_pos.len();
            deepstack = Some(Deepstack {
                positions: Tensor::from_vec(image_pos, n, &self.device)?,
                features,
            });
        }
        self.text.reset(capacity);
        let logits = self.text.forward(&embeds, &positions, deepstack.as_ref())?;
        // A GPU runs the kernels after their launch: without the wait its work would
        // land in the next timer (the first token's read-back), not here.
        self.device.synchronize()?;
        timings.prefill_ms = ms(t0.elapsed());
        Ok((logits, delta))
    }

    /// The first-step logits of a prepared prompt (f32, one per vocabulary entry).
    pub fn first_logits(&mut self, prompt: &Prompt) -> Result<Vec<f32>> {
        let mut t = GenerationTimings::default();
        let (logits, _) = self.prefill(prompt, prompt.input_ids.len() + 1, &mut t)?;
        Ok(logits.to_vec1()?)
    }

    /// Answers `messages`.
    pub fn generate(
        &mut self,
        messages: &[Message],
        options: &GenerateOptions,
    ) -> Result<Generation> {
        self.generate_streaming(messages, options, &mut |_| true)
    }

    /// Answers `messages`, handing `on_text` each new piece of the answer's text as it
    /// is decoded (whole characters only; special tokens skipped). `on_text` returning
    /// `false` ends the generation there (a client that went away).
    pub fn generate_streaming(
        &mut self,
        messages: &[Message],
        options: &GenerateOptions,
        on_text: &mut dyn FnMut(&str) -> bool,
    ) -> Result<Generation> {
        let t0 = Instant::now();
        let prompt = self.prepare(messages)?;
        let prep = ms(t0.elapsed());
        let mut g = self.generate_prompt_streaming(&prompt, options, on_text)?;
        g.timings.prepare_ms += prep;
        Ok(g)
    }

    /// Generates from a prepared prompt.
    pub fn generate_prompt(
        &mut self,
        prompt: &Prompt,
        options: &GenerateOptions,
    ) -> Result<Generation> {
        self.generate_prompt_streaming(prompt, options, &mut |_| true)
    }

    fn decode(&self, tokens: &[u32]) -> Result<String> {
        self.tokenizer
            .decode(tokens, true)
            .map_err(|e| Error::Tokenizer(e.to_string()))
    }

    /// [`Engine::generate_prompt`], streaming as [`Engine::generate_streaming`] does.
    pub fn generate_prompt_streaming(
        &mut self,
        prompt: &Prompt,
        options: &GenerateOptions,
        on_text: &mut dyn FnMut(&str) -> bool,
    ) -> Result<Generation> {
        if !(options.temperature.is_finite() && options.temperature >= 0.0) {
            return Err(Error::Request(format!(
                "temperature {} must be finite and >= 0",
                options.temperature
            )));
        }
        if !(options.top_p > 0.0 && options.top_p <= 1.0) {
            return Err(Error::Request(format!(
                "top_p {} must be in (0, 1]",
                options.top_p
            )));
        }
        self.check_positions(prompt, options.max_new_tokens)?;
        let mut timings = GenerationTimings::default();
        let capacity = prompt.input_ids.len() + options.max_new_tokens + 1;
        let (mut logits, delta) = self.prefill(prompt, capacity, &mut timings)?;
        let first: Vec<f32> = logits.to_vec1()?;
        let first_token_top = top_n(&first, 5);
        let mut rng = Rng::new(options.seed);
        let mut tokens = Vec::new();
        let mut finish = FinishReason::Length;
        let t0 = Instant::now();
        let mut steps = 0usize;
        let mut row = first;
        let mut stream = IncrementalText::default();
        while tokens.len() < options.max_new_tokens {
            let next = sample(&row, options, &mut rng);
            if options.stop_at_eos && self.stop_ids.contains(&next) {
                finish = FinishReason::Stop;
                break;
            }
            tokens.push(next);
            if let Some(piece) = stream.next(&tokens, |t| self.decode(t))?
                && !on_text(&piece)
            {
                break;
            }
            if tokens.len() == options.max_new_tokens {
                break;
            }
            let s = (prompt.input_ids.len() + tokens.len() - 1) as i64 + delta;
            let p = u32::try_from(s).map_err(|_| Error::Request("position overflow".into()))?;
            let e = self.text.embed(&[next])?;
            logits = self.text.forward(&e, &[[p; 3]], None)?;
            row = logits.to_vec1()?;
            steps += 1;
        }
        let decode = t0.elapsed();
        timings.decode_ms = ms(decode);
        timings.decode_tokens_per_s = if steps > 0 {
            steps as f64 / decode.as_secs_f64()
        } else {
            0.0
        };
        if let Some(rest) = stream.finish(&tokens, |t| self.decode(t))? {
            on_text(&rest);
        }
        let text = self.decode(&tokens)?;
        Ok(Generation {
            tokens,
            text,
            prompt_tokens: prompt.input_ids.len(),
            grid_thw: prompt.grids.clone(),
            image_tokens: prompt
                .grids
                .iter()
                .map(|g| self.processor.tokens_for_grid(*g))
                .collect(),
            first_token_top,
            finish_reason: finish,
            timings,
        })
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

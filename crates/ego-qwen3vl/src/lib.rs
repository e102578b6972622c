//! Native Qwen3-VL inference on candle: checkpoint loading, LoRA merge, image processor, tokenizer and chat template, generation.
//!
//! [`Engine::load`] takes a Hugging Face Qwen3-VL folder as transformers saves it
//! (`config.json` in the 4.57 or 5.x form, `model.safetensors` or sharded with its index,
//! bf16/f16/f32, memory-mapped; `tokenizer.json`; the chat template from
//! `chat_template.jinja`, `chat_template.json` or `tokenizer_config.json`;
//! `preprocessor_config.json`; `generation_config.json`) and optionally a PEFT LoRA
//! adapter, merged into the weights at load time as W += scale · B·A (scale = alpha / r,
//! or alpha / √r with rsLoRA), vision tower and mergers included.
//!
//! The model is written here on candle-core and candle-nn after transformers'
//! `modeling_qwen3_vl.py`: the vision tower ([`VisionFeatures`] per image, cached by frame
//! and resolution), deepstack injection into the first decoder layers, interleaved M-RoPE
//! with `get_rope_index`'s 3-D positions ([`Engine::rope_index`]), causal attention over a
//! KV cache sized to each request and kept between requests. The [`ImageProcessor`] is
//! transformers' Qwen2-VL processor with PIL's bicubic filter. [`NativePolicy`] answers
//! EgoActing samples with it.
//!
//! On the CPU the matrix products run on candle's `gemm` crate, or, with the `openblas`
//! feature (the system's `libopenblas`), on OpenBLAS: about 15 % faster per step on the
//! AVX-512 machines measured (README, Performance). `cuda` runs everything on a GPU.
//!
//! ```no_run
//! use ego_qwen3vl::{Content, Engine, GenerateOptions, LoadOptions, Message};
//! let mut engine = Engine::load("models/egoactor-4b".as_ref(), &LoadOptions::default())?;
//! let frame = image::RgbImage::new(640, 480);
//! let messages = [Message::parts("user", vec![
//!     Content::Text("Instruction: walk to the door.\n".into()),
//!     Content::Image(frame.into()),
//!     Content::Text("\nNext action:".into()),
//! ])];
//! let answer = engine.generate(&messages, &GenerateOptions::default())?;
//! println!("{} ({:.0} ms prefill)", answer.text, answer.timings.prefill_ms);
//! # Ok::<(), ego_qwen3vl::Error>(())
//! ```

#![allow(clippy::doc_markdown)] // model vocabulary (LoRA, DoRA, RoPE, RMSNorm, head_dim) reads as words here

mod allocator;
mod attention;
mod bf16_matrix;
#[cfg(feature = "openblas")]
mod blas;
mod checkpoint;
mod config;
mod engine;
mod error;
mod fused_attention;
mod gemm_call;
mod kernels;
mod linear;
mod messages;
mod policy;
mod processor;
mod prompt;
mod sampling;
mod streaming;
#[cfg(test)]
mod test_support;
mod text;
mod vision;
mod vision_cache;

pub use self::allocator::tune_mimalloc;
pub use self::config::{
    AdapterConfig, Config, GenerationConfig, Modules, PixelRange, PreprocessorConfig,
    RopeParameters, TextConfig, TokenIds, VisionConfig,
};
pub use self::engine::{
    DEFAULT_VISION_CACHE_BYTES, Engine, FinishReason, GenerateOptions, Generation,
    GenerationTimings, LoadOptions,
};
pub use self::error::{Error, Limit, Result};
pub use self::messages::{Content, Message, MessageContent, load_image, messages_from_chat};
pub use self::policy::{NativePolicy, sample_messages};
pub use self::processor::{ChatTemplate, ImageProcessor, ProcessedImage, resize_bicubic};
pub use self::prompt::{Prompt, PromptLimits};
pub use self::vision::VisionFeatures;

pub use candle_core::{DType, Device};

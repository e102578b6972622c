//! Prompt preparation: the chat template rendered, each image's `<|image_pad|>`
//! expanded to its token count, the text tokenized, all within [`PromptLimits`].
//!
//! The limits are checked as early as they can be, so a request past one costs little:
//! the image count first, then each image's size as the processor would resize it (no
//! pixel is touched), then the text's length in bytes before tokenizing (a text longer
//! than `max_prompt_tokens` tokens could ever cover is refused without running the
//! tokenizer on it), and last the exact token count.

use tokenizers::Tokenizer;

use crate::engine::Engine;
use crate::error::{Error, Limit, Result};
use crate::messages::{Message, template_view};
use crate::vision_cache::ImageInput;

/// What one request may ask of the engine. [`Engine::prepare_within`] refuses a request
/// past any of them with [`Error::Limit`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PromptLimits {
    /// Most images in one request.
    pub max_images: usize,
    /// Most pixels of one image after the processor's resize (`smart_resize`): what the
    /// vision tower sees, `pixels / 256` patches for Qwen3-VL.
    pub max_image_pixels: u64,
    /// Most prompt tokens, image tokens included.
    pub max_prompt_tokens: usize,
}

impl PromptLimits {
    /// No limit but the model's own positions.
    pub fn unbounded(max_prompt_tokens: usize) -> PromptLimits {
        PromptLimits {
            max_images: usize::MAX,
            max_image_pixels: u64::MAX,
            max_prompt_tokens,
        }
    }
}

/// A tokenized prompt.
#[derive(Debug, Clone)]
pub struct Prompt {
    /// The rendered template (one `<|image_pad|>` per image).
    pub text: String,
    /// Token ids after image-token expansion.
    pub input_ids: Vec<u32>,
    /// `[t, h, w]` per image.
    pub grids: Vec<[usize; 3]>,
    pub(crate) images: Vec<ImageInput>,
}

/// How many input bytes one token can stand for, at most: the longest vocabulary
/// entry, times 4. Byte-level BPE writes each byte as one or two UTF-8 bytes of its
/// alphabet, so an entry's length bounds the bytes it covers; the factor is slack for the
/// normalizer, whose NFC composition can shrink input (three Hangul jamo, 9 bytes, into
/// one 3-byte syllable).
pub(crate) fn max_token_bytes(tokenizer: &Tokenizer) -> usize {
    let longest = tokenizer
        .get_vocab(true)
        .keys()
        .map(String::len)
        .max()
        .unwrap_or(1);
    longest.max(1) * 4
}

fn over(limit: Limit, what: String, value: u64, max: u64) -> Error {
    Error::Limit {
        limit,
        what,
        value,
        max,
    }
}

impl Engine {
    /// The limits [`Engine::prepare`] applies: the model's positions
    /// (`max_position_embeddings`, and at most 2^20 when the config does not say),
    /// nothing else.
    pub fn model_limits(&self) -> PromptLimits {
        PromptLimits::unbounded(
            self.cfg
                .text_config
                .max_position_embeddings
                .unwrap_or(crate::config::MAX_POSITIONS),
        )
    }

    /// Whether `prompt` and an answer of `max_new_tokens` fit in the model's positions
    /// ([`Error::Limit`] with [`Limit::Positions`] when they do not).
    pub fn check_positions(&self, prompt: &Prompt, max_new_tokens: usize) -> Result<()> {
        let positions = self.model_limits().max_prompt_tokens;
        let wanted = prompt.input_ids.len().saturating_add(max_new_tokens);
        if wanted > positions {
            return Err(over(
                Limit::Positions,
                format!(
                    "prompt and answer tokens ({} + max_new_tokens {max_new_tokens})",
                    prompt.input_ids.len()
                ),
                wanted as u64,
                positions as u64,
            ));
        }
        Ok(())
    }

    /// Renders, expands each image's `<|image_pad|>` to its token count and tokenizes,
    /// within the model's positions.
    pub fn prepare(&self, messages: &[Message]) -> Result<Prompt> {
        self.prepare_within(messages, &self.model_limits())
    }

    /// [`Engine::prepare`] within `limits` (and never past the model's positions).
    pub fn prepare_within(&self, messages: &[Message], limits: &PromptLimits) -> Result<Prompt> {
        let positions = self.model_limits().max_prompt_tokens;
        // The binding limit is the one a refusal names.
        let (max_tokens, token_limit) = if limits.max_prompt_tokens <= positions {
            (limits.max_prompt_tokens, Limit::PromptTokens)
        } else {
            (positions, Limit::Positions)
        };
        let (view, images) = template_view(messages);
        if images.len() > limits.max_images {
            return Err(over(
                Limit::Images,
                "images in the request".into(),
                images.len() as u64,
                limits.max_images as u64,
            ));
        }
        let text = self.template.render(&view, true)?;
        let pieces: Vec<&str> = text.split(self.image_pad.as_str()).collect();
        if pieces.len() != images.len() + 1 {
            return Err(Error::Request(format!(
                "the template wrote {} image tokens for {} images",
                pieces.len() - 1,
                images.len()
            )));
        }
        let text_bytes: usize = pieces.iter().map(|p| p.len()).sum();
        let coverable = max_tokens.saturating_mul(self.max_token_bytes);
        if text_bytes > coverable {
            return Err(over(
                token_limit,
                format!("prompt tokens (at least, for {text_bytes} bytes of text)"),
                text_bytes.div_ceil(self.max_token_bytes) as u64,
                max_tokens as u64,
            ));
        }
        let mut grids = Vec::with_capacity(images.len());
        let mut image_tokens = 0usize;
        for (i, img) in images.iter().enumerate() {
            let (width, height) = img.dimensions();
            // What the tower will see: with `do_resize` off, the image as it is.
            let (h, w) = self
                .processor
                .processed_size(height, width)
                .map_err(|message| Error::Image { index: i, message })?;
            let pixels = u64::from(h) * u64::from(w);
            if pixels > limits.max_image_pixels {
                return Err(over(
                    Limit::ImagePixels,
                    format!(
                        "pixels of image {i} ({width}x{height}, {w}x{h} after the processor's resize)"
                    ),
                    pixels,
                    limits.max_image_pixels,
                ));
            }
            let p = self.cfg.vision_config.patch_size as u32;
            let grid = [1, (h / p) as usize, (w / p) as usize];
            image_tokens += self.processor.tokens_for_grid(grid);
            grids.push(grid);
        }
        if image_tokens > max_tokens {
            return Err(over(
                token_limit,
                "prompt tokens (at least, the image tokens alone)".into(),
                image_tokens as u64,
                max_tokens as u64,
            ));
        }
        let mut expanded = String::with_capacity(text.len() + image_tokens * self.image_pad.len());
        expanded.push_str(pieces[0]);
        for (grid, rest) in grids.iter().zip(&pieces[1..]) {
            expanded.push_str(&self.image_pad.repeat(self.processor.tokens_for_grid(*grid)));
            expanded.push_str(rest);
        }
        let enc = self
            .tokenizer
            .encode(expanded.as_str(), false)
            .map_err(|e| Error::Tokenizer(e.to_string()))?;
        if enc.len() > max_tokens {
            return Err(over(
                token_limit,
                "prompt tokens".into(),
                enc.len() as u64,
                max_tokens as u64,
            ));
        }
        Ok(Prompt {
            text,
            input_ids: enc.get_ids().to_vec(),
            grids,
            images,
        })
    }
}

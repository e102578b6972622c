//! The OpenAI chat-completions request body.

use std::sync::Arc;

use serde::{Serialize, Serializer};

use crate::error::{Error, Result};
use crate::pixels::EncodedImage;

/// Sampling options of a chat-completions request.
#[derive(Debug, Clone, PartialEq)]
pub struct ChatOptions {
    /// The `model` field the server routes on.
    pub model: String,
    /// Sampling temperature (the paper samples at 0.2).
    pub temperature: f64,
    /// Largest number of tokens to generate; action outputs are short.
    pub max_tokens: u32,
    /// The sampling seed (OpenAI's `seed`; vLLM, llama.cpp server and
    /// `egoactor serve` honour it); `None` leaves it to the server.
    pub seed: Option<u64>,
}

impl ChatOptions {
    /// Options for `model` with temperature 0.2, 128 tokens and no seed.
    pub fn new(model: impl Into<String>) -> Self {
        Self {
            model: model.into(),
            temperature: 0.2,
            max_tokens: 128,
            seed: None,
        }
    }
}

/// A `POST /v1/chat/completions` body: one user message whose content
/// interleaves text and JPEG `data:` URL image parts. Images are shared with
/// the sample, so building and cloning the request copies no pixels.
#[derive(Debug, Clone, Serialize)]
pub struct ChatRequest {
    /// The model name.
    pub model: String,
    /// The conversation: one user message.
    pub messages: Vec<ChatMessage>,
    /// Sampling temperature.
    pub temperature: f64,
    /// Token budget of the answer.
    pub max_tokens: u32,
    /// The sampling seed, when the client sets one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl ChatRequest {
    /// The body as JSON bytes.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        serde_json::to_vec(self).map_err(Error::Serialize)
    }

    /// Number of image parts.
    pub fn image_count(&self) -> usize {
        self.messages
            .iter()
            .flat_map(|m| &m.content)
            .filter(|p| matches!(p, ContentPart::ImageUrl { .. }))
            .count()
    }
}

/// One chat message.
#[derive(Debug, Clone, Serialize)]
pub struct ChatMessage {
    /// `user` (the EgoActing prompt has no separate system message).
    pub role: String,
    /// Text and image parts in prompt order.
    pub content: Vec<ContentPart>,
}

/// One part of a message's content.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ContentPart {
    /// `{"type":"text","text":…}`
    Text {
        /// The text.
        text: String,
    },
    /// `{"type":"image_url","image_url":{"url":"data:image/jpeg;base64,…"}}`
    ImageUrl {
        /// The image.
        image_url: ImageUrl,
    },
}

/// An image part's URL, serialized from the shared JPEG.
#[derive(Debug, Clone)]
pub struct ImageUrl(pub Arc<EncodedImage>);

impl Serialize for ImageUrl {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("ImageUrl", 1)?;
        st.serialize_field("url", self.0.data_url())?;
        st.end()
    }
}

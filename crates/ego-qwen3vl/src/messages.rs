//! Chat messages for the engine, made from the one OpenAI chat-completions request
//! type ([`ego_context::ChatRequest`]: text and `image_url` parts, data URLs or paths).

use std::path::Path;
use std::sync::Arc;

use image::RgbImage;

use crate::error::{Error, Result};
use crate::vision_cache::ImageInput;

/// One piece of a message.
#[derive(Debug, Clone)]
pub enum Content {
    /// Text.
    Text(String),
    /// An image, decoded.
    Image(Arc<RgbImage>),
    /// An image kept encoded (an EgoActing frame's JPEG): the engine keys its
    /// vision cache by the bytes and decodes them only on a miss.
    Encoded(Arc<ego_context::EncodedImage>),
}

/// A message's content: a plain string or a list of parts.
#[derive(Debug, Clone)]
pub enum MessageContent {
    /// `"content": "..."`.
    Text(String),
    /// `"content": [{"type": "text", ...}, {"type": "image"}, ...]`.
    Parts(Vec<Content>),
}

/// One chat message.
#[derive(Debug, Clone)]
pub struct Message {
    /// `system`, `user` or `assistant`.
    pub role: String,
    /// What it says.
    pub content: MessageContent,
}

impl Message {
    /// A message of text and image parts.
    pub fn parts(role: impl Into<String>, parts: Vec<Content>) -> Self {
        Self {
            role: role.into(),
            content: MessageContent::Parts(parts),
        }
    }

    /// A plain-text message.
    pub fn text(role: impl Into<String>, text: impl Into<String>) -> Self {
        Self {
            role: role.into(),
            content: MessageContent::Text(text.into()),
        }
    }
}

/// The messages as the chat template sees them (images as `{"type": "image"}`), and the
/// images in order.
pub(crate) fn template_view(messages: &[Message]) -> (serde_json::Value, Vec<ImageInput>) {
    let mut images = Vec::new();
    let list = messages
        .iter()
        .map(|m| {
            let content = match &m.content {
                MessageContent::Text(t) => serde_json::Value::String(t.clone()),
                MessageContent::Parts(parts) => parts
                    .iter()
                    .map(|p| match p {
                        Content::Text(t) => serde_json::json!({"type": "text", "text": t}),
                        Content::Image(img) => {
                            images.push(ImageInput::Pixels(Arc::clone(img)));
                            serde_json::json!({"type": "image"})
                        }
                        Content::Encoded(e) => {
                            images.push(ImageInput::Encoded(Arc::clone(e)));
                            serde_json::json!({"type": "image"})
                        }
                    })
                    .collect(),
            };
            serde_json::json!({"role": m.role, "content": content})
        })
        .collect();
    (serde_json::Value::Array(list), images)
}

/// Decodes an image from a `data:` URL or, when `files` is given, a `file://` URL or a
/// path (relative to `files`), refusing images of more than `max_pixels` before decoding
/// their pixels. Servers pass `None` so that clients cannot make them read local files.
pub fn load_image(
    url: &str,
    files: Option<&Path>,
    index: usize,
    max_pixels: u64,
) -> Result<RgbImage> {
    let bad = |message: String| Error::Image { index, message };
    let origin = format!("image {index}");
    if url.starts_with("data:") {
        return ego_context::decode_image_url(url, max_pixels, &origin)
            .map_err(|e| bad(e.to_string()));
    }
    if url.starts_with("http://") || url.starts_with("https://") {
        return Err(bad(format!("remote URLs are not fetched: {url}")));
    }
    let Some(base) = files else {
        return Err(bad("only data: URLs are accepted here".into()));
    };
    let p = Path::new(url.strip_prefix("file://").unwrap_or(url));
    let p = if p.is_relative() {
        base.join(p)
    } else {
        p.to_path_buf()
    };
    let bytes = std::fs::read(&p).map_err(|e| bad(format!("cannot read {}: {e}", p.display())))?;
    ego_context::decode_image(&bytes, max_pixels, &p.display().to_string())
        .map_err(|e| bad(e.to_string()))
}

/// The engine's messages of an OpenAI chat-completions request (the one request type,
/// [`ego_context::ChatRequest`]); image URLs as [`load_image`] takes them, paths only
/// when `files` names the folder they are relative to.
pub fn messages_from_chat(
    request: &ego_context::ChatRequest,
    files: Option<&Path>,
    max_pixels: u64,
) -> Result<Vec<Message>> {
    if request.messages.is_empty() {
        return Err(Error::Request("\"messages\" is empty".into()));
    }
    let mut images = 0;
    let mut out = Vec::with_capacity(request.messages.len());
    for m in &request.messages {
        let mut parts = Vec::with_capacity(m.content.len());
        for p in &m.content {
            match (p, p.image_url()) {
                (ego_context::ContentPart::Text { text }, _) => {
                    parts.push(Content::Text(text.clone()));
                }
                (_, Some(url)) => {
                    parts.push(Content::Image(Arc::new(load_image(
                        url, files, images, max_pixels,
                    )?)));
                    images += 1;
                }
                (_, None) => {}
            }
        }
        // A text-only message keeps the plain-string form the chat template expects.
        let content = match parts.as_slice() {
            [] => MessageContent::Text(String::new()),
            [Content::Text(t)] => MessageContent::Text(t.clone()),
            _ => MessageContent::Parts(parts),
        };
        out.push(Message {
            role: m.role.clone(),
            content,
        });
    }
    Ok(out)
}

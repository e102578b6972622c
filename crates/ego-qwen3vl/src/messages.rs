//! Chat messages for the engine, and their OpenAI chat-completions JSON form
//! (`{"messages": [...]}` with text and `image_url` parts, data URLs or paths).

use std::path::Path;
use std::sync::Arc;

use base64::Engine as _;
use image::RgbImage;

use crate::error::{Error, Result};

/// One piece of a message.
#[derive(Debug, Clone)]
pub enum Content {
    /// Text.
    Text(String),
    /// An image, decoded.
    Image(Arc<RgbImage>),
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
pub(crate) fn template_view(messages: &[Message]) -> (serde_json::Value, Vec<Arc<RgbImage>>) {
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
                            images.push(img.clone());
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
/// path (relative to `files`). Servers pass `None` so that clients cannot make them read
/// local files.
pub fn load_image(url: &str, files: Option<&Path>, index: usize) -> Result<RgbImage> {
    let bad = |message: String| Error::Image { index, message };
    let bytes = if let Some(rest) = url.strip_prefix("data:") {
        let Some((_, data)) = rest.split_once(";base64,") else {
            return Err(bad("data URL is not base64".into()));
        };
        base64::engine::general_purpose::STANDARD
            .decode(data.trim())
            .map_err(|e| bad(format!("bad base64: {e}")))?
    } else if url.starts_with("http://") || url.starts_with("https://") {
        return Err(bad(format!("remote URLs are not fetched: {url}")));
    } else {
        let Some(base) = files else {
            return Err(bad("only data: URLs are accepted here".into()));
        };
        let p = Path::new(url.strip_prefix("file://").unwrap_or(url));
        let p = if p.is_relative() {
            base.join(p)
        } else {
            p.to_path_buf()
        };
        std::fs::read(&p).map_err(|e| bad(format!("cannot read {}: {e}", p.display())))?
    };
    let img = image::load_from_memory(&bytes).map_err(|e| bad(format!("cannot decode: {e}")))?;
    Ok(img.to_rgb8())
}

/// Messages from an OpenAI chat-completions body (or just `{"messages": [...]}`). Image
/// parts are `{"type": "image_url", "image_url": {"url": ...}}` (a string `image_url` or
/// `{"type": "image", "image": ...}` are accepted too); URLs as [`load_image`] takes them,
/// paths only when `files` names the folder they are relative to.
pub fn messages_from_openai(
    body: &serde_json::Value,
    files: Option<&Path>,
) -> Result<Vec<Message>> {
    let bad = |m: String| Error::Request(m);
    let list = body
        .get("messages")
        .and_then(|m| m.as_array())
        .ok_or_else(|| bad("\"messages\" must be an array".into()))?;
    if list.is_empty() {
        return Err(bad("\"messages\" is empty".into()));
    }
    let mut images = 0;
    let mut out = Vec::with_capacity(list.len());
    for (i, m) in list.iter().enumerate() {
        let role = m
            .get("role")
            .and_then(|r| r.as_str())
            .ok_or_else(|| bad(format!("messages[{i}].role must be a string")))?;
        let content = match m.get("content") {
            Some(serde_json::Value::String(s)) => MessageContent::Text(s.clone()),
            Some(serde_json::Value::Array(parts)) => {
                let mut v = Vec::with_capacity(parts.len());
                for (j, p) in parts.iter().enumerate() {
                    let kind = p.get("type").and_then(|t| t.as_str()).unwrap_or("");
                    match kind {
                        "text" => {
                            let t = p.get("text").and_then(|t| t.as_str()).ok_or_else(|| {
                                bad(format!("messages[{i}].content[{j}].text must be a string"))
                            })?;
                            v.push(Content::Text(t.to_string()));
                        }
                        "image_url" | "image" => {
                            let url = p
                                .get("image_url")
                                .and_then(|u| u.get("url").or(Some(u)))
                                .and_then(|u| u.as_str())
                                .or_else(|| p.get("image").and_then(|u| u.as_str()))
                                .ok_or_else(|| {
                                    bad(format!("messages[{i}].content[{j}] has no image URL"))
                                })?;
                            v.push(Content::Image(Arc::new(load_image(url, files, images)?)));
                            images += 1;
                        }
                        other => {
                            return Err(bad(format!(
                                "messages[{i}].content[{j}].type {other:?} is not supported"
                            )));
                        }
                    }
                }
                MessageContent::Parts(v)
            }
            Some(serde_json::Value::Null) | None => MessageContent::Text(String::new()),
            Some(_) => {
                return Err(bad(format!(
                    "messages[{i}].content must be a string or a list of parts"
                )));
            }
        };
        out.push(Message {
            role: role.to_string(),
            content,
        });
    }
    Ok(out)
}

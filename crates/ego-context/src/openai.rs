//! The OpenAI chat-completions request body.

use std::sync::Arc;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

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

/// A `POST /v1/chat/completions` body, both ways: the request the HTTP
/// policy sends (one user message whose content interleaves text and JPEG
/// `data:` URL image parts, images shared with the sample so building and
/// cloning copies no pixels) and the request `egoactor serve` reads (any
/// OpenAI client's; unknown fields are ignored, as OpenAI-compatible servers
/// do).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChatRequest {
    /// The model name.
    #[serde(default)]
    pub model: String,
    /// The conversation.
    pub messages: Vec<ChatMessage>,
    /// Sampling temperature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
    /// Token budget of the answer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_tokens: Option<u32>,
    /// The newer name of the token budget (wins over `max_tokens`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_completion_tokens: Option<u32>,
    /// Nucleus sampling mass.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_p: Option<f64>,
    /// Top-k sampling (an extension that vLLM and llama.cpp server accept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_k: Option<u32>,
    /// The sampling seed, when the client sets one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Number of answers (only 1 is served).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub n: Option<u32>,
    /// Answer as server-sent events.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "strict_bool"
    )]
    pub stream: Option<bool>,
}

fn strict_bool<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Option<bool>, D::Error> {
    match serde_json::Value::deserialize(d)? {
        serde_json::Value::Null => Ok(None),
        serde_json::Value::Bool(b) => Ok(Some(b)),
        _ => Err(serde::de::Error::custom("must be a boolean")),
    }
}

impl ChatRequest {
    /// A request from a JSON body; the error names the field that is wrong
    /// (`` `messages[0].content[1].type` unknown variant `audio`… ``).
    pub fn from_json(body: &[u8]) -> Result<ChatRequest> {
        // serde would also read a struct from a JSON array: only objects are requests.
        let first = body.iter().find(|b| !b.is_ascii_whitespace());
        if first.is_some_and(|&b| b != b'{')
            && serde_json::from_slice::<serde::de::IgnoredAny>(body).is_ok()
        {
            return Err(Error::Request(
                "the body is not a chat request: it must be a JSON object".into(),
            ));
        }
        let de = &mut serde_json::Deserializer::from_slice(body);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            Error::Request(if inner.is_syntax() || inner.is_eof() {
                format!("the body is not JSON: {inner}")
            } else if path == "." {
                format!("the body is not a chat request: {inner}")
            } else {
                format!("`{path}` {inner}")
            })
        })
    }

    /// The body as JSON bytes.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        serde_json::to_vec(self).map_err(Error::Serialize)
    }

    /// Number of image parts.
    pub fn image_count(&self) -> usize {
        self.messages
            .iter()
            .flat_map(|m| &m.content)
            .filter(|p| matches!(p, ContentPart::ImageUrl { .. } | ContentPart::Image { .. }))
            .count()
    }
}

/// One chat message.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChatMessage {
    /// `user`, `system` or `assistant` (the EgoActing prompt is one user message).
    pub role: String,
    /// Text and image parts in order; a plain string is one text part, `null`
    /// none.
    #[serde(deserialize_with = "content_parts")]
    pub content: Vec<ContentPart>,
}

/// One part of a message's content.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ContentPart {
    /// `{"type":"text","text":…}`
    Text {
        /// The text.
        text: String,
    },
    /// `{"type":"image_url","image_url":{"url":"data:image/jpeg;base64,…"}}`
    /// (a bare string `image_url` is read too).
    ImageUrl {
        /// The image.
        image_url: ImageUrl,
    },
    /// `{"type":"image","image":"<url>"}`, as some clients write it.
    Image {
        /// The image's URL.
        image: String,
    },
}

impl ContentPart {
    /// The URL of an image part.
    pub fn image_url(&self) -> Option<&str> {
        match self {
            ContentPart::ImageUrl { image_url } => Some(image_url.url()),
            ContentPart::Image { image } => Some(image),
            ContentPart::Text { .. } => None,
        }
    }
}

/// An image part's URL: the shared JPEG of a sample (sent as a `data:` URL),
/// or a URL as a client wrote it.
#[derive(Debug, Clone)]
pub enum ImageUrl {
    /// A prepared frame.
    Encoded(Arc<EncodedImage>),
    /// A URL read from a request.
    Url(String),
}

impl ImageUrl {
    /// The URL (`data:image/jpeg;base64,…` for a prepared frame).
    pub fn url(&self) -> &str {
        match self {
            ImageUrl::Encoded(image) => image.data_url(),
            ImageUrl::Url(url) => url,
        }
    }
}

impl Serialize for ImageUrl {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("ImageUrl", 1)?;
        st.serialize_field("url", self.url())?;
        st.end()
    }
}

impl<'de> Deserialize<'de> for ImageUrl {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<ImageUrl, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form {
            Object { url: String },
            Bare(String),
        }
        Ok(match Form::deserialize(d)? {
            Form::Object { url } | Form::Bare(url) => ImageUrl::Url(url),
        })
    }
}

fn content_parts<'de, D: Deserializer<'de>>(
    d: D,
) -> std::result::Result<Vec<ContentPart>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Form {
        Text(String),
        Parts(Vec<ContentPart>),
    }
    Ok(match Option::<Form>::deserialize(d)? {
        None => Vec::new(),
        Some(Form::Text(text)) => vec![ContentPart::Text { text }],
        Some(Form::Parts(parts)) => parts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_of_openai_clients_are_read() {
        let r = ChatRequest::from_json(
            br#"{"model": "m", "messages": [
                {"role": "system", "content": "Be brief."},
                {"role": "user", "content": [
                    {"type": "text", "text": "What is this?"},
                    {"type": "image_url", "image_url": {"url": "data:image/png;base64,AAAA"}},
                    {"type": "image_url", "image_url": "data:image/png;base64,BBBB"},
                    {"type": "image", "image": "data:image/png;base64,CCCC"}]},
                {"role": "assistant", "content": null}],
              "max_tokens": 8, "temperature": 0.2, "seed": 3, "stream": false,
              "presence_penalty": 0, "user": "ignored"}"#,
        )
        .unwrap();
        assert_eq!(r.messages.len(), 3);
        assert!(
            matches!(&r.messages[0].content[..], [ContentPart::Text { text }] if text == "Be brief.")
        );
        let urls: Vec<_> = r.messages[1]
            .content
            .iter()
            .filter_map(ContentPart::image_url)
            .collect();
        assert_eq!(urls.len(), 3);
        assert!(urls[1].ends_with("BBBB"));
        assert!(r.messages[2].content.is_empty());
        assert_eq!(
            (r.max_tokens, r.seed, r.stream),
            (Some(8), Some(3), Some(false))
        );
        assert_eq!(r.image_count(), 3);
        let again = ChatRequest::from_json(&r.to_json().unwrap()).unwrap();
        assert_eq!(
            again.to_json().unwrap(),
            r.to_json().unwrap(),
            "serialize and read back"
        );
    }

    #[test]
    fn errors_name_the_field() {
        let e = ChatRequest::from_json(br#"{"messages": [], "stream": "yes"}"#).unwrap_err();
        assert!(e.to_string().contains("`stream` must be a boolean"), "{e}");
        let e = ChatRequest::from_json(
            br#"{"messages": [{"role": "user", "content": [{"type": "audio"}]}]}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("messages[0].content"), "{e}");
        let e = ChatRequest::from_json(br#"{"messages": [], "max_tokens": 2.5}"#).unwrap_err();
        assert!(e.to_string().contains("`max_tokens`"), "{e}");
        let e = ChatRequest::from_json(b"{oops").unwrap_err();
        assert!(e.to_string().contains("not JSON"), "{e}");
        let e = ChatRequest::from_json(b"[1]").unwrap_err();
        assert!(e.to_string().contains("not a chat request"), "{e}");
    }
}

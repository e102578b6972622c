//! Errors of the context crate.

use std::path::PathBuf;

/// Anything that can go wrong while building or rendering EgoActing context.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file that could not be read (path last).
    #[error("cannot read {what}: {source}: {}", path.display())]
    Io {
        /// What the file was for (`image`, `sample`, `template`).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An image whose header announces more pixels than the configured limit;
    /// it is rejected before its pixels are decoded.
    #[error("image of {width}x{height} pixels is above the limit of {limit} pixels: {origin}")]
    ImageTooLarge {
        /// Announced width.
        width: u32,
        /// Announced height.
        height: u32,
        /// The limit, in pixels ([`ImageOptions::max_pixels`](crate::ImageOptions::max_pixels)).
        limit: u64,
        /// Which image (sample slot and path or `data:` URL).
        origin: String,
    },
    /// Bytes that are not a readable image.
    #[error("cannot decode image: {message}: {origin}")]
    Decode {
        /// What the decoder said.
        message: String,
        /// Which image.
        origin: String,
    },
    /// A chat-completions request that cannot be read (the message names the field).
    #[error("invalid chat request: {0}")]
    Request(String),
    /// A `data:` URL that is not `data:<mime>;base64,<payload>`.
    #[error("invalid data: URL: {message}: {origin}")]
    DataUrl {
        /// What is wrong.
        message: String,
        /// Which image.
        origin: String,
    },
    /// Resizing or JPEG encoding failed (zero or oversized dimensions).
    #[error("cannot resize or encode a {width}x{height} frame: {message}")]
    Encode {
        /// Source width.
        width: u32,
        /// Source height.
        height: u32,
        /// What the resizer or encoder said.
        message: String,
    },
    /// A sample that breaks the EgoActing rules (too many entries, actions on the last frame…).
    #[error("invalid sample: {0}")]
    InvalidSample(String),
    /// Sample JSON that does not parse or has unknown fields.
    #[error("invalid sample JSON: {source}{}", path.as_ref().map(|p| format!(": {}", p.display())).unwrap_or_default())]
    SampleJson {
        /// The sample file, when read from one.
        path: Option<PathBuf>,
        /// What serde said, with line and column.
        source: serde_json::Error,
    },
    /// A prompt template that does not compile or render.
    #[error("prompt template error: {message}{}", path.as_ref().map(|p| format!(": {}", p.display())).unwrap_or_default())]
    Template {
        /// What the template engine said, with the line.
        message: String,
        /// The template file, when read from one.
        path: Option<PathBuf>,
    },
    /// A frame that cannot go into episode memory.
    #[error("invalid frame: {0}")]
    InvalidFrame(String),
    /// Asked for a sample or for actions before any frame was recorded.
    #[error("episode memory holds no frame yet")]
    NoFrames,
    /// A rendered request that could not be serialized.
    #[error("cannot serialize request: {0}")]
    Serialize(#[source] serde_json::Error),
}

/// The result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong loading a checkpoint or running the model.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file the checkpoint or adapter needs is not there.
    #[error("missing {what}: {}", path.display())]
    Missing {
        /// What the file is for.
        what: &'static str,
        /// Where it was looked for.
        path: PathBuf,
    },
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A JSON file does not parse or does not have the expected form.
    #[error("invalid {what}: {message}: {}", path.display())]
    Json {
        /// What the file is for.
        what: &'static str,
        /// The parser's message.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// The config describes a model this crate does not run.
    #[error("unsupported model: {0}")]
    Unsupported(String),
    /// A weight is absent or has the wrong shape.
    #[error("weight {name}: {message}")]
    Weight {
        /// The tensor's name in the checkpoint.
        name: String,
        /// What is wrong with it.
        message: String,
    },
    /// The LoRA adapter cannot be merged into this base model.
    #[error("adapter {}: {message}", path.display())]
    Adapter {
        /// The adapter folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The tokenizer could not be loaded or failed on the prompt.
    #[error("tokenizer: {0}")]
    Tokenizer(String),
    /// The chat template does not compile or does not render these messages.
    #[error("chat template: {0}")]
    Template(String),
    /// An image could not be decoded or is outside the processor's limits.
    #[error("image {index}: {message}")]
    Image {
        /// The image's position in the request (0-based).
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// The request is malformed (message layout, options, sizes).
    #[error("bad request: {0}")]
    Request(String),
    /// The request is past one of the [`crate::PromptLimits`] (or the model's positions).
    #[error("{what}: {value} is over the limit of {max} ({limit})")]
    Limit {
        /// Which limit.
        limit: Limit,
        /// What was counted, in words.
        what: String,
        /// The request's count.
        value: u64,
        /// The limit.
        max: u64,
    },
    /// An EgoActing sample could not be rendered (template, unreadable image).
    #[error(transparent)]
    Context(#[from] ego_context::Error),
    /// A tensor operation failed.
    #[error("tensor: {0}")]
    Candle(#[from] candle_core::Error),
}

/// The limits of one request ([`crate::PromptLimits`], and the model's positions).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// `max_images`.
    Images,
    /// `max_image_pixels`.
    ImagePixels,
    /// `max_prompt_tokens`.
    PromptTokens,
    /// The model's `max_position_embeddings` (prompt and answer together).
    Positions,
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Limit::Images => "max_images",
            Limit::ImagePixels => "max_image_pixels",
            Limit::PromptTokens => "max_prompt_tokens",
            Limit::Positions => "max_position_embeddings",
        })
    }
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn weight(name: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Weight {
            name: name.into(),
            message: message.into(),
        }
    }
}

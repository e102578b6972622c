//! Errors of the dataset builders.

use std::path::PathBuf;

/// Anything that can go wrong while building or exporting a dataset.
///
/// Input errors name the file last and, where there is one, the line
/// (`path:line: message` reads as `message` … `path:line`).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A line of an input file is malformed.
    #[error("{message} at {}:{line}", path.display())]
    Line {
        /// What was wrong.
        message: String,
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
    },
    /// An input file is malformed as a whole (no line to point at).
    #[error("{message}: {}", path.display())]
    Input {
        /// What was wrong.
        message: String,
        /// The file or folder.
        path: PathBuf,
    },
    /// A JSON input does not match its documented format.
    #[error("invalid JSON ({cause}): {}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// What serde said (with line and column).
        cause: serde_json::Error,
    },
    /// A file could not be read or written.
    #[error("cannot {what} ({cause}): {}", path.display())]
    Io {
        /// read, write, rename, list…
        what: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        cause: std::io::Error,
    },
    /// The output folder holds a dataset built with other arguments.
    #[error(
        "the folder holds a dataset built with other arguments (source or parameters differ); use another --out or remove it: {}",
        path.display()
    )]
    Mismatch {
        /// The manifest.
        path: PathBuf,
    },
    /// The output folder holds a build of the same arguments from other input contents.
    #[error(
        "{input} changed since the dataset in this folder was built from it (its SHA-256 differs); \
         use another --out or remove it: {}",
        path.display()
    )]
    InputChanged {
        /// The manifest.
        path: PathBuf,
        /// The input file.
        input: String,
    },
    /// An option is out of range.
    #[error("invalid option: {0}")]
    Option(String),
    /// A sample does not export (its `<image>` count differs from its images…).
    #[error("{message} at {}:{line}", path.display())]
    Export {
        /// What was wrong.
        message: String,
        /// The shard.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
    },
    /// The context crate refused a sample or an image.
    #[error(transparent)]
    Context(#[from] ego_context::Error),
    /// The simulator refused an episode.
    #[error(transparent)]
    Sim(#[from] ego_sim::Error),
    /// The runtime refused its configuration.
    #[error(transparent)]
    Runtime(#[from] ego_runtime::Error),
}

/// Results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(what: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            what,
            path: path.into(),
            cause: source,
        }
    }

    pub(crate) fn line(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        Self::Line {
            message: message.into(),
            path: path.into(),
            line,
        }
    }

    pub(crate) fn input(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Input {
            message: message.into(),
            path: path.into(),
        }
    }
}

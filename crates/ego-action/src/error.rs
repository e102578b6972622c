//! Errors of the action language.

use std::fmt;
use std::ops::Range;
use std::path::PathBuf;

use crate::normalize::escape_controls;

/// Anything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Model output that is not a valid action sequence.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// A keyword file that is not valid TOML or has unknown fields.
    #[error("invalid keyword file {path}: {source}")]
    KeywordFile {
        /// The file.
        path: PathBuf,
        /// What TOML said.
        source: Box<toml::de::Error>,
    },
    /// A keyword file entry that cannot be used.
    #[error("invalid keyword in {path}: {message}")]
    InvalidKeyword {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A file that could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An action JSON object that does not describe a valid action.
    #[error("invalid action JSON: {0}")]
    Json(String),
}

/// The result type of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Why a phrase of model output could not be read, and where.
///
/// `Display` shows the fragment with control characters escaped and cut to
/// 200 characters: model text reaches terminals through it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ParseError {
    /// What was wrong.
    pub kind: ParseErrorKind,
    /// Byte range of the offending phrase in the input.
    pub span: Range<usize>,
    /// The offending phrase.
    pub fragment: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const SHOWN: usize = 200;
        let fragment = escape_controls(&self.fragment);
        let (shown, ellipsis) = match fragment.char_indices().nth(SHOWN) {
            Some((i, _)) => (&fragment[..i], "\u{2026}"),
            None => (&fragment[..], ""),
        };
        write!(
            f,
            "{} in `{shown}{ellipsis}` at bytes {}..{}",
            self.kind, self.span.start, self.span.end
        )
    }
}

/// The kinds of parse error.
#[derive(Debug, Clone, PartialEq)]
pub enum ParseErrorKind {
    /// The input holds no action at all.
    Empty,
    /// An SLA without a magnitude (`Turn left`).
    MissingMagnitude,
    /// An SLA whose magnitude is not a number (`Turn left some degrees`).
    UnreadableMagnitude,
    /// A magnitude that is infinite or not a number.
    NonFinite,
    /// A magnitude beyond the configured limit.
    OutOfRange {
        /// The magnitude, in degrees or metres.
        value: f64,
        /// The limit, in the same unit.
        limit: f64,
        /// `degrees` or `meters`.
        unit: &'static str,
    },
    /// A unit of the wrong dimension (`Turn left 3 meters`).
    WrongUnit {
        /// The unit as written.
        unit: String,
        /// `degrees` or `meters`.
        expected: &'static str,
    },
    /// Text after the magnitude and unit that is not part of the action.
    TrailingText(String),
    /// A direction this SLA does not have (`Look left`: the head only pitches).
    UnsupportedDirection(String),
    /// A quote that is never closed.
    UnterminatedQuote,
    /// A speech action with nothing to say.
    EmptyUtterance,
    /// A natural-language command without a single letter, with the replacement
    /// character of broken decoding, or with a control character (`��`, `1 2 3`):
    /// garbled model output, not a command.
    NotText,
    /// A phrase that is none of the kinds of action: no motion, and no stop,
    /// speech, preset or manipulation verb of the keyword table at its start
    /// (`Error: CUDA out of memory`, `I'm sorry, I cannot help with that.`,
    /// `Rotate the plan`), or a word that mixes Latin with another script (a
    /// Cyrillic `Т` in `Тurn`). Nothing runs on it.
    Unrecognized,
    /// A motion verb with a magnitude but no direction (`Turn 30 degrees`,
    /// `Move 2 meters`).
    MissingDirection,
    /// Model output longer than the parser reads.
    TooLong {
        /// Its length, bytes.
        len: usize,
        /// The limit, bytes ([`crate::ParseOptions::max_input_bytes`]).
        limit: usize,
    },
    /// One phrase between hard separators with more `, ` and ` and ` separators than
    /// the parser weighs ([`crate::MAX_SOFT_SEPARATORS`]): not an answer, and
    /// each one costs a look at the rest of the phrase.
    TooManySeparators {
        /// The limit.
        limit: usize,
    },
}

impl fmt::Display for ParseErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParseErrorKind::Empty => f.write_str("no action"),
            ParseErrorKind::NotText => {
                f.write_str("not a command: no letters, broken text (U+FFFD) or control characters")
            }
            ParseErrorKind::MissingMagnitude => f.write_str("missing magnitude"),
            ParseErrorKind::UnreadableMagnitude => f.write_str("unreadable magnitude"),
            ParseErrorKind::NonFinite => f.write_str("non-finite magnitude"),
            ParseErrorKind::OutOfRange { value, limit, unit } => {
                write!(
                    f,
                    "magnitude {value} {unit} beyond the limit of {limit} {unit}"
                )
            }
            ParseErrorKind::WrongUnit { unit, expected } => {
                let unit = escape_controls(unit);
                write!(f, "unit `{unit}` where {expected} are expected")
            }
            ParseErrorKind::TrailingText(t) => {
                let t = escape_controls(t);
                write!(f, "unexpected text `{t}` after the magnitude")
            }
            ParseErrorKind::UnsupportedDirection(d) => {
                write!(f, "unsupported direction `{}`", escape_controls(d))
            }
            ParseErrorKind::UnterminatedQuote => f.write_str("unterminated quote"),
            ParseErrorKind::EmptyUtterance => f.write_str("speech without an utterance"),
            ParseErrorKind::Unrecognized => f.write_str(
                "unrecognized action (no motion, stop, speech, preset or manipulation verb)",
            ),
            ParseErrorKind::MissingDirection => f.write_str("motion without a direction"),
            ParseErrorKind::TooLong { len, limit } => {
                write!(
                    f,
                    "model output of {len} bytes beyond the limit of {limit} bytes"
                )
            }
            ParseErrorKind::TooManySeparators { limit } => write!(
                f,
                "more than {limit} `, ` and ` and ` separators in one phrase"
            ),
        }
    }
}

//! The EgoActing action language: types, parser, canonical printer, keyword
//! routing, motion aggregation and unigram F1.
//!
//! The model writes actions as text (`Turn left 30.0 degrees; Move forward
//! 0.26 meters; Pick up the cup`). [`parse`] reads real, messy outputs into
//! [`Action`]s, [`print`] writes the paper's canonical form back, and
//! `print(parse(x))` is a fixed point. Structured language actions ([`Motion`])
//! are quantized to the printed resolution (0.1 degree, 0.01 metre), so
//! `parse(print(a)) == a` for every action. Natural language actions are a
//! closed set, recognised and routed by a [`KeywordTable`] that users can
//! extend from TOML: text that is neither a motion nor starts with a keyword is
//! [`ParseErrorKind::Unrecognized`], never a command. What models wrap actions
//! in (Markdown, quotes, invisible characters, compatibility forms) is
//! normalised away first; [`escape_controls`] makes model text safe to print.
//!
//! ```
//! use ego_action::{parse, print, Action, Route};
//! let actions = parse("Next action: turn left 30deg, Pick up the cup.").unwrap();
//! assert_eq!(print(&actions), "Turn left 30.0 degrees; Pick up the cup");
//! assert_eq!(actions[1].route(), Route::Manipulation);
//! ```

mod action;
mod aggregate;
mod error;
mod f1;
mod json;
mod keywords;
mod motion;
mod normalize;
mod parse;

pub use self::action::{Action, Interaction, Manipulation, Route, STOP_TEXT, Speech, print};
pub use self::aggregate::{MotionDelta, Thresholds, aggregate};
pub use self::error::{Error, ParseError, ParseErrorKind, Result};
pub use self::f1::{is_letter_or_digit, tokens, unigram_f1};
pub use self::keywords::{KeywordTable, PresetKeyword, SpeechKeyword};
pub use self::motion::{Axis, Motion, MotionKind};
pub use self::normalize::escape_controls;
pub use self::parse::{
    MAX_SOFT_SEPARATORS, ParseOptions, Parsed, parse, parse_spanned, parse_with,
};

//! The parser from raw model output to actions.
//!
//! Accepted forms, beyond the canonical ones:
//! - separators `;`, newlines and ` and then ` always; `, ` and ` and ` where
//!   one side is a structured action or the right side starts with `then` or a
//!   keyword of the table (so `Place the plate on the desk, next to the cup`
//!   stays one manipulation command). Separators inside double quotes
//!   (straight or curly) within a phrase never split (`Ask "Left; or right?"`);
//!   quotes around a whole phrase come off, as around the whole answer, and what
//!   they held is parsed as a sequence (`Stop; "Say hi; Wave"` is three actions).
//! - leading phrases (`The next action is`, `Next action:`, `Actions:`, …),
//!   list markers (`- `, `1. `), leading `then` / `and`, trailing periods,
//!   any letter case, surrounding white space;
//! - magnitudes as integers, decimals or with an exponent, with or without a
//!   space before the unit, in degrees (degree, degrees, deg, °), radians,
//!   metres (meter(s), metre(s), m), centimetres (centimeter(s), cm) or
//!   millimetres; a bare number is degrees or metres; a negative magnitude flips
//!   the direction; `by`/`for` after the direction is skipped;
//! - motion synonyms: `Rotate`/`Spin left d` are turns; `Walk`/`Go`/`Step`
//!   `forward`/`ahead`/`straight`/`back(ward)` are moves; `Move`/`Walk`/`Go`/
//!   `Step`/`Strafe`/`Sidestep`/`Side-step`/`Sidewalk left d` and `Left
//!   strafe d` are sidewalks; `Look upward d`; a bare `Rise d`/`Lower d`, `Stand
//!   up d` and `Crouch (down) d` change the height;
//! - what [`crate::normalize`] removes first: invisible characters, NFKC
//!   compatibility forms, Markdown emphasis and code spans, quotes around the
//!   whole answer or around one phrase.
//!
//! A phrase that starts like an SLA (`Turn left`, `Move forward`, …) must carry
//! a readable magnitude, or it is an error naming its byte range: it is never
//! passed on as a manipulation command. A motion verb followed by a number
//! (`Turn 30 degrees`) is [`ParseErrorKind::MissingDirection`]. Any other
//! phrase must start with a keyword of the table (stop, speech, preset or
//! manipulation verb), or it is [`ParseErrorKind::Unrecognized`]: the set of
//! natural language actions is closed.

use std::ops::Range;
use std::sync::LazyLock;

use unicode_script::{Script, UnicodeScript};

use crate::action::{Action, Interaction, Manipulation, Speech};
use crate::error::{ParseError, ParseErrorKind};
use crate::keywords::{Class, KeywordTable, is_quote};
use crate::motion::{Motion, MotionKind};
use crate::normalize::{normalize, wrapped_in_quotes};

/// Parser settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseOptions {
    /// Largest magnitude of one angular action, degrees (default 360).
    pub max_degrees: f64,
    /// Largest magnitude of one linear action, metres (default 5).
    pub max_meters: f64,
    /// The NLA keyword table.
    pub keywords: KeywordTable,
    /// Longest model output read, bytes (default 65536; an answer of a few
    /// hundred tokens is a few kilobytes). Longer text is [`ParseErrorKind::TooLong`].
    pub max_input_bytes: usize,
}

impl Default for ParseOptions {
    fn default() -> ParseOptions {
        ParseOptions {
            max_degrees: 360.0,
            max_meters: 5.0,
            keywords: KeywordTable::default(),
            max_input_bytes: 64 * 1024,
        }
    }
}

/// One parsed action with the byte range of its phrase in the input.
#[derive(Debug, Clone, PartialEq)]
pub struct Parsed {
    /// The action.
    pub action: Action,
    /// Where its phrase stands in the input.
    pub span: Range<usize>,
}

static DEFAULT_OPTIONS: LazyLock<ParseOptions> = LazyLock::new(ParseOptions::default);

/// Parses model output with the default options.
pub fn parse(text: &str) -> Result<Vec<Action>, ParseError> {
    parse_with(text, &DEFAULT_OPTIONS)
}

/// Parses model output with the given options.
pub fn parse_with(text: &str, options: &ParseOptions) -> Result<Vec<Action>, ParseError> {
    Ok(parse_spanned(text, options)?
        .into_iter()
        .map(|p| p.action)
        .collect())
}

/// Parses model output, keeping each action's byte range (into `original`).
pub fn parse_spanned(original: &str, options: &ParseOptions) -> Result<Vec<Parsed>, ParseError> {
    if original.len() > options.max_input_bytes {
        let cut = (0..=options.max_input_bytes.min(80))
            .rev()
            .find(|&i| original.is_char_boundary(i))
            .unwrap_or(0);
        return Err(ParseError {
            kind: ParseErrorKind::TooLong {
                len: original.len(),
                limit: options.max_input_bytes,
            },
            span: 0..original.len(),
            fragment: original[..cut].to_string(),
        });
    }
    let normalized = normalize(original);
    let back = |e: ParseError| {
        let span = normalized.original_span(e.span);
        ParseError {
            fragment: original[span.clone()].to_string(),
            span,
            kind: e.kind,
        }
    };
    let mut parsed = parse_normalized(&normalized.text, options).map_err(back)?;
    for p in &mut parsed {
        p.span = normalized.original_span(p.span.clone());
    }
    Ok(parsed)
}

fn parse_normalized(text: &str, options: &ParseOptions) -> Result<Vec<Parsed>, ParseError> {
    let segments = split_hard(text, 0)?;
    let mut out = Vec::new();
    for seg in segments {
        let mut s = seg.range.start;
        for &(p, len) in &seg.soft {
            // Candidates can overlap (", and "): one already split past this one.
            if p < s {
                continue;
            }
            let (left, wrapped) = clean(text, s..p);
            if left.is_empty() {
                continue;
            }
            let (right, _) = clean(text, p + len..seg.range.end);
            if sla_head(&text[left.clone()]).is_some() || starts_action(&text[right], options) {
                push_cleaned(text, left, wrapped, options, &mut out)?;
                s = p + len;
            }
        }
        let (last, wrapped) = clean(text, s..seg.range.end);
        if !last.is_empty() {
            push_cleaned(text, last, wrapped, options, &mut out)?;
        }
    }
    if out.is_empty() {
        return Err(error(text, 0..text.len(), ParseErrorKind::Empty));
    }
    Ok(out)
}

fn error(text: &str, span: Range<usize>, kind: ParseErrorKind) -> ParseError {
    ParseError {
        kind,
        fragment: text[span.clone()].to_string(),
        span,
    }
}

const LEAD_PHRASES: [&str; 12] = [
    "the next actions are",
    "the next action is",
    "next actions",
    "next action",
    "next step",
    "actions",
    "action",
    "answer",
    "output",
    "assistant",
    "response",
    "the action is",
];

/// Byte offset after any leading phrases such as `Next action:`.
fn skip_lead_phrases(text: &str) -> usize {
    let mut i = 0;
    loop {
        let rest = &text[i..];
        let trimmed = rest.trim_start();
        let at = i + (rest.len() - trimmed.len());
        let mut advanced = false;
        for p in LEAD_PHRASES {
            if trimmed.len() >= p.len()
                && trimmed.as_bytes()[..p.len()].eq_ignore_ascii_case(p.as_bytes())
            {
                let after = &trimmed[p.len()..];
                // "action" alone must end in a colon ("Action: ..."), the long
                // phrases may be followed by white space or a colon.
                let colon = after.trim_start().starts_with(':');
                let long =
                    p.contains(' ') && after.starts_with(|c: char| c.is_whitespace() || c == ':');
                if colon || long {
                    let after_ws = after.trim_start();
                    let after_colon = after_ws.strip_prefix(':').unwrap_or(after_ws);
                    i = text.len() - after_colon.len();
                    advanced = true;
                    break;
                }
            }
        }
        if !advanced {
            return at;
        }
    }
}

/// Most `, ` and ` and ` separators weighed in one phrase between hard separators. Each
/// one is weighed by a look at the rest of the phrase, so a phrase of thousands (a model
/// repeating `, ` to its token limit) would cost seconds; an answer has a few.
pub const MAX_SOFT_SEPARATORS: usize = 256;

struct HardSegment {
    range: Range<usize>,
    /// Candidate soft separators: (byte position, length).
    soft: Vec<(usize, usize)>,
}

/// Splits at `;`, newlines and ` and then ` outside quotes, recording `, ` and
/// ` and ` as soft candidates.
fn split_hard(text: &str, start: usize) -> Result<Vec<HardSegment>, ParseError> {
    let bytes = text.as_bytes();
    let mut segments = Vec::new();
    let mut seg_start = start;
    let mut soft = Vec::new();
    let mut quote_open: Option<usize> = None;
    let mut i = start;
    while i < bytes.len() {
        let c = text[i..].chars().next().unwrap_or(' ');
        if is_quote(c) {
            quote_open = if quote_open.is_some() { None } else { Some(i) };
            i += c.len_utf8();
            continue;
        }
        if quote_open.is_none() {
            let hard = match bytes[i] {
                b';' | b'\n' | b'\r' => Some(1),
                b' ' if ascii_prefix(&bytes[i..], b" and then ") => Some(10),
                _ => None,
            };
            if let Some(len) = hard {
                // A soft candidate that overlaps this separator (", and then ") is not one.
                soft.retain(|&(p, l)| p + l <= i);
                segments.push(HardSegment {
                    range: seg_start..i,
                    soft: std::mem::take(&mut soft),
                });
                i += len;
                seg_start = i;
                continue;
            }
            let len = if ascii_prefix(&bytes[i..], b", ") {
                2
            } else if ascii_prefix(&bytes[i..], b" and ") {
                5
            } else {
                0
            };
            if len > 0 {
                if soft.len() == MAX_SOFT_SEPARATORS {
                    return Err(error(
                        text,
                        seg_start..i + len,
                        ParseErrorKind::TooManySeparators {
                            limit: MAX_SOFT_SEPARATORS,
                        },
                    ));
                }
                soft.push((i, len));
            }
        }
        i += c.len_utf8();
    }
    if let Some(q) = quote_open {
        return Err(error(
            text,
            q..text.len(),
            ParseErrorKind::UnterminatedQuote,
        ));
    }
    segments.push(HardSegment {
        range: seg_start..text.len(),
        soft,
    });
    Ok(segments)
}

fn ascii_prefix(bytes: &[u8], prefix: &[u8]) -> bool {
    bytes.len() >= prefix.len() && bytes[..prefix.len()].eq_ignore_ascii_case(prefix)
}

/// A phrase as [`clean`] left it: taken as one phrase or, where quotes around the whole
/// phrase came off, what they held parsed as a sequence of its own, as the quotes around
/// a whole answer are. Bare, `Say hi to the boy; Wave` is two actions; it is two inside
/// such quotes too (`Stop; "Say hi to the boy; Wave"`), so no action's text holds a
/// separator that its printed form would split at. Quotes inside a phrase (`Ask "Left;
/// or right?"`) still never split.
fn push_cleaned(
    text: &str,
    span: Range<usize>,
    wrapped: bool,
    options: &ParseOptions,
    out: &mut Vec<Parsed>,
) -> Result<(), ParseError> {
    if !wrapped {
        return push_phrase(text, span, options, out);
    }
    let at = span.start;
    let shift = |r: Range<usize>| r.start + at..r.end + at;
    let inner = parse_normalized(&text[span.clone()], options).map_err(|e| ParseError {
        span: shift(e.span),
        ..e
    })?;
    out.extend(inner.into_iter().map(|p| Parsed {
        span: shift(p.span),
        ..p
    }));
    Ok(())
}

/// Trims white space, list markers, leading connectives and trailing periods, and quotes
/// around the whole phrase; also says whether any such quotes came off.
fn clean(text: &str, range: Range<usize>) -> (Range<usize>, bool) {
    let (mut a, mut b) = (range.start, range.end);
    let mut wrapped = false;
    loop {
        let before = (a, b);
        let s = &text[a..b];
        let t = s.trim_start();
        a += s.len() - t.len();
        let s = &text[a..b];
        b = a + s.trim_end().len();
        a += skip_lead_phrases(&text[a..b]);
        let s = &text[a..b];
        if let Some(stripped) = strip_lead(s) {
            a = b - stripped.len();
        }
        // Trailing periods, commas and white space in any mix, at once: one layer a
        // pass made a long run of ` ,` cost a pass per character.
        let s = &text[a..b];
        b = a + s
            .trim_end_matches(|c: char| c.is_whitespace() || c == '.' || c == ',')
            .len();
        let s = &text[a..b];
        if wrapped_in_quotes(s) {
            let (open, close) = (s.chars().next(), s.chars().next_back());
            a += open.map_or(0, char::len_utf8);
            b -= close.map_or(0, char::len_utf8);
            wrapped = true;
        }
        if (a, b) == before {
            return (a..b, wrapped);
        }
    }
}

/// The phrase without one leading list marker or connective, if it has one.
fn strip_lead(s: &str) -> Option<&str> {
    for marker in ["- ", "* ", "\u{2022} "] {
        if let Some(rest) = s.strip_prefix(marker) {
            return Some(rest);
        }
    }
    let digits = s.bytes().take_while(u8::is_ascii_digit).count();
    if digits > 0 && digits < 4 {
        let rest = &s[digits..];
        if let Some(r) = rest.strip_prefix(". ").or_else(|| rest.strip_prefix(") ")) {
            return Some(r);
        }
    }
    for word in ["and then", "then", "and", "next", "finally"] {
        if s.len() > word.len() && s.as_bytes()[..word.len()].eq_ignore_ascii_case(word.as_bytes())
        {
            let rest = &s[word.len()..];
            if rest.starts_with(|c: char| c.is_whitespace() || c == ',') {
                return Some(rest.trim_start_matches(',').trim_start());
            }
        }
    }
    None
}

/// Whether a (cleaned) phrase starts a new action: an SLA, `then`, or a keyword.
fn starts_action(phrase: &str, options: &ParseOptions) -> bool {
    sla_head(phrase).is_some() || options.keywords.starts_any(phrase)
}

/// Why an SLA-shaped phrase has no motion kind.
#[derive(Debug, Clone, PartialEq)]
enum HeadError {
    /// `Look left`: the head only pitches.
    UnsupportedDirection(String),
    /// `Turn 30 degrees`.
    MissingDirection,
}

/// The head of an SLA-shaped phrase: its kind (or why it has none) and the
/// byte offset where the magnitude starts.
fn sla_head(phrase: &str) -> Option<(Result<MotionKind, HeadError>, usize)> {
    use MotionKind as K;

    let (w1, e1) = word(phrase, 0)?;
    let (verb, after_verb) = match (w1.as_str(), next_word(phrase, e1)) {
        ("side", Some((w, e))) if w == "step" => ("sidestep".to_string(), e),
        _ => (w1, e1),
    };
    let next = next_word(phrase, after_verb);
    let direction = next.as_ref().map(|(w, _)| w.as_str());
    // Where the direction word ends (used only where one matched).
    let next_end = next.as_ref().map_or(after_verb, |(_, e)| *e);
    let number_at = |at: usize| starts_with_number(&phrase[at..]).then_some(at);
    let (kind, end) = match verb.as_str() {
        "turn" | "rotate" | "spin" => match direction {
            Some("left") => (Ok(K::TurnLeft), next_end),
            Some("right") => (Ok(K::TurnRight), next_end),
            _ => (Err(HeadError::MissingDirection), number_at(after_verb)?),
        },
        "look" => match direction {
            Some("up" | "upward" | "upwards") => (Ok(K::LookUp), next_end),
            Some("down" | "downward" | "downwards") => (Ok(K::LookDown), next_end),
            Some(d @ ("left" | "right")) => (
                Err(HeadError::UnsupportedDirection(d.to_string())),
                next_end,
            ),
            _ => (Err(HeadError::MissingDirection), number_at(after_verb)?),
        },
        "move" | "walk" | "go" | "step" => match direction {
            Some("forward" | "forwards" | "ahead" | "straight") => (Ok(K::MoveForward), next_end),
            Some("backward" | "backwards" | "back") => (Ok(K::MoveBackward), next_end),
            Some("left") => (Ok(K::SidewalkLeft), next_end),
            Some("right") => (Ok(K::SidewalkRight), next_end),
            _ => (Err(HeadError::MissingDirection), number_at(after_verb)?),
        },
        "sidewalk" | "strafe" | "sidestep" => match direction {
            Some("left") => (Ok(K::SidewalkLeft), next_end),
            Some("right") => (Ok(K::SidewalkRight), next_end),
            _ => (Err(HeadError::MissingDirection), number_at(after_verb)?),
        },
        "left" | "right" => match direction {
            Some("sidewalk" | "sidestep" | "strafe") => {
                let kind = if verb == "left" {
                    K::SidewalkLeft
                } else {
                    K::SidewalkRight
                };
                (Ok(kind), next_end)
            }
            _ => return None,
        },
        "rise" => match direction {
            Some("up") => (Ok(K::RiseUp), next_end),
            _ => (Ok(K::RiseUp), number_at(after_verb)?),
        },
        "stand" => match direction {
            Some("up") => (Ok(K::RiseUp), next_end),
            _ => return None,
        },
        "lower" | "crouch" | "squat" => match direction {
            Some("down") => (Ok(K::LowerDown), next_end),
            _ => (Ok(K::LowerDown), number_at(after_verb)?),
        },
        _ => return None,
    };
    Some((kind, end))
}

/// Whether `s` (after white space and a `by`/`for`) starts with a number.
fn starts_with_number(s: &str) -> bool {
    let s = skip_filler(s);
    let s = s.strip_prefix(['-', '+', '\u{2212}']).unwrap_or(s);
    s.starts_with(|c: char| c.is_ascii_digit())
        || (s.starts_with('.') && s[1..].starts_with(|c: char| c.is_ascii_digit()))
}

/// `s` without leading white space and one `by ` or `for `.
fn skip_filler(s: &str) -> &str {
    let mut rest = s.trim_start();
    for filler in ["by ", "for "] {
        if rest.len() >= filler.len()
            && rest.as_bytes()[..filler.len()].eq_ignore_ascii_case(filler.as_bytes())
        {
            rest = rest[filler.len()..].trim_start();
        }
    }
    rest
}

/// The word after the white space at `at`, if there is white space and a word.
fn next_word(s: &str, at: usize) -> Option<(String, usize)> {
    let after = &s[at..];
    let ws = after.len() - after.trim_start().len();
    if ws == 0 {
        return None;
    }
    word(s, at + ws)
}

/// The lowercase ASCII word starting at `at` (letters, and hyphens between
/// letters, which it drops: `side-step` is `sidestep`), and where it ends.
fn word(s: &str, at: usize) -> Option<(String, usize)> {
    let bytes = s.as_bytes();
    let mut end = at;
    let mut out = String::new();
    loop {
        let n = bytes[end..]
            .iter()
            .take_while(|b| b.is_ascii_alphabetic())
            .count();
        if n == 0 {
            break;
        }
        out.push_str(&s[end..end + n].to_ascii_lowercase());
        end += n;
        let hyphen_then_letter = bytes.get(end) == Some(&b'-')
            && bytes.get(end + 1).is_some_and(u8::is_ascii_alphabetic);
        if !hyphen_then_letter {
            break;
        }
        end += 1;
    }
    if out.is_empty() {
        return None;
    }
    // A word must end at a non-letter (ASCII letters are checked above; a
    // non-ASCII letter glued on, as in "lefté", makes it another word).
    if s[end..].chars().next().is_some_and(char::is_alphabetic) {
        return None;
    }
    Some((out, end))
}

fn push_phrase(
    text: &str,
    span: Range<usize>,
    options: &ParseOptions,
    out: &mut Vec<Parsed>,
) -> Result<(), ParseError> {
    let phrase = &text[span.clone()];
    let action = match sla_head(phrase) {
        Some((Ok(kind), end)) => {
            let motion = parse_magnitude(kind, &phrase[end..], options)
                .map_err(|kind| error(text, span.clone(), kind))?;
            Action::Motion(motion)
        }
        Some((Err(HeadError::UnsupportedDirection(direction)), _)) => {
            return Err(error(
                text,
                span,
                ParseErrorKind::UnsupportedDirection(direction),
            ));
        }
        Some((Err(HeadError::MissingDirection), _)) => {
            return Err(error(text, span, ParseErrorKind::MissingDirection));
        }
        None => parse_nla(phrase, options).map_err(|kind| error(text, span.clone(), kind))?,
    };
    out.push(Parsed { action, span });
    Ok(())
}

const ANGULAR_UNITS: [(&str, f64); 10] = [
    ("", 1.0),
    ("degree", 1.0),
    ("degrees", 1.0),
    ("deg", 1.0),
    ("degs", 1.0),
    ("\u{b0}", 1.0),
    ("rad", 180.0 / std::f64::consts::PI),
    ("rads", 180.0 / std::f64::consts::PI),
    ("radian", 180.0 / std::f64::consts::PI),
    ("radians", 180.0 / std::f64::consts::PI),
];

const LINEAR_UNITS: [(&str, f64); 15] = [
    ("", 1.0),
    ("meter", 1.0),
    ("meters", 1.0),
    ("metre", 1.0),
    ("metres", 1.0),
    ("m", 1.0),
    ("centimeter", 0.01),
    ("centimeters", 0.01),
    ("centimetre", 0.01),
    ("centimetres", 0.01),
    ("cm", 0.01),
    ("millimeter", 0.001),
    ("millimeters", 0.001),
    ("millimetre", 0.001),
    ("mm", 0.001),
];

fn parse_magnitude(
    kind: MotionKind,
    rest: &str,
    options: &ParseOptions,
) -> Result<Motion, ParseErrorKind> {
    let rest = skip_filler(rest);
    if rest.is_empty() {
        return Err(ParseErrorKind::MissingMagnitude);
    }
    let (number, after) = lex_number(rest)?;
    let after = after.trim_start();
    let unit_len: usize = after
        .chars()
        .take_while(|c| c.is_alphabetic() || *c == '\u{b0}' || *c == '\u{ba}')
        .map(char::len_utf8)
        .sum();
    let unit = &after[..unit_len];
    let trailing = after[unit_len..].trim();
    if !trailing.is_empty() {
        return Err(ParseErrorKind::TrailingText(trailing.to_string()));
    }
    let unit_lc = unit.to_lowercase().replace('\u{ba}', "\u{b0}");
    let angular = kind.axis().is_angular();
    let (table, expected, limit): (&[(&str, f64)], _, _) = if angular {
        (&ANGULAR_UNITS, "degrees", options.max_degrees)
    } else {
        (&LINEAR_UNITS, "meters", options.max_meters)
    };
    let Some(&(_, factor)) = table.iter().find(|(u, _)| *u == unit_lc) else {
        return Err(ParseErrorKind::WrongUnit {
            unit: unit.to_string(),
            expected,
        });
    };
    let value = number * factor;
    if !value.is_finite() {
        return Err(ParseErrorKind::NonFinite);
    }
    if value.abs() > limit {
        return Err(ParseErrorKind::OutOfRange {
            value: value.abs(),
            limit,
            unit: expected,
        });
    }
    Motion::new(kind, value).ok_or(ParseErrorKind::OutOfRange {
        value: value.abs(),
        limit: 1.0e6,
        unit: expected,
    })
}

/// A number at the start of `s` and the text after it.
fn lex_number(s: &str) -> Result<(f64, &str), ParseErrorKind> {
    let (negative, body) =
        if let Some(r) = s.strip_prefix('-').or_else(|| s.strip_prefix('\u{2212}')) {
            (true, r)
        } else {
            (false, s.strip_prefix('+').unwrap_or(s))
        };
    let bytes = body.as_bytes();
    let mut i = bytes.iter().take_while(|b| b.is_ascii_digit()).count();
    let int_digits = i;
    let mut frac_digits = 0;
    if bytes.get(i) == Some(&b'.') {
        frac_digits = bytes[i + 1..]
            .iter()
            .take_while(|b| b.is_ascii_digit())
            .count();
        if int_digits + frac_digits > 0 {
            i += 1 + frac_digits;
        }
    }
    if int_digits + frac_digits == 0 {
        let word: String = body
            .chars()
            .take_while(char::is_ascii_alphabetic)
            .collect::<String>()
            .to_ascii_lowercase();
        return Err(if matches!(word.as_str(), "inf" | "infinity" | "nan") {
            ParseErrorKind::NonFinite
        } else {
            ParseErrorKind::UnreadableMagnitude
        });
    }
    // An exponent only when digits follow it, so "5e" is not swallowed.
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1;
        if matches!(bytes.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        let exp_digits = bytes[j.min(bytes.len())..]
            .iter()
            .take_while(|b| b.is_ascii_digit())
            .count();
        if exp_digits > 0 {
            i = j + exp_digits;
        }
    }
    let value: f64 = body[..i]
        .parse()
        .map_err(|_| ParseErrorKind::UnreadableMagnitude)?;
    if !value.is_finite() {
        return Err(ParseErrorKind::NonFinite);
    }
    Ok((if negative { -value } else { value }, &body[i..]))
}

fn parse_nla(phrase: &str, options: &ParseOptions) -> Result<Action, ParseErrorKind> {
    // Garbled output must not reach a skill (a VLA would move the arms on it).
    let broken = |c: char| c == '\u{fffd}' || (c.is_control() && !c.is_whitespace());
    if phrase.chars().any(broken) || !phrase.chars().any(char::is_alphabetic) {
        return Err(ParseErrorKind::NotText);
    }
    if has_mixed_script_word(phrase) {
        return Err(ParseErrorKind::Unrecognized);
    }
    let text = straighten_quotes(phrase);
    Ok(match options.keywords.classify(phrase) {
        Class::Stop => Action::Stop,
        Class::Speech { verb, keyword_len } => {
            let utterance = utterance(&text, keyword_len).ok_or(ParseErrorKind::EmptyUtterance)?;
            Action::Speech(Speech {
                verb: verb.to_string(),
                utterance,
                text,
            })
        }
        Class::Preset(preset) => Action::Interaction(Interaction {
            preset: preset.to_string(),
            text,
        }),
        Class::Manipulation(verb) => Action::Manipulation(Manipulation {
            verb: verb.to_string(),
            text,
        }),
        Class::Unrecognized => return Err(ParseErrorKind::Unrecognized),
    })
}

/// Whether a word mixes Latin letters with letters of another script (`Тurn`
/// with a Cyrillic `Т`): a confusable, not a word of either.
fn has_mixed_script_word(phrase: &str) -> bool {
    phrase.split(|c: char| !c.is_alphanumeric()).any(|word| {
        let mut latin = false;
        let mut other = false;
        for c in word.chars().filter(|c| c.is_alphabetic()) {
            match c.script() {
                Script::Latin => latin = true,
                Script::Common | Script::Inherited | Script::Unknown => {}
                _ => other = true,
            }
        }
        latin && other
    })
}

fn straighten_quotes(s: &str) -> String {
    s.replace(['\u{201c}', '\u{201d}'], "\"")
}

/// The utterance of a speech phrase: the text between the first and last
/// double quote, or else what follows the keyword (without single quotes).
fn utterance(text: &str, keyword_len: usize) -> Option<String> {
    let u = if let (Some(a), Some(b)) = (text.find('"'), text.rfind('"')) {
        if a < b { text[a + 1..b].trim() } else { "" }
    } else {
        // The keyword is matched on white-space-collapsed text: skip as many
        // words as it has.
        let words = crate::keywords::normalize(text)
            .get(..keyword_len)
            .map_or(1, |k| k.split(' ').count());
        let mut rest = text.trim_start();
        for _ in 0..words {
            let w = rest.find(char::is_whitespace).unwrap_or(rest.len());
            rest = rest[w..].trim_start();
        }
        let rest = rest.trim_start_matches([':', ',']).trim();
        let inner = rest
            .strip_prefix(['\'', '\u{2018}'])
            .and_then(|r| r.strip_suffix(['\'', '\u{2019}']));
        inner.unwrap_or(rest).trim()
    };
    (!u.is_empty()).then(|| u.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::print;

    fn p(s: &str) -> String {
        print(&parse(s).unwrap_or_else(|e| panic!("{s:?}: {e}")))
    }

    fn kind(s: &str) -> ParseErrorKind {
        parse(s).unwrap_err().kind
    }

    #[test]
    fn canonical_forms() {
        for s in [
            "Turn left 30.5 degrees",
            "Look up 10.2 degrees",
            "Move forward 0.26 meters",
            "Left sidewalk 0.40 meters",
            "Rise up 0.12 meters",
            "Lower down 0.08 meters",
            "Stop and no action",
        ] {
            assert_eq!(p(s), s);
        }
    }

    #[test]
    fn separators() {
        let want = "Turn left 30.0 degrees; Pick up the cup";
        assert_eq!(p("Turn left 30 degrees; Pick up the cup"), want);
        assert_eq!(p("Turn left 30 degrees\nPick up the cup"), want);
        assert_eq!(p("Turn left 30 degrees\r\nPick up the cup"), want);
        assert_eq!(p("Turn left 30 degrees, Pick up the cup"), want);
        assert_eq!(p("Turn left 30 degrees and then Pick up the cup"), want);
        assert_eq!(
            p("Turn left 30 degrees and pick up the cup"),
            "Turn left 30.0 degrees; pick up the cup"
        );
        assert_eq!(
            p("Turn left 30 degrees, then pick up the cup."),
            "Turn left 30.0 degrees; pick up the cup"
        );
    }

    #[test]
    fn commas_inside_commands_do_not_split() {
        assert_eq!(
            p("Place the plate on the desk, next to the cup"),
            "Place the plate on the desk, next to the cup"
        );
        assert_eq!(
            p("Pick up the cup and place it on the desk"),
            "Pick up the cup and place it on the desk"
        );
        assert_eq!(
            p("Ask \"Excuse me, where is the kitchen; and then?\""),
            "Ask \"Excuse me, where is the kitchen; and then?\""
        );
    }

    #[test]
    fn leading_phrases_and_case() {
        assert_eq!(
            p("The next action is turn LEFT 30 DEGREES."),
            "Turn left 30.0 degrees"
        );
        assert_eq!(
            p("Next action: move forward 0.5m"),
            "Move forward 0.50 meters"
        );
        assert_eq!(
            p("  next actions:\n- Turn right 15 deg\n- Stop  "),
            "Turn right 15.0 degrees; Stop and no action"
        );
        assert_eq!(
            p("1. Look down 10°\n2. Lower down 8 cm"),
            "Look down 10.0 degrees; Lower down 0.08 meters"
        );
    }

    #[test]
    fn units_and_numbers() {
        assert_eq!(p("Turn left 30deg"), "Turn left 30.0 degrees");
        assert_eq!(p("Turn left 30 degree"), "Turn left 30.0 degrees");
        assert_eq!(p("Turn left 30°"), "Turn left 30.0 degrees");
        assert_eq!(p("Turn left 30"), "Turn left 30.0 degrees");
        assert_eq!(p("Turn right 1.5708 rad"), "Turn right 90.0 degrees");
        assert_eq!(p("Move forward 1 metre"), "Move forward 1.00 meters");
        assert_eq!(p("Move forward 2 metres"), "Move forward 2.00 meters");
        assert_eq!(p("Move forward 2 meter"), "Move forward 2.00 meters");
        assert_eq!(p("Move forward 26 centimeters"), "Move forward 0.26 meters");
        assert_eq!(p("Move forward 26cm"), "Move forward 0.26 meters");
        assert_eq!(p("Move forward .5 m"), "Move forward 0.50 meters");
        assert_eq!(p("Move forward by 0.5 meters"), "Move forward 0.50 meters");
        assert_eq!(p("Move back 0.3 m"), "Move backward 0.30 meters");
        assert_eq!(p("Move left 0.4 m"), "Left sidewalk 0.40 meters");
        assert_eq!(p("Strafe right 0.4 m"), "Right sidewalk 0.40 meters");
        assert_eq!(p("Turn left 3e1 degrees"), "Turn left 30.0 degrees");
    }

    #[test]
    fn negative_flips_direction() {
        assert_eq!(p("Turn left -30 degrees"), "Turn right 30.0 degrees");
        assert_eq!(p("Move forward -0.2 meters"), "Move backward 0.20 meters");
        assert_eq!(p("Rise up -0.1 meters"), "Lower down 0.10 meters");
    }

    #[test]
    fn sla_shaped_errors_name_their_span() {
        let e = parse("Move forward 0.5 meters; Turn left some degrees").unwrap_err();
        assert_eq!(e.kind, ParseErrorKind::UnreadableMagnitude);
        assert_eq!(e.span, 25..47);
        assert_eq!(e.fragment, "Turn left some degrees");
        assert!(e.to_string().contains("25..47"), "{e}");
        assert_eq!(kind("Turn left"), ParseErrorKind::MissingMagnitude);
        assert_eq!(
            kind("Turn left at the corner"),
            ParseErrorKind::UnreadableMagnitude
        );
        assert_eq!(
            kind("Turn left 30 degrees to face the door"),
            ParseErrorKind::TrailingText("to face the door".into())
        );
        assert_eq!(
            kind("Turn left 3 meters"),
            ParseErrorKind::WrongUnit {
                unit: "meters".into(),
                expected: "degrees"
            }
        );
        assert_eq!(
            kind("Move forward 3 degrees"),
            ParseErrorKind::WrongUnit {
                unit: "degrees".into(),
                expected: "meters"
            }
        );
        assert_eq!(
            kind("Look left 10 degrees"),
            ParseErrorKind::UnsupportedDirection("left".into())
        );
    }

    #[test]
    fn limits_and_non_finite() {
        assert_eq!(kind("Turn left inf degrees"), ParseErrorKind::NonFinite);
        assert_eq!(kind("Turn left NaN degrees"), ParseErrorKind::NonFinite);
        assert_eq!(kind("Turn left 1e400 degrees"), ParseErrorKind::NonFinite);
        assert!(matches!(
            kind("Turn left 361 degrees"),
            ParseErrorKind::OutOfRange { .. }
        ));
        assert!(matches!(
            kind("Move forward 5.01 meters"),
            ParseErrorKind::OutOfRange { .. }
        ));
        assert_eq!(p("Turn left 360 degrees"), "Turn left 360.0 degrees");
        let opts = ParseOptions {
            max_meters: 10.0,
            ..ParseOptions::default()
        };
        assert_eq!(
            print(&parse_with("Move forward 8 m", &opts).unwrap()),
            "Move forward 8.00 meters"
        );
    }

    #[test]
    fn nlas_are_routed() {
        let a = parse("Ask \u{201c}Where is the bathroom?\u{201d}").unwrap();
        let Action::Speech(s) = &a[0] else {
            panic!("{a:?}")
        };
        assert_eq!(s.verb(), "ask");
        assert_eq!(s.utterance(), "Where is the bathroom?");
        assert_eq!(s.text(), "Ask \"Where is the bathroom?\"");
        let a = parse("Speak 'How you doing?'").unwrap();
        let Action::Speech(s) = &a[0] else {
            panic!("{a:?}")
        };
        assert_eq!(s.utterance(), "How you doing?");
        let a = parse("Ask the man where the kitchen is").unwrap();
        let Action::Speech(s) = &a[0] else {
            panic!("{a:?}")
        };
        assert_eq!(s.utterance(), "the man where the kitchen is");
        let a = parse("Say hi to the boy").unwrap();
        assert!(matches!(&a[0], Action::Interaction(i) if i.preset() == "say_hi"));
        let a = parse("Turn on the washing machine").unwrap();
        assert!(
            matches!(&a[0], Action::Manipulation(m) if m.text() == "Turn on the washing machine")
        );
        assert_eq!(parse("stop").unwrap(), vec![Action::Stop]);
        assert_eq!(kind("Ask"), ParseErrorKind::EmptyUtterance);
        assert_eq!(kind("\u{fffd}\u{fffd}\u{fffd}"), ParseErrorKind::NotText);
        assert_eq!(kind("Pick up the \u{fffd}"), ParseErrorKind::NotText);
        assert_eq!(kind("42 !!"), ParseErrorKind::NotText);
        assert_eq!(
            kind("拿起杯子"),
            ParseErrorKind::Unrecognized,
            "the keyword table is English"
        );
        assert_eq!(kind("Ask \"\""), ParseErrorKind::EmptyUtterance);
    }

    #[test]
    fn unterminated_quote_is_an_error() {
        let e = parse("Ask \"Where is the").unwrap_err();
        assert_eq!(e.kind, ParseErrorKind::UnterminatedQuote);
        assert_eq!(e.span, 4..17);
    }

    #[test]
    fn regression_comma_before_and_then_sliced_past_the_segment() {
        // Found by proptest: a `, ` candidate overlapping ` and then ` panicked on slicing.
        // (The multi-byte sign is no command at all now: only the span matters.)
        let e = parse("\u{ffe0}x, and then ").unwrap_err();
        assert_eq!(e.kind, ParseErrorKind::Unrecognized);
        assert_eq!(e.fragment, "\u{ffe0}x");
        assert_eq!(kind("\u{ffe0}, and then "), ParseErrorKind::NotText);
    }

    #[test]
    fn regression_overlapping_soft_separators_sliced_backwards() {
        // Found by cargo-fuzz: `, ` then ` and ` sharing a space sliced 19..18.
        assert_eq!(
            p("Pick up the cup, and ask aasA"),
            "Pick up the cup; ask aasA"
        );
        assert_eq!(p("Grab it #, and ask him"), "Grab it #; ask him");
    }

    #[test]
    fn motion_synonyms_are_canonical_motions() {
        assert_eq!(p("Rotate left 30 degrees"), "Turn left 30.0 degrees");
        assert_eq!(p("spin right 90 deg"), "Turn right 90.0 degrees");
        assert_eq!(p("Walk forward 2 meters"), "Move forward 2.00 meters");
        assert_eq!(p("Go straight 1 m"), "Move forward 1.00 meters");
        assert_eq!(p("go ahead 1 m"), "Move forward 1.00 meters");
        assert_eq!(p("Step back 0.3 m"), "Move backward 0.30 meters");
        assert_eq!(p("Step left 0.3 m"), "Left sidewalk 0.30 meters");
        assert_eq!(p("Side-step right 0.2 m"), "Right sidewalk 0.20 meters");
        assert_eq!(p("side step left 0.2 m"), "Left sidewalk 0.20 meters");
        assert_eq!(p("Sidestep left 0.2 m"), "Left sidewalk 0.20 meters");
        assert_eq!(p("Left strafe 0.2 m"), "Left sidewalk 0.20 meters");
        assert_eq!(p("Look downward 10 degrees"), "Look down 10.0 degrees");
        assert_eq!(p("Rise 0.1 m"), "Rise up 0.10 meters");
        assert_eq!(p("Lower 8 cm"), "Lower down 0.08 meters");
        assert_eq!(p("Crouch down 0.1 m"), "Lower down 0.10 meters");
        assert_eq!(p("Stand up 0.1 m"), "Rise up 0.10 meters");
    }

    #[test]
    fn a_motion_without_a_direction_is_an_error() {
        for s in [
            "Turn 30 degrees",
            "Move 2 meters",
            "Rotate by 30 degrees",
            "Walk 2 m",
            "Look 10 degrees",
            "Strafe 0.3 m",
        ] {
            let e = parse(s).unwrap_err();
            assert_eq!(e.kind, ParseErrorKind::MissingDirection, "{s}");
            assert_eq!(e.fragment, s);
        }
    }

    #[test]
    fn text_of_no_kind_is_unrecognized_with_its_span() {
        let e = parse("Move forward 0.5 m; Error: CUDA out of memory").unwrap_err();
        assert_eq!(e.kind, ParseErrorKind::Unrecognized);
        assert_eq!(e.span, 20..45);
        assert_eq!(e.fragment, "Error: CUDA out of memory");
        for s in [
            "null",
            "I'm sorry, I cannot help with that.",
            "<html><body><h1>502 Bad Gateway</h1></body></html>",
            "{\"action\": \"Turn left 30 degrees\"}",
            "Traceback (most recent call last):",
            "Move to the door",
            "Turn around",
            "Go to the kitchen",
            "Look at the man",
            "Je vais tourner à gauche",
        ] {
            assert_eq!(kind(s), ParseErrorKind::Unrecognized, "{s}");
        }
    }

    #[test]
    fn markdown_quotes_and_invisibles_are_taken_off() {
        assert_eq!(p("**Turn left 30 degrees**"), "Turn left 30.0 degrees");
        assert_eq!(p("`Move forward 1 m`"), "Move forward 1.00 meters");
        assert_eq!(
            p("**Action:** Turn left 30 degrees; *Pick up the cup*"),
            "Turn left 30.0 degrees; Pick up the cup"
        );
        assert_eq!(p("\"Turn left 30 degrees\""), "Turn left 30.0 degrees");
        assert_eq!(
            p("Turn left 30 degrees; \u{201c}Pick up the cup\u{201d}"),
            "Turn left 30.0 degrees; Pick up the cup"
        );
        assert_eq!(p("\u{feff}Turn left 30 degrees"), "Turn left 30.0 degrees");
        assert_eq!(p("Turn\u{200b} left 30 degrees"), "Turn left 30.0 degrees");
        assert_eq!(p("\u{ff34}urn left 30\u{ba}"), "Turn left 30.0 degrees");
        assert_eq!(
            p("```\nTurn left 30 degrees\n```"),
            "Turn left 30.0 degrees"
        );
    }

    #[test]
    fn spans_point_into_the_original_after_normalising() {
        let text = "\u{feff}**Turn left 20 degrees**; Pick up the cup";
        let parsed = parse_spanned(text, &ParseOptions::default()).unwrap();
        assert_eq!(&text[parsed[0].span.clone()], "Turn left 20 degrees");
        assert_eq!(&text[parsed[1].span.clone()], "Pick up the cup");
        let e = parse("\u{feff}Turn left some degrees").unwrap_err();
        assert_eq!(e.fragment, "Turn left some degrees");
        assert_eq!(e.span, 3..25);
    }

    #[test]
    fn confusable_letters_are_not_read_as_latin() {
        assert_eq!(
            kind("\u{422}urn left 30 degrees"),
            ParseErrorKind::Unrecognized
        );
        assert_eq!(
            kind("Turn l\u{435}ft 30 degrees"),
            ParseErrorKind::Unrecognized
        );
        assert_eq!(kind("Pick up the \u{441}up"), ParseErrorKind::Unrecognized);
        assert!(
            parse("Ask \"Привет, как дела?\"").is_ok(),
            "other scripts in speech"
        );
    }

    #[test]
    fn control_characters_are_not_text() {
        assert_eq!(kind("Pick up the \u{1b}[31mcup"), ParseErrorKind::NotText);
        let e = parse("Pick up the \u{1b}]0;pwned\u{7}").unwrap_err();
        assert!(!e.to_string().contains('\u{1b}'), "{e}");
    }

    #[test]
    fn regression_quotes_around_a_phrase_do_not_hide_its_separators() {
        // Found by the round-trip property in CI: `"Say hi to the boy; "` was one
        // interaction whose text ended in `;`, and its printed form parsed to another.
        let a = parse("Stop and no action; \"Say hi to the boy; \"").unwrap();
        assert_eq!(crate::print(&a), "Stop and no action; Say hi to the boy");
        let a = parse("Stop and no action; \"Say hi to the boy; Wave to the man\"").unwrap();
        assert_eq!(a.len(), 3, "{a:?}");
        assert_eq!(a[2].to_string(), "Wave to the man");
        // as the same phrases bare, and as quotes around the whole answer
        let bare = parse("Stop and no action; Say hi to the boy; Wave to the man").unwrap();
        assert_eq!(a, bare);
        let spans: Vec<_> = parse_spanned(
            "Stop; \"Say hi to the boy; Wave to the man\"",
            &ParseOptions::default(),
        )
        .unwrap()
        .into_iter()
        .map(|p| p.span)
        .collect();
        assert_eq!(spans, [0..4, 7..24, 26..41], "spans point into the input");
        // a separator in quotes inside a phrase still never splits
        let a = parse("Stop; Ask \"Left; or right?\"").unwrap();
        assert_eq!(a.len(), 2);
        assert_eq!(a[1].to_string(), "Ask \"Left; or right?\"");
        // an error inside the quotes names its own phrase
        let e = parse("Stop; \"Say hi to the boy; Fly away\"").unwrap_err();
        assert_eq!(e.fragment, "Fly away");
        assert_eq!(e.span, 26..34);
    }

    #[test]
    fn regression_trailing_text_with_controls_is_escaped_in_the_message() {
        // Found by cargo-fuzz: the trailing text of an SLA was printed raw.
        let e = parse("go\u{c}left\u{c}6.[gwater \u{0}\u{10}").unwrap_err();
        assert!(matches!(e.kind, ParseErrorKind::TrailingText(_)), "{e}");
        let shown = e.to_string();
        assert!(
            !shown.chars().any(|c| c.is_control() && c != '\t'),
            "{shown:?}"
        );
    }

    #[test]
    fn long_output_is_refused_before_parsing() {
        let text = "Move forward 5 meters; ".repeat(20_000);
        let e = parse(&text).unwrap_err();
        assert!(
            matches!(e.kind, ParseErrorKind::TooLong { limit: 65536, .. }),
            "{e}"
        );
        assert!(e.to_string().len() < 400, "{e}");
    }

    #[test]
    fn regression_a_printed_manipulation_with_a_lone_star_parses_back() {
        // Found by cargo-fuzz: `give** *` kept its `*` on the first pass only.
        let text = "\n\n\ngive** *\ngi*ve ";
        let actions = parse(text).unwrap();
        assert_eq!(parse(&print(&actions)).unwrap(), actions);
    }

    #[test]
    fn empty_input_is_an_error() {
        assert_eq!(kind(""), ParseErrorKind::Empty);
        assert_eq!(kind("  ;\n ; "), ParseErrorKind::Empty);
        assert_eq!(kind("Next action:"), ParseErrorKind::Empty);
    }

    #[test]
    fn spans_point_into_the_input() {
        let text = "Next action: Turn left 20 degrees; Move forward 0.6 m.";
        let parsed = parse_spanned(text, &ParseOptions::default()).unwrap();
        assert_eq!(&text[parsed[0].span.clone()], "Turn left 20 degrees");
        assert_eq!(&text[parsed[1].span.clone()], "Move forward 0.6 m");
    }

    #[test]
    fn regression_look_alike_degree_signs_add_no_digit() {
        // NFKC makes the superscript zero a `0`: `30⁰` read 300 degrees.
        for sign in ["\u{2070}", "\u{ba}", "\u{2da}", "\u{2218}", "\u{b0}"] {
            assert_eq!(
                p(&format!("Turn left 30{sign}")),
                "Turn left 30.0 degrees",
                "{sign}"
            );
            assert_eq!(
                p(&format!("Turn right 9 {sign}")),
                "Turn right 9.0 degrees",
                "{sign}"
            );
        }
        // Read as the degree sign itself is (here: refused, not 100 degrees).
        assert_eq!(
            parse("Look up 10\u{2070} degrees").map_err(|e| e.kind),
            parse("Look up 10\u{b0} degrees").map_err(|e| e.kind)
        );
        // Other superscript and subscript digits never join a magnitude's digits.
        for glued in [
            "Move forward 2\u{b2} m",
            "Turn left 3\u{2074}\u{2075} degrees",
            "Turn left 1\u{2081}0 degrees",
        ] {
            assert!(
                parse(glued).is_err(),
                "{glued} parsed as {:?}",
                parse(glued)
            );
        }
        // Fullwidth digits are still digits.
        assert_eq!(
            p("Turn left \u{ff13}\u{ff10}\u{b0}"),
            "Turn left 30.0 degrees"
        );
        // In a natural action they are kept as written.
        assert_eq!(
            p("Pick up the H\u{2082}O bottle"),
            "Pick up the H\u{2082}O bottle"
        );
    }

    #[test]
    fn regression_a_run_of_separators_is_refused_not_weighed_for_ever() {
        // `, x` repeated: exactly one `, ` separator each.
        let at_limit = format!("Pick up a{}", ", x".repeat(MAX_SOFT_SEPARATORS));
        assert!(
            parse(&at_limit).is_ok(),
            "{:?}",
            parse(&at_limit).map_err(|e| e.kind)
        );
        let past = format!("Pick up a{}", ", x".repeat(MAX_SOFT_SEPARATORS + 1));
        assert_eq!(
            kind(&past),
            ParseErrorKind::TooManySeparators {
                limit: MAX_SOFT_SEPARATORS
            }
        );
        let over = format!("Pick up a{}", " ,".repeat(30_000));
        assert_eq!(
            kind(&over),
            ParseErrorKind::TooManySeparators {
                limit: MAX_SOFT_SEPARATORS
            }
        );
        let e = parse(&over).unwrap_err();
        assert_eq!(e.span.start, 0, "the phrase's start");
        assert!(e.to_string().contains("separators"), "{e}");
        // Without separators a long tail of periods and spaces comes off at once.
        assert_eq!(
            p(&format!("Pick up the cup{}", " .".repeat(30_000))),
            "Pick up the cup"
        );
        // Many hard separators are many phrases, not a refusal.
        let many = "Stop; ".repeat(1000);
        assert_eq!(parse(&many).unwrap().len(), 1000);
    }
}

//! What models really emit, made plain before parsing: invisible characters
//! dropped, NFKC, Markdown emphasis and code spans removed, surrounding quotes
//! taken off. Every character of the result remembers where it came from, so
//! spans still point into the text the model wrote.
//!
//! - Dropped: the byte-order mark, zero-width spaces and joiners, soft hyphens,
//!   bidirectional controls, variation selectors and tag characters (they are
//!   invisible, and a motion behind one is still a motion).
//! - NFKC (Unicode compatibility composition): fullwidth `Ｔｕｒｎ` is `Turn`,
//!   `ﬁ` is `fi`. Composition is applied per base character and its combining
//!   marks, which is NFKC for everything but conjoining Hangul jamo. The
//!   masculine ordinal `º`, which models write for a degree sign, becomes `°`.
//! - Markdown: fence lines (```` ``` ````, `~~~`) go whole, backticks go, and
//!   runs of `*` or `_` that delimit emphasis go (`**Turn left 30 degrees**`);
//!   a `*` that starts a line before white space (a list marker) and a `_`
//!   inside a word (`say_hi`) stay. Normalising twice gives what normalising
//!   once gave.
//! - Quotes around the whole answer (`"Turn left 30 degrees"`) go; quotes
//!   inside it (`Ask "Where?"`) stay.
//!
//! Letters are never mapped across scripts: a Cyrillic `Т` stays Cyrillic, and
//! the parser refuses it.

use std::borrow::Cow;
use std::fmt::Write;
use std::ops::Range;

use unicode_normalization::UnicodeNormalization;
use unicode_normalization::char::canonical_combining_class;

/// Normalised text and the map back to the original.
pub(crate) struct Normalized<'a> {
    /// The text to parse.
    pub text: Cow<'a, str>,
    /// One entry per character of `text`: its byte offset there and the byte
    /// range of the original it came from. `None` when `text` is the original.
    pieces: Option<Vec<Piece>>,
    original_len: usize,
}

#[derive(Debug, Clone)]
struct Piece {
    at: usize,
    origin: Range<usize>,
}

impl Normalized<'_> {
    /// The byte range of the original text that `span` (into `text`) came from.
    pub fn original_span(&self, span: Range<usize>) -> Range<usize> {
        let Some(pieces) = &self.pieces else {
            return span;
        };
        let piece_at = |byte: usize| {
            let i = pieces.partition_point(|p| p.at <= byte);
            i.checked_sub(1).map(|i| &pieces[i])
        };
        if pieces.is_empty() || span.start >= self.text.len() {
            return self.original_len..self.original_len;
        }
        let start = piece_at(span.start).map_or(0, |p| p.origin.start);
        if span.end <= span.start {
            return start..start;
        }
        let end = piece_at(span.end - 1).map_or(self.original_len, |p| p.origin.end);
        start..end.max(start)
    }
}

/// Normalises model output (see the module doc).
pub(crate) fn normalize(original: &str) -> Normalized<'_> {
    if is_plain(original) {
        return Normalized {
            text: Cow::Borrowed(original),
            pieces: None,
            original_len: original.len(),
        };
    }
    let units = unicode_units(original);
    let units = strip_markdown(&units);
    let units = strip_wrapping_quotes(units);
    let mut text = String::with_capacity(original.len());
    let mut pieces = Vec::with_capacity(units.len());
    for (c, origin) in units {
        pieces.push(Piece {
            at: text.len(),
            origin,
        });
        text.push(c);
    }
    Normalized {
        text: Cow::Owned(text),
        pieces: Some(pieces),
        original_len: original.len(),
    }
}

/// Text that normalisation leaves as it is: ASCII without Markdown marks and
/// not wrapped in quotes.
fn is_plain(s: &str) -> bool {
    let t = s.trim();
    s.is_ascii()
        && !s.bytes().any(|b| matches!(b, b'*' | b'_' | b'`' | b'~'))
        && !(t.len() >= 2 && t.starts_with(['"', '\'']) && t.ends_with(['"', '\'']))
}

fn is_invisible(c: char) -> bool {
    matches!(c,
        '\u{00ad}' | '\u{034f}' | '\u{061c}' | '\u{115f}' | '\u{1160}' | '\u{17b4}' | '\u{17b5}'
        | '\u{180b}'..='\u{180f}' | '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}'
        | '\u{2060}'..='\u{2064}' | '\u{2066}'..='\u{206f}' | '\u{3164}' | '\u{fe00}'..='\u{fe0f}'
        | '\u{feff}' | '\u{ffa0}' | '\u{e0000}'..='\u{e007f}' | '\u{e0100}'..='\u{e01ef}')
}

/// Look-alikes of the degree sign: the ordinal `º`, superscript zero `⁰`, ring above `˚`
/// and ring operator `∘`. They become `°` before NFKC, which would make `30⁰` read `300`.
fn degree_sign(c: char) -> char {
    match c {
        '\u{ba}' | '\u{2070}' | '\u{2da}' | '\u{2218}' => '\u{b0}',
        c => c,
    }
}

/// Superscript and subscript digits and signs (`²`, `₃`, `⁺`) other than `⁰`: NFKC would
/// make them plain characters glued to what stands before them, `2²` reading `22`, so a
/// magnitude written with one would change. They stay as they are (and do not read as a
/// number).
fn keeps_its_form(c: char) -> bool {
    matches!(c, '\u{b2}' | '\u{b3}' | '\u{b9}' | '\u{2071}'..='\u{209f}')
}

/// Characters after dropping invisibles and NFKC, each with its origin.
fn unicode_units(original: &str) -> Vec<(char, Range<usize>)> {
    let mut out = Vec::with_capacity(original.len());
    let mut group = String::new();
    let mut group_start = 0;
    let flush = |group: &mut String, range: Range<usize>, out: &mut Vec<(char, Range<usize>)>| {
        for c in group.nfkc() {
            out.push((c, range.clone()));
        }
        group.clear();
    };
    for (i, c) in original.char_indices() {
        if is_invisible(c) {
            continue;
        }
        let c = degree_sign(c);
        if keeps_its_form(c) {
            if !group.is_empty() {
                flush(&mut group, group_start..i, &mut out);
            }
            out.push((c, i..i + c.len_utf8()));
            continue;
        }
        if canonical_combining_class(c) == 0 && !group.is_empty() {
            flush(&mut group, group_start..i, &mut out);
        }
        if group.is_empty() {
            group_start = i;
        }
        group.push(c);
    }
    if !group.is_empty() {
        flush(&mut group, group_start..original.len(), &mut out);
    }
    out
}

/// Drops fence lines, backticks and emphasis delimiters.
fn strip_markdown(units: &[(char, Range<usize>)]) -> Vec<(char, Range<usize>)> {
    let mut out = Vec::with_capacity(units.len());
    let mut line_start = true;
    let mut i = 0;
    while i < units.len() {
        let c = units[i].0;
        if line_start {
            // Skip a fence line up to (not including) its line break.
            let mut j = i;
            while j < units.len() && matches!(units[j].0, ' ' | '\t') {
                j += 1;
            }
            let fence = |m: char| (j..j + 3).all(|k| units.get(k).is_some_and(|u| u.0 == m));
            if fence('`') || fence('~') {
                while j < units.len() && !matches!(units[j].0, '\n' | '\r') {
                    j += 1;
                }
                i = j;
                line_start = false;
                continue;
            }
        }
        line_start = matches!(c, '\n' | '\r');
        if c == '`' {
            i += 1;
            continue;
        }
        if c == '*' || c == '_' {
            let mut j = i;
            while j < units.len() && units[j].0 == c {
                j += 1;
            }
            let prev = i.checked_sub(1).map(|k| units[k].0);
            let next = units.get(j).map(|u| u.0);
            let wordy = |x: Option<char>| x.is_some_and(char::is_alphanumeric);
            let keep = if c == '*' {
                // Only a list marker stays: first on its line (of what is kept) and
                // followed by white space. Judged on the output so far, so that
                // normalising twice changes nothing.
                let line_start = out
                    .iter()
                    .rev()
                    .take_while(|u: &&(char, Range<usize>)| !matches!(u.0, '\n' | '\r'))
                    .all(|u| u.0 == ' ' || u.0 == '\t');
                line_start && next.is_none_or(char::is_whitespace)
            } else {
                wordy(prev) && wordy(next)
            };
            if keep {
                out.extend_from_slice(&units[i..j]);
            }
            i = j;
            continue;
        }
        out.push(units[i].clone());
        i += 1;
    }
    out
}

/// Takes off one pair of quotes around the whole text, if the opening quote's
/// partner is the last character.
fn strip_wrapping_quotes(units: Vec<(char, Range<usize>)>) -> Vec<(char, Range<usize>)> {
    let first = units.iter().position(|u| !u.0.is_whitespace());
    let last = units.iter().rposition(|u| !u.0.is_whitespace());
    let (Some(a), Some(b)) = (first, last) else {
        return units;
    };
    let text: String = units[a..=b].iter().map(|u| u.0).collect();
    if wrapped_in_quotes(&text) {
        let mut units = units;
        units.remove(b);
        units.remove(a);
        return units;
    }
    units
}

/// Whether `text` is one quoted string: it opens with a quote and the first
/// quote that closes it is its last character.
pub(crate) fn wrapped_in_quotes(text: &str) -> bool {
    let mut chars = text.chars();
    let (Some(open), Some(close)) = (chars.next(), chars.next_back()) else {
        return false;
    };
    let double = |c: char| matches!(c, '"' | '\u{201c}' | '\u{201d}');
    let single = |c: char| matches!(c, '\'' | '\u{2018}' | '\u{2019}');
    if double(open) && double(close) {
        // The first double quote after the opening one must be the closing one.
        return chars.all(|c| !double(c));
    }
    // Apostrophes are common inside (`the man's cup`): only the ends count.
    single(open) && single(close)
}

/// The text with control characters (other than newline and tab) and
/// bidirectional overrides written as `\u{..}` escapes, so model text echoed to
/// a terminal cannot drive it (an ESC or OSC sequence in an answer).
pub fn escape_controls(text: &str) -> Cow<'_, str> {
    let needs = |c: char| {
        (c.is_control() && c != '\n' && c != '\t')
            || matches!(c, '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
    };
    if !text.chars().any(needs) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if needs(c) {
            // Writing to a String cannot fail.
            let _ = write!(out, "\\u{{{:x}}}", u32::from(c));
        } else {
            out.push(c);
        }
    }
    Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(s: &str) -> String {
        normalize(s).text.into_owned()
    }

    #[test]
    fn plain_text_is_borrowed() {
        let x = normalize("Turn left 30 degrees; Pick up the cup");
        assert!(matches!(x.text, Cow::Borrowed(_)));
        assert_eq!(x.original_span(5..9), 5..9);
    }

    #[test]
    fn invisibles_go_and_spans_map_back() {
        let s = "\u{feff}Turn\u{200b} left 30 degrees";
        let x = normalize(s);
        assert_eq!(x.text, "Turn left 30 degrees");
        let span = x.original_span(0..x.text.len());
        assert_eq!(&s[span], "Turn\u{200b} left 30 degrees");
    }

    #[test]
    fn nfkc_maps_fullwidth_and_ordinals() {
        assert_eq!(n("\u{ff34}urn left 30\u{ba}"), "Turn left 30\u{b0}");
        assert_eq!(n("e\u{301}"), "\u{e9}");
    }

    #[test]
    fn markdown_is_removed() {
        assert_eq!(n("**Turn left 30 degrees**"), "Turn left 30 degrees");
        assert_eq!(n("__Move forward 1 m__"), "Move forward 1 m");
        assert_eq!(n("`Move forward 1 m`"), "Move forward 1 m");
        assert_eq!(
            n("```text\nTurn left 30 degrees\n```"),
            "\nTurn left 30 degrees\n"
        );
        assert_eq!(n("* Turn left 5 degrees"), "* Turn left 5 degrees");
        assert_eq!(n("Say_hi *now*"), "Say_hi now");
        assert_eq!(n("2 * 3"), "2  3");
    }

    #[test]
    fn regression_normalising_twice_changes_nothing() {
        // Found by cargo-fuzz: a lone `*` kept mid-line was dropped on the second pass,
        // so a printed manipulation did not parse back to itself.
        for s in [
            "\n\n\ngive** *\ngi*ve ",
            "`* x",
            "*` x",
            "a_*_b",
            "x **\n* y",
            "give *; give",
        ] {
            let once = n(s);
            assert_eq!(n(&once), once, "{s:?}");
        }
    }

    #[test]
    fn wrapping_quotes_are_removed() {
        assert_eq!(n("\"Turn left 30 degrees\""), "Turn left 30 degrees");
        assert_eq!(n("  'Pick up the man's cup' "), "  Pick up the man's cup ");
        assert_eq!(n("Ask \"Where?\""), "Ask \"Where?\"");
        assert_eq!(n("\"Turn\"; Ask \"x\""), "\"Turn\"; Ask \"x\"");
    }

    #[test]
    fn cyrillic_is_not_latin() {
        assert_eq!(
            n("\u{422}urn left 30 degrees"),
            "\u{422}urn left 30 degrees"
        );
    }

    #[test]
    fn controls_are_escaped() {
        assert_eq!(
            escape_controls("a\u{1b}]0;x\u{7}b\n"),
            "a\\u{1b}]0;x\\u{7}b\n"
        );
        assert_eq!(escape_controls("\u{202e}abc"), "\\u{202e}abc");
        assert!(matches!(escape_controls("plain"), Cow::Borrowed(_)));
    }
}

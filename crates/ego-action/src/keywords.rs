//! Keyword routing of natural language actions, extendable from TOML.
//!
//! The paper routes NLAs by keyword triggers: speech keywords go to
//! text-to-speech, interaction keywords to preset motions, manipulation verbs
//! to the manipulation policy. The set is closed: a phrase that starts with no
//! keyword is not an action at all ([`crate::ParseErrorKind::Unrecognized`]).
//! The built-in table is `default_keywords.toml` beside this file (its verb
//! lists and their sources are there). A user file extends (or replaces) it:
//!
//! ```toml
//! # extend_defaults = true        # false: use only what this file lists
//! stop = ["halt"]                 # whole-phrase matches
//! manipulation = ["stir", "fold"] # verbs matched at the start of the phrase
//!
//! [[speech]]
//! keyword = "shout"               # matched at the start of the phrase
//! quoted = true                   # only when a quoted utterance follows
//!
//! [[preset]]
//! keyword = "high five"
//! preset = "high_five"
//! ```

use std::path::Path;
use std::sync::LazyLock;

use serde::Deserialize;

use crate::error::{Error, Result};

/// A speech trigger.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeechKeyword {
    /// Words the phrase starts with (case-insensitive), e.g. `ask`.
    pub keyword: String,
    /// The verb recorded in the action; defaults to the keyword's first word.
    #[serde(default)]
    pub verb: Option<String>,
    /// Match only when a quoted utterance follows (as for `say "..."`, so that
    /// `Say hi to the boy` stays a preset interaction).
    #[serde(default)]
    pub quoted: bool,
}

/// A preset-interaction trigger.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PresetKeyword {
    /// Words the phrase starts with (case-insensitive), e.g. `shake hands`.
    pub keyword: String,
    /// The preset's identifier, e.g. `shake_hands`.
    pub preset: String,
}

/// The keyword table that routes NLAs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeywordTable {
    stop: Vec<String>,
    speech: Vec<SpeechKeyword>,
    preset: Vec<PresetKeyword>,
    manipulation: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeywordFile {
    #[serde(default = "yes")]
    extend_defaults: bool,
    #[serde(default)]
    stop: Vec<String>,
    #[serde(default)]
    speech: Vec<SpeechKeyword>,
    #[serde(default)]
    preset: Vec<PresetKeyword>,
    #[serde(default)]
    manipulation: Vec<String>,
}

fn yes() -> bool {
    true
}

/// The built-in table's source.
const DEFAULT_TABLE: &str = include_str!("default_keywords.toml");

static DEFAULT: LazyLock<KeywordTable> = LazyLock::new(|| {
    let empty = KeywordTable {
        stop: Vec::new(),
        speech: Vec::new(),
        preset: Vec::new(),
        manipulation: Vec::new(),
    };
    // The file is part of this crate and a unit test parses it: this cannot fail at run time.
    #[allow(clippy::expect_used)]
    toml::from_str::<KeywordFile>(DEFAULT_TABLE)
        .map_err(|e| e.to_string())
        .and_then(|file| {
            empty
                .extended(file, Path::new("default_keywords.toml"))
                .map_err(|e| e.to_string())
        })
        .expect("the built-in keyword table is valid")
});

/// What a phrase was classified as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Class<'t> {
    Stop,
    /// Speech: the verb and the byte length of the matched keyword.
    Speech {
        verb: &'t str,
        keyword_len: usize,
    },
    Preset(&'t str),
    /// A manipulation, and the verb it starts with.
    Manipulation(&'t str),
    /// No keyword at the start: not an action.
    Unrecognized,
}

impl Default for KeywordTable {
    fn default() -> KeywordTable {
        DEFAULT.clone()
    }
}

impl KeywordTable {
    /// A table from TOML text; `origin` names the source in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<KeywordTable> {
        let file: KeywordFile = toml::from_str(text).map_err(|source| Error::KeywordFile {
            path: origin.to_path_buf(),
            source: Box::new(source),
        })?;
        let base = if file.extend_defaults {
            KeywordTable::default()
        } else {
            KeywordTable {
                stop: Vec::new(),
                speech: Vec::new(),
                preset: Vec::new(),
                manipulation: Vec::new(),
            }
        };
        base.extended(file, origin)
    }

    fn extended(mut self, file: KeywordFile, origin: &Path) -> Result<KeywordTable> {
        let invalid = |what: &str, value: &str| Error::InvalidKeyword {
            path: origin.to_path_buf(),
            message: format!("{what} {value:?} must hold at least one letter or digit"),
        };
        let word = |what: &str, s: &str| {
            let n = normalize(s);
            if n.is_empty() || !n.chars().any(char::is_alphanumeric) {
                Err(invalid(what, s))
            } else {
                Ok(n)
            }
        };
        for s in file.stop {
            self.stop.push(word("stop keyword", &s)?);
        }
        for mut s in file.speech {
            s.keyword = word("speech keyword", &s.keyword)?;
            self.speech.push(s);
        }
        for mut p in file.preset {
            p.keyword = word("preset keyword", &p.keyword)?;
            if p.preset.trim().is_empty() {
                return Err(invalid("preset id of", &p.keyword));
            }
            self.preset.push(p);
        }
        for m in file.manipulation {
            self.manipulation.push(word("manipulation verb", &m)?);
        }
        Ok(self)
    }

    /// A table from a TOML file.
    pub fn from_file(path: &Path) -> Result<KeywordTable> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        KeywordTable::from_toml_str(&text, path)
    }

    /// The whole-phrase stop keywords.
    pub fn stop_keywords(&self) -> &[String] {
        &self.stop
    }

    /// The speech triggers.
    pub fn speech_keywords(&self) -> &[SpeechKeyword] {
        &self.speech
    }

    /// The preset triggers.
    pub fn preset_keywords(&self) -> &[PresetKeyword] {
        &self.preset
    }

    /// The manipulation verbs (normalised: lowercase, single spaces).
    pub fn manipulation_verbs(&self) -> &[String] {
        &self.manipulation
    }

    /// Whether `phrase` starts with a stop, speech or preset trigger (used to
    /// decide where `, ` and ` and ` separate two actions; manipulation verbs
    /// are left out so that `Pick up the cup and place it on the desk` stays
    /// one command).
    pub(crate) fn starts_any(&self, phrase: &str) -> bool {
        // Only the phrase's start can match: normalise no more of it than the longest
        // keyword and the character after it (a phrase may be the rest of an answer).
        let longest = self
            .stop
            .iter()
            .map(String::len)
            .chain(self.speech.iter().map(|k| k.keyword.len()))
            .chain(self.preset.iter().map(|k| k.keyword.len()))
            .max()
            .unwrap_or(0);
        let n = normalize_prefix(phrase, longest + 1);
        self.stop.iter().any(|k| starts_with_word(&n, k))
            || self.speech.iter().any(|k| starts_with_word(&n, &k.keyword))
            || self.preset.iter().any(|k| starts_with_word(&n, &k.keyword))
    }

    /// Classifies an NLA phrase (already trimmed, not an SLA).
    pub(crate) fn classify(&self, phrase: &str) -> Class<'_> {
        let n = normalize(phrase);
        if self.stop.contains(&n) {
            return Class::Stop;
        }
        let mut best: Option<(usize, Class<'_>)> = None;
        for s in &self.speech {
            if starts_with_word(&n, &s.keyword) && (!s.quoted || has_quote(phrase)) {
                let len = s.keyword.len();
                if best.is_none_or(|(l, _)| len > l) {
                    let verb = s.verb.as_deref().unwrap_or_else(|| first_word(&s.keyword));
                    best = Some((
                        len,
                        Class::Speech {
                            verb,
                            keyword_len: len,
                        },
                    ));
                }
            }
        }
        for p in &self.preset {
            let len = p.keyword.len();
            if starts_with_word(&n, &p.keyword) && best.is_none_or(|(l, _)| len > l) {
                best = Some((len, Class::Preset(&p.preset)));
            }
        }
        for m in &self.manipulation {
            let len = m.len();
            if starts_with_word(&n, m) && best.is_none_or(|(l, _)| len > l) {
                best = Some((len, Class::Manipulation(m)));
            }
        }
        best.map_or(Class::Unrecognized, |(_, c)| c)
    }
}

/// ASCII-lowercased, white space collapsed to single spaces, trimmed.
pub(crate) fn normalize(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for w in s.split_whitespace() {
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(&w.to_ascii_lowercase());
    }
    out
}

/// [`normalize`] of the words of `s` up to the first that ends at or past `min_len`
/// bytes of the result: the same start as the whole.
fn normalize_prefix(s: &str, min_len: usize) -> String {
    let mut out = String::new();
    for w in s.split_whitespace() {
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(&w.to_ascii_lowercase());
        if out.len() >= min_len {
            break;
        }
    }
    out
}

fn starts_with_word(normalized: &str, keyword: &str) -> bool {
    normalized.starts_with(keyword)
        && normalized[keyword.len()..]
            .chars()
            .next()
            .is_none_or(|c| !c.is_alphanumeric())
        && !keyword.is_empty()
}

fn first_word(s: &str) -> &str {
    s.split(' ').next().unwrap_or(s)
}

pub(crate) fn is_quote(c: char) -> bool {
    matches!(c, '"' | '\u{201c}' | '\u{201d}')
}

fn has_quote(s: &str) -> bool {
    s.chars()
        .any(|c| is_quote(c) || matches!(c, '\'' | '\u{2018}' | '\u{2019}'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_routes() {
        let t = KeywordTable::default();
        assert_eq!(t.classify("Stop and no action"), Class::Stop);
        assert_eq!(t.classify("STOP"), Class::Stop);
        assert_eq!(t.classify("Stop the fan"), Class::Unrecognized);
        assert!(matches!(
            t.classify("Turn off the fan"),
            Class::Manipulation(_)
        ));
        assert_eq!(t.classify("Say hi to the boy"), Class::Preset("say_hi"));
        assert!(matches!(
            t.classify("Say \"hi\""),
            Class::Speech { verb: "say", .. }
        ));
        assert!(matches!(
            t.classify("Ask \"Where?\""),
            Class::Speech { verb: "ask", .. }
        ));
        assert_eq!(
            t.classify("Shake hands with the man"),
            Class::Preset("shake_hands")
        );
        assert_eq!(
            t.classify("Confirm with the woman in front of you"),
            Class::Preset("confirm")
        );
        assert_eq!(t.classify("Asking is fine"), Class::Unrecognized);
        assert!(matches!(
            t.classify("Pick up the cup"),
            Class::Manipulation(_)
        ));
        assert_eq!(
            t.classify("Pour from the bottle into the cup"),
            Class::Manipulation("pour")
        );
        assert_eq!(
            t.classify("Pick up the cup"),
            Class::Manipulation("pick up")
        );
        assert_eq!(t.classify("Shake head at the man"), Class::Preset("deny"));
        for junk in [
            "null",
            "Error: CUDA out of memory",
            "I'm sorry",
            "<html>",
            "Picking",
        ] {
            assert_eq!(t.classify(junk), Class::Unrecognized, "{junk}");
        }
    }

    #[test]
    fn the_built_in_table_parses_and_holds_the_papers_verbs() {
        let t = KeywordTable::default();
        for v in [
            "pick up", "grab", "grasp", "pull", "place", "open", "close", "wash", "pour",
            "turn on", "turn off", "point to", "drop", "put", "clean",
        ] {
            assert!(t.manipulation_verbs().iter().any(|m| m == v), "{v}");
        }
        for bad in ["move", "go", "walk", "turn", "stop", "rotate"] {
            assert!(!t.manipulation_verbs().iter().any(|m| m == bad), "{bad}");
        }
    }

    #[test]
    fn toml_extends_defaults() {
        let t = KeywordTable::from_toml_str(
            "stop = [\"halt\"]\n[[preset]]\nkeyword = \"High  Five\"\npreset = \"high_five\"\n",
            Path::new("k.toml"),
        )
        .unwrap();
        assert_eq!(t.classify("halt"), Class::Stop);
        assert_eq!(t.classify("High five the kid"), Class::Preset("high_five"));
        let t =
            KeywordTable::from_toml_str("manipulation = [\"Stir\"]", Path::new("k.toml")).unwrap();
        assert!(matches!(
            t.classify("stir the soup"),
            Class::Manipulation(_)
        ));
        assert!(matches!(
            t.classify("Pick up the cup"),
            Class::Manipulation(_)
        ));
        assert_eq!(t.classify("Wave to the man"), Class::Preset("wave"));
    }

    #[test]
    fn toml_can_replace_defaults() {
        let t = KeywordTable::from_toml_str(
            "extend_defaults = false\nstop = [\"halt\"]\n",
            Path::new("k.toml"),
        )
        .unwrap();
        assert_eq!(t.classify("Wave to the man"), Class::Unrecognized);
        assert_eq!(t.classify("stop"), Class::Unrecognized);
        assert_eq!(t.classify("halt"), Class::Stop);
    }

    #[test]
    fn toml_errors_name_the_file() {
        let e = KeywordTable::from_toml_str("stop = 3", Path::new("conf/k.toml")).unwrap_err();
        assert!(e.to_string().contains("conf/k.toml"), "{e}");
        let e = KeywordTable::from_toml_str("colour = 1", Path::new("k.toml")).unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
        let e = KeywordTable::from_toml_str("stop = [\"  \"]", Path::new("k.toml")).unwrap_err();
        assert!(e.to_string().contains("k.toml"), "{e}");
        let e = KeywordTable::from_toml_str("manipulation = [\"--\"]", Path::new("k.toml"))
            .unwrap_err();
        assert!(e.to_string().contains("manipulation verb"), "{e}");
    }
}

//! The action type: an SLA or one of the natural language actions.

use std::fmt;

use crate::motion::Motion;

/// The canonical text of the stop action.
pub const STOP_TEXT: &str = "Stop and no action";

/// One action the model can emit.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Action {
    /// A structured language action (turn, look, move, sidewalk, rise, lower).
    Motion(Motion),
    /// Speech: `Ask "Where is the bathroom?"`, `Speak "How you doing?"`.
    Speech(Speech),
    /// A preset interaction motion: `Say hi to the boy`, `Wave to the man`.
    Interaction(Interaction),
    /// Anything else, forwarded verbatim to a manipulation policy.
    Manipulation(Manipulation),
    /// `Stop and no action`: the task is done.
    Stop,
}

/// Where an action is executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Route {
    /// The walking policy, head and body height.
    Motion,
    /// Text-to-speech.
    Speech,
    /// A preset interaction motion.
    Preset,
    /// A manipulation policy (VLA).
    Manipulation,
    /// End of the task.
    Stop,
}

impl Route {
    /// The lowercase name used in JSON and logs.
    pub fn as_str(self) -> &'static str {
        match self {
            Route::Motion => "motion",
            Route::Speech => "speech",
            Route::Preset => "preset",
            Route::Manipulation => "manipulation",
            Route::Stop => "stop",
        }
    }
}

impl fmt::Display for Route {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A speech action: the verb that triggered it, the utterance to say, and the
/// action text as the model wrote it (quotes normalised to straight ones).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Speech {
    pub(crate) verb: String,
    pub(crate) utterance: String,
    pub(crate) text: String,
}

impl Speech {
    /// A speech action in canonical form: `Ask "Where is the bathroom?"` from
    /// verb `ask` and the utterance. Returns `None` if the utterance is empty or
    /// holds a double quote.
    pub fn new(verb: &str, utterance: &str) -> Option<Speech> {
        let utterance = utterance.trim();
        let verb = verb.trim().to_ascii_lowercase();
        if utterance.is_empty() || utterance.contains('"') || verb.is_empty() {
            return None;
        }
        let text = format!("{} \"{utterance}\"", capitalize(&verb));
        Some(Speech {
            verb,
            utterance: utterance.to_string(),
            text,
        })
    }

    /// The lowercase verb (`speak`, `ask`, `say`, `tell`, or a user keyword's).
    pub fn verb(&self) -> &str {
        &self.verb
    }

    /// What to say, without quotes.
    pub fn utterance(&self) -> &str {
        &self.utterance
    }

    /// The action text.
    pub fn text(&self) -> &str {
        &self.text
    }
}

/// A preset interaction: which preset (`say_hi`, `wave`, `shake_hands`,
/// `confirm`, `deny`, `nod`, or a user-defined one) and the action text.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Interaction {
    pub(crate) preset: String,
    pub(crate) text: String,
}

impl Interaction {
    /// The preset's identifier.
    pub fn preset(&self) -> &str {
        &self.preset
    }

    /// The action text, verbatim.
    pub fn text(&self) -> &str {
        &self.text
    }
}

/// A manipulation command, kept verbatim: `Pour from the bottle into the cup`,
/// with the keyword-table verb it starts with (`pour`).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Manipulation {
    pub(crate) verb: String,
    pub(crate) text: String,
}

impl Manipulation {
    /// The command text, verbatim.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The manipulation verb of the keyword table that the command starts
    /// with, lowercase (`pick up`, `turn on`, `pour`); empty for a command
    /// read from JSON that no built-in verb matches.
    pub fn verb(&self) -> &str {
        &self.verb
    }
}

impl Action {
    /// Where this action is executed.
    pub fn route(&self) -> Route {
        match self {
            Action::Motion(_) => Route::Motion,
            Action::Speech(_) => Route::Speech,
            Action::Interaction(_) => Route::Preset,
            Action::Manipulation(_) => Route::Manipulation,
            Action::Stop => Route::Stop,
        }
    }

    /// The motion, if this is an SLA.
    pub fn as_motion(&self) -> Option<Motion> {
        match self {
            Action::Motion(m) => Some(*m),
            _ => None,
        }
    }

    /// Whether this is a natural language action (anything but a motion).
    pub fn is_nla(&self) -> bool {
        !matches!(self, Action::Motion(_))
    }

    /// The canonical text of this action.
    pub fn text(&self) -> String {
        self.to_string()
    }
}

impl From<Motion> for Action {
    fn from(m: Motion) -> Action {
        Action::Motion(m)
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Action::Motion(m) => m.fmt(f),
            Action::Speech(s) => f.write_str(&s.text),
            Action::Interaction(i) => f.write_str(&i.text),
            Action::Manipulation(m) => f.write_str(&m.text),
            Action::Stop => f.write_str(STOP_TEXT),
        }
    }
}

/// The canonical text of a sequence of actions, joined by `; `.
pub fn print(actions: &[Action]) -> String {
    let mut out = String::new();
    for (i, a) in actions.iter().enumerate() {
        if i > 0 {
            out.push_str("; ");
        }
        out.push_str(&a.to_string());
    }
    out
}

pub(crate) fn capitalize(word: &str) -> String {
    let mut chars = word.chars();
    match chars.next() {
        Some(c) => c.to_uppercase().chain(chars).collect(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::MotionKind;

    #[test]
    fn speech_new_builds_canonical_text() {
        let s = Speech::new("ask", "Where is the bathroom?").unwrap();
        assert_eq!(s.text(), "Ask \"Where is the bathroom?\"");
        assert!(Speech::new("ask", "").is_none());
        assert!(Speech::new("ask", "a \"b\"").is_none());
    }

    #[test]
    fn print_joins_with_semicolons() {
        let actions = vec![
            Action::Motion(Motion::new(MotionKind::TurnLeft, 20.0).unwrap()),
            Action::Motion(Motion::new(MotionKind::MoveForward, 0.6).unwrap()),
            Action::Stop,
        ];
        assert_eq!(
            print(&actions),
            "Turn left 20.0 degrees; Move forward 0.60 meters; Stop and no action"
        );
    }
}

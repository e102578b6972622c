//! What natural language actions did to the world.

use serde::{Deserialize, Serialize};

/// The kind of effect an NLA had (or tried to have).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Pick up / grab / grasp / take an object.
    Pick,
    /// Place the held object on a surface.
    Place,
    /// Drop the held object.
    Drop,
    /// Open a door or container.
    Open,
    /// Close a door or container.
    Close,
    /// Switch something on.
    SwitchOn,
    /// Switch something off.
    SwitchOff,
    /// Point to something.
    Point,
    /// Say hi / wave to a person.
    Greet,
    /// Shake hands with a person.
    ShakeHands,
    /// Another preset gesture (confirm, deny, nod) towards a person.
    Gesture,
    /// Speak an utterance to a person.
    Speak,
    /// Ask a person something.
    Ask,
    /// A manipulation the simulator has no effect for.
    Other,
}

/// One NLA's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Simulation time, s.
    pub t: f64,
    /// The action text.
    pub action: String,
    /// What kind of effect.
    pub kind: EventKind,
    /// The object, fixture or person it resolved to (scene name).
    pub target: Option<String>,
    /// Whether it took effect.
    pub ok: bool,
    /// What happened, or why it failed.
    pub detail: String,
    /// The utterance of speech actions.
    pub utterance: Option<String>,
    /// Body pose when it ran: x, y (m), yaw (degrees).
    pub at: [f64; 3],
}

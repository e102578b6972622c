//! The budget of one decision: how much a single answer of the model may make
//! the body do before the agent asks again.
//!
//! One answer of `Move forward 5 meters` repeated 2000 times would otherwise
//! walk for hours. The executor cuts every decision to at most
//! [`DecisionBudget::max_actions`] actions, a total translation of
//! [`DecisionBudget::max_meters`] (forward, backward, sideways and height, as
//! the text states them, before the forward factor), a total rotation of
//! [`DecisionBudget::max_degrees`] (turns and head pitch) and
//! [`DecisionBudget::max_seconds`] of motion (each motion's duration at the
//! planner's speeds after the safety clamp; each motion's ramps from and to
//! rest add at most top speed / acceleration + 0.3 s to that). The motion that
//! crosses a limit is shortened to what is left (rounded down to the printed
//! resolution, dropped if nothing is left); everything after it is dropped.
//! The execution report says which limit cut the decision.

use ego_action::{Action, Motion};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Limits on one decision (defaults: 8 actions, 5 m, 360 degrees, 20 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DecisionBudget {
    /// Most actions executed from one answer (1..=64).
    pub max_actions: usize,
    /// Most metres of translation, summed over the answer's motions (0.01..=50).
    pub max_meters: f64,
    /// Most degrees of rotation, summed over turns and looks (0.1..=3600).
    pub max_degrees: f64,
    /// Most seconds of motion (0.1..=600).
    pub max_seconds: f64,
}

impl Default for DecisionBudget {
    fn default() -> DecisionBudget {
        DecisionBudget {
            max_actions: 8,
            max_meters: 5.0,
            max_degrees: 360.0,
            max_seconds: 20.0,
        }
    }
}

/// Which limit cut a decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BudgetLimit {
    /// [`DecisionBudget::max_actions`].
    Actions,
    /// [`DecisionBudget::max_meters`].
    Meters,
    /// [`DecisionBudget::max_degrees`].
    Degrees,
    /// [`DecisionBudget::max_seconds`].
    Seconds,
}

impl BudgetLimit {
    /// The option that sets this limit on the command line.
    pub fn flag(self) -> &'static str {
        match self {
            BudgetLimit::Actions => "--max-actions-per-decision",
            BudgetLimit::Meters => "--max-meters-per-decision",
            BudgetLimit::Degrees => "--max-degrees-per-decision",
            BudgetLimit::Seconds => "--max-seconds-per-decision",
        }
    }
}

/// How a decision was cut to its budget (recorded in `steps.jsonl` as
/// `"truncated"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truncation {
    /// The limit that cut it.
    pub limit: BudgetLimit,
    /// Actions executed (the shortened one included).
    pub kept: usize,
    /// Actions of the answer not executed.
    pub dropped: usize,
    /// The canonical text of the motion that was shortened to fit, as the
    /// model wrote it (its executed form is the last kept action).
    pub shortened: Option<String>,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "cut by {} after {} actions",
            self.limit.flag(),
            self.kept
        )?;
        if self.dropped > 0 {
            write!(f, ", {} dropped", self.dropped)?;
        }
        if let Some(s) = &self.shortened {
            write!(f, ", `{s}` shortened")?;
        }
        Ok(())
    }
}

/// A decision within its budget.
#[derive(Debug, Clone, PartialEq)]
pub struct Budgeted {
    /// The actions to execute.
    pub actions: Vec<Action>,
    /// Set when the answer was cut.
    pub truncation: Option<Truncation>,
}

impl DecisionBudget {
    /// Checks every limit against its range.
    pub fn validate(&self) -> Result<()> {
        if !(1..=64).contains(&self.max_actions) {
            return Err(Error::OutOfRange {
                field: "max_actions_per_decision",
                value: self.max_actions as f64,
                min: 1.0,
                max: 64.0,
            });
        }
        for (field, value, min, max) in [
            ("max_meters_per_decision", self.max_meters, 0.01, 50.0),
            ("max_degrees_per_decision", self.max_degrees, 0.1, 3600.0),
            ("max_seconds_per_decision", self.max_seconds, 0.1, 600.0),
        ] {
            crate::error::check_range(field, value, min, max)?;
        }
        Ok(())
    }

    /// `actions` cut to this budget; `seconds` gives the motion time of one
    /// motion (at most a linear function of its magnitude).
    pub fn apply(&self, actions: &[Action], seconds: impl Fn(Motion) -> f64) -> Budgeted {
        let mut kept = Vec::with_capacity(actions.len().min(self.max_actions));
        let (mut meters, mut degrees, mut secs) = (0.0, 0.0, 0.0);
        let mut truncation = None;
        for (i, action) in actions.iter().enumerate() {
            let cut = |limit, kept: usize, shortened| {
                Some(Truncation {
                    limit,
                    kept,
                    dropped: actions.len() - kept,
                    shortened,
                })
            };
            if kept.len() == self.max_actions {
                truncation = cut(BudgetLimit::Actions, i, None);
                break;
            }
            let Action::Motion(m) = action else {
                kept.push(action.clone());
                continue;
            };
            let magnitude = m.magnitude();
            let (used, limit, which) = if m.axis().is_angular() {
                (&mut degrees, self.max_degrees, BudgetLimit::Degrees)
            } else {
                (&mut meters, self.max_meters, BudgetLimit::Meters)
            };
            let duration = seconds(*m).max(0.0);
            let by_amount = if magnitude > 0.0 {
                (limit - *used) / magnitude
            } else {
                f64::INFINITY
            };
            let by_time = if duration > 0.0 {
                (self.max_seconds - secs) / duration
            } else {
                f64::INFINITY
            };
            let scale = by_amount.min(by_time);
            if scale >= 1.0 {
                *used += magnitude;
                secs += duration;
                kept.push(action.clone());
                continue;
            }
            let which = if by_amount <= by_time {
                which
            } else {
                BudgetLimit::Seconds
            };
            let shortened = shorten(*m, scale.max(0.0));
            let note = shortened.map(|_| action.to_string());
            if let Some(s) = shortened {
                kept.push(Action::Motion(s));
            }
            truncation = cut(which, kept.len(), note);
            break;
        }
        Budgeted {
            actions: kept,
            truncation,
        }
    }
}

/// `m` scaled by `scale` < 1, rounded down to the printed resolution; `None`
/// when nothing is left.
fn shorten(m: Motion, scale: f64) -> Option<Motion> {
    let steps_per_unit = if m.axis().is_angular() { 10.0 } else { 100.0 };
    let steps = (m.magnitude() * scale * steps_per_unit + 1e-9).floor();
    if steps < 1.0 {
        return None;
    }
    Motion::new(m.kind(), steps / steps_per_unit)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apply(text: &str, budget: DecisionBudget) -> Budgeted {
        // One second per metre or per 10 degrees.
        budget.apply(&ego_action::parse(text).unwrap(), |m| {
            if m.axis().is_angular() {
                m.magnitude() / 10.0
            } else {
                m.magnitude()
            }
        })
    }

    fn texts(b: &Budgeted) -> String {
        ego_action::print(&b.actions)
    }

    #[test]
    fn a_decision_within_budget_is_untouched() {
        let b = apply(
            "Turn left 30 degrees; Move forward 2 m; Pick up the cup",
            DecisionBudget::default(),
        );
        assert!(b.truncation.is_none());
        assert_eq!(b.actions.len(), 3);
    }

    #[test]
    fn the_action_count_is_capped() {
        let text = vec!["Ask \"hi?\""; 20].join("; ");
        let b = apply(&text, DecisionBudget::default());
        assert_eq!(b.actions.len(), 8);
        let t = b.truncation.unwrap();
        assert_eq!((t.limit, t.kept, t.dropped), (BudgetLimit::Actions, 8, 12));
    }

    #[test]
    fn the_crossing_motion_is_shortened_and_the_rest_dropped() {
        let b = apply(
            "Move forward 3 m; Move forward 3 m; Say hi to the man",
            DecisionBudget {
                max_seconds: 100.0,
                ..DecisionBudget::default()
            },
        );
        assert_eq!(
            texts(&b),
            "Move forward 3.00 meters; Move forward 2.00 meters"
        );
        let t = b.truncation.unwrap();
        assert_eq!(t.limit, BudgetLimit::Meters);
        assert_eq!((t.kept, t.dropped), (2, 1));
        assert_eq!(t.shortened.as_deref(), Some("Move forward 3.00 meters"));
    }

    #[test]
    fn rotation_and_time_are_capped() {
        let b = apply(
            "Turn left 300 degrees; Turn right 100 degrees",
            DecisionBudget {
                max_seconds: 100.0,
                ..DecisionBudget::default()
            },
        );
        assert_eq!(
            texts(&b),
            "Turn left 300.0 degrees; Turn right 60.0 degrees"
        );
        assert_eq!(b.truncation.unwrap().limit, BudgetLimit::Degrees);
        let b = apply(
            "Move forward 4 m; Turn left 100 degrees",
            DecisionBudget {
                max_seconds: 6.0,
                ..DecisionBudget::default()
            },
        );
        assert_eq!(
            texts(&b),
            "Move forward 4.00 meters; Turn left 20.0 degrees"
        );
        assert_eq!(b.truncation.unwrap().limit, BudgetLimit::Seconds);
    }

    #[test]
    fn nothing_left_drops_the_motion() {
        let b = apply(
            "Move forward 5 m; Move forward 1 m",
            DecisionBudget::default(),
        );
        assert_eq!(texts(&b), "Move forward 5.00 meters");
        let t = b.truncation.unwrap();
        assert_eq!((t.kept, t.dropped, t.shortened), (1, 1, None));
    }

    #[test]
    fn limits_are_range_checked() {
        for bad in [
            DecisionBudget {
                max_actions: 0,
                ..DecisionBudget::default()
            },
            DecisionBudget {
                max_meters: f64::NAN,
                ..DecisionBudget::default()
            },
            DecisionBudget {
                max_seconds: 1e9,
                ..DecisionBudget::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert!(DecisionBudget::default().validate().is_ok());
    }
}

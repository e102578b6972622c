//! Property tests: the parser never panics, `print(parse(x))` is a fixed
//! point, and `parse(print(a)) == a` for arbitrary actions.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use ego_action::{Action, Motion, MotionKind, parse, print};
use proptest::prelude::*;

/// Pieces that real model output is made of, so random strings hit the
/// interesting paths (heads, numbers, units, quotes, separators).
fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("Turn left ".to_string()),
        Just("turn RIGHT ".to_string()),
        Just("Look up ".to_string()),
        Just("Look down ".to_string()),
        Just("Move forward ".to_string()),
        Just("Move backward ".to_string()),
        Just("Left sidewalk ".to_string()),
        Just("Right sidewalk ".to_string()),
        Just("Rise up ".to_string()),
        Just("Lower down ".to_string()),
        Just("Stop and no action".to_string()),
        Just("stop".to_string()),
        Just("Say hi to the boy".to_string()),
        Just("Ask ".to_string()),
        Just("Speak ".to_string()),
        Just("Pick up the cup".to_string()),
        Just("Next action: ".to_string()),
        Just("The next action is ".to_string()),
        Just("; ".to_string()),
        Just(", ".to_string()),
        Just(" and ".to_string()),
        Just(" and then ".to_string()),
        Just("\n".to_string()),
        Just("\"".to_string()),
        Just("\u{201c}".to_string()),
        Just("\u{201d}".to_string()),
        Just("'".to_string()),
        Just(".".to_string()),
        Just("-".to_string()),
        Just("*".to_string()),
        Just("**".to_string()),
        Just("_".to_string()),
        Just("`".to_string()),
        Just("\u{feff}".to_string()),
        Just("\u{200b}".to_string()),
        Just("give".to_string()),
        Just("1. ".to_string()),
        Just("degrees".to_string()),
        Just("deg".to_string()),
        Just("\u{b0}".to_string()),
        Just("meters".to_string()),
        Just("m".to_string()),
        Just("cm".to_string()),
        Just("inf".to_string()),
        Just("NaN".to_string()),
        Just("e".to_string()),
        (-1000.0f64..1000.0).prop_map(|v| format!("{v}")),
        (0u32..4000).prop_map(|v| format!("{}", f64::from(v) / 10.0)),
        "[a-zA-Z ]{0,8}",
        "\\PC{0,3}",
    ]
}

fn messy_text() -> impl Strategy<Value = String> {
    prop::collection::vec(fragment(), 0..12).prop_map(|v| v.concat())
}

fn motion() -> impl Strategy<Value = Action> {
    (0usize..10, 0u32..3600).prop_map(|(k, steps)| {
        let kind = MotionKind::ALL[k];
        let magnitude = if kind.axis().is_angular() {
            f64::from(steps) / 10.0
        } else {
            f64::from(steps % 501) / 100.0
        };
        Action::Motion(Motion::new(kind, magnitude).unwrap())
    })
}

/// NLAs made by parsing phrases, kept when they parse to exactly one NLA.
fn nla() -> impl Strategy<Value = Option<Action>> {
    let verb = prop_oneof![
        Just("Pick up"),
        Just("Place"),
        Just("Open"),
        Just("Turn on"),
        Just("Pour from"),
        Just("Say hi to"),
        Just("Wave to"),
        Just("Shake hands with"),
        Just("Nod to"),
        Just("Ask"),
        Just("Speak"),
        Just("Tell"),
        Just("Say"),
        Just("Point to"),
        Just("Stop"),
    ];
    let object = "[a-zA-Z0-9 ,?!'-]{0,20}";
    let quoted = prop::bool::ANY;
    (verb, object, quoted).prop_map(|(v, o, q)| {
        let phrase = if q {
            format!("{v} \"{o}\"")
        } else {
            format!("{v} {o}")
        };
        match parse(&phrase) {
            Ok(mut a) if a.len() == 1 && a[0].is_nla() => a.pop(),
            _ => None,
        }
    })
}

fn action() -> impl Strategy<Value = Action> {
    prop_oneof![motion(), nla().prop_filter_map("not a single NLA", |a| a)]
}

proptest! {
    // 2000 cases by default; PROPTEST_CASES raises it for a longer hunt.
    #![proptest_config(ProptestConfig { cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000), ..ProptestConfig::default() })]

    #[test]
    fn parsing_arbitrary_strings_never_panics(s in "\\PC{0,64}") {
        let _ = parse(&s);
    }

    #[test]
    fn parsing_messy_output_never_panics(s in messy_text()) {
        let _ = parse(&s);
    }

    #[test]
    fn print_of_parse_is_a_fixed_point(s in messy_text()) {
        if let Ok(actions) = parse(&s) {
            let printed = print(&actions);
            let again = parse(&printed).map_err(|e| TestCaseError::fail(format!("{printed:?}: {e}")))?;
            prop_assert_eq!(&again, &actions, "printed: {:?}", printed);
            prop_assert_eq!(print(&again), printed);
        }
    }

    #[test]
    fn parse_of_print_is_identity(actions in prop::collection::vec(action(), 1..6)) {
        let printed = print(&actions);
        let parsed = parse(&printed).map_err(|e| TestCaseError::fail(format!("{printed:?}: {e}")))?;
        prop_assert_eq!(parsed, actions, "printed: {:?}", printed);
    }

    #[test]
    fn json_round_trips(actions in prop::collection::vec(action(), 1..6)) {
        for a in &actions {
            let j = serde_json::to_string(a).unwrap();
            let back: Action = serde_json::from_str(&j).map_err(|e| TestCaseError::fail(format!("{j}: {e}")))?;
            prop_assert_eq!(&back, a);
        }
    }
}

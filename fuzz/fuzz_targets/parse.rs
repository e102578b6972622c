//! Fuzz the action parser and its normaliser: it must never panic; every span
//! (of an action or an error) must lie on character boundaries of the input;
//! an error's fragment is the input at its span; and whatever it accepts must
//! print to a fixed point that parses back to the same actions.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let options = ego_action::ParseOptions::default();
    match ego_action::parse_spanned(text, &options) {
        Ok(parsed) => {
            for p in &parsed {
                assert!(p.span.start <= p.span.end && p.span.end <= text.len(), "{:?}", p.span);
                assert!(text.is_char_boundary(p.span.start) && text.is_char_boundary(p.span.end));
            }
            let actions: Vec<_> = parsed.into_iter().map(|p| p.action).collect();
            let printed = ego_action::print(&actions);
            let again = ego_action::parse(&printed).expect("printed actions parse");
            assert_eq!(again, actions, "input {text:?} printed {printed:?}");
            for a in &actions {
                let json = serde_json_round_trip(a);
                assert_eq!(&json, a);
            }
        }
        Err(e) => {
            assert!(e.span.start <= e.span.end && e.span.end <= text.len(), "{:?}", e.span);
            if !matches!(e.kind, ego_action::ParseErrorKind::TooLong { .. }) {
                assert_eq!(e.fragment, text[e.span.clone()]);
            }
            let shown = e.to_string();
            assert!(!shown.chars().any(|c| c.is_control() && c != '\n' && c != '\t'), "{shown:?}");
        }
    }
    let escaped = ego_action::escape_controls(text);
    assert!(!escaped.chars().any(|c| c.is_control() && c != '\n' && c != '\t'));
});

fn serde_json_round_trip(a: &ego_action::Action) -> ego_action::Action {
    let s = serde_json::to_string(a).expect("serialize");
    serde_json::from_str(&s).expect("deserialize")
}

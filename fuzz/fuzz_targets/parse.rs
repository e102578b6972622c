//! Fuzz the action parser: it must never panic, and whatever it accepts must
//! print to a fixed point that parses back to the same actions.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(actions) = ego_action::parse(text) {
        let printed = ego_action::print(&actions);
        let again = ego_action::parse(&printed).expect("printed actions parse");
        assert_eq!(again, actions, "input {text:?} printed {printed:?}");
        for a in &actions {
            let json = serde_json_round_trip(a);
            assert_eq!(&json, a);
        }
    }
});

fn serde_json_round_trip(a: &ego_action::Action) -> ego_action::Action {
    let s = serde_json::to_string(a).expect("serialize");
    serde_json::from_str(&s).expect("deserialize")
}

//! Snapshot of every example action in the paper's appendix tables: the
//! skills table (`tab:skills`), the NLA examples (`tab:instruction_action_examples`)
//! and the human-interaction case table (`tab:case_nla`). Each line shows the
//! input, its canonical text and its JSON.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::fmt::Write;

use ego_action::parse;

/// Skills table, with each `a/b` alternative spelled out.
const SKILLS: [&str; 25] = [
    "Move forward 0.26 meters",
    "Move backward 0.26 meters",
    "Turn left 30.0 degrees",
    "Turn right 30.0 degrees",
    "Left sidewalk 0.40 meters",
    "Right sidewalk 0.40 meters",
    "Rise up 0.12 meters",
    "Lower down 0.08 meters",
    "Look up 10.0 degrees",
    "Look down 10.0 degrees",
    "Confirm with the woman in front of you",
    "Say hi to the boy",
    "Speak \u{201c}How you doing?\u{201d}",
    "Ask \u{201c}Where is the bathroom?\u{201d}",
    "Pick up the water bottle",
    "Pull the drawer",
    "Place the plate on the desk",
    "Open the door",
    "Close the door",
    "Wash hands",
    "Pour from the bottle into the cup",
    "Turn on the washing machine",
    "Turn off the lamp",
    "Point to the painting",
    "Drop the garbage",
];

/// Natural language actions of the instruction–action examples table.
const NLA_EXAMPLES: [&str; 10] = [
    "Say hi to the robot",
    "Stop and no action",
    "Stop and no action",
    "Ask \u{201c}do you know anything about humanoid robots\u{201d}",
    "Grab the toy bear",
    "Point to the window",
    "Pull out the red chair in the middle",
    "Put the towels",
    "Turn on the lamp",
    "Clean the mirror",
];

/// Predicted NLAs of the human-interaction case table.
const HRI_CASES: [&str; 8] = [
    "Ask \u{201c}How do you cook Kung Pao Chicken?\u{201d}",
    "Ask \u{201c}Could you please show me the way to the reception?\u{201d}",
    "Ask \u{201c}How is the working of the air conditioner?\u{201d}",
    "Ask \u{201c}Could you please check the news?\u{201d}",
    "Ask \u{201c}Do you know the news?\u{201d}",
    "Ask \u{201c}check the news\u{201d}",
    "Ask \u{201c}How is the progress of the data labeling?\u{201d}",
    "Ask \u{201c}Could you please give me the flowers?\u{201d}",
];

fn render(examples: &[&str]) -> String {
    let mut out = String::new();
    for e in examples {
        let actions = parse(e).unwrap_or_else(|err| panic!("{e:?}: {err}"));
        assert_eq!(actions.len(), 1, "{e:?} should be one action");
        let a = &actions[0];
        let json = serde_json::to_string(a).unwrap();
        writeln!(out, "{e}\n  => {a}\n  => {json}").unwrap();
    }
    out
}

#[test]
fn skills_table() {
    insta::assert_snapshot!(render(&SKILLS));
}

#[test]
fn instruction_action_examples() {
    insta::assert_snapshot!(render(&NLA_EXAMPLES));
}

#[test]
fn human_interaction_cases() {
    insta::assert_snapshot!(render(&HRI_CASES));
}

#[test]
fn paper_figure_decision() {
    // The paper's example decision: one SLA sequence then an NLA.
    let a = parse("Turn left 20.0 degrees; Move forward 0.60 meters; Grab the red apple").unwrap();
    insta::assert_snapshot!(render_seq(&a));
}

fn render_seq(actions: &[ego_action::Action]) -> String {
    let mut out = String::new();
    for a in actions {
        writeln!(out, "{a} [{}]", a.route()).unwrap();
    }
    out
}

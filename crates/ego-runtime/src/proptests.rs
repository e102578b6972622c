//! Property tests of the whole decision path below the policy: whatever the
//! model writes, only a parsed motion moves the body and only a recognised
//! skill runs; and no decision exceeds its budget.

use ego_action::{Action, KeywordTable, Motion, MotionKind, parse};
use proptest::prelude::*;

use crate::budget::DecisionBudget;
use crate::executor::{Drive, Executor, ExecutorConfig};
use crate::planner::Planner;
use crate::testkit::{RecordingBody, RecordingSkills};
use crate::traits::Body;

/// Pieces of real and hostile model output.
fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("Turn left ".to_string()),
        Just("Rotate right ".to_string()),
        Just("Walk forward ".to_string()),
        Just("Move ".to_string()),
        Just("Move forward ".to_string()),
        Just("Strafe left ".to_string()),
        Just("Look down ".to_string()),
        Just("Rise ".to_string()),
        Just("Pick up the cup".to_string()),
        Just("Turn on the lamp".to_string()),
        Just("Say hi to the boy".to_string()),
        Just("Ask ".to_string()),
        Just("Stop and no action".to_string()),
        Just("Error: CUDA out of memory".to_string()),
        Just("I'm sorry".to_string()),
        Just("null".to_string()),
        Just("<html>".to_string()),
        Just("**".to_string()),
        Just("`".to_string()),
        Just("\u{feff}".to_string()),
        Just("\u{200b}".to_string()),
        Just("\u{422}".to_string()),
        Just("\u{1b}[2J".to_string()),
        Just("; ".to_string()),
        Just(", ".to_string()),
        Just(" and ".to_string()),
        Just("\n".to_string()),
        Just("\"".to_string()),
        Just("degrees".to_string()),
        Just("meters".to_string()),
        (-20.0f64..20.0).prop_map(|v| format!("{v:.2} ")),
        "[a-zA-Z ]{0,8}",
        "\\PC{0,3}",
    ]
}

fn messy_text() -> impl Strategy<Value = String> {
    prop::collection::vec(fragment(), 0..10).prop_map(|v| v.concat())
}

fn starts_with_words(text: &str, keyword: &str) -> bool {
    let n = text
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_ascii_lowercase();
    n.starts_with(keyword)
        && n[keyword.len()..]
            .chars()
            .next()
            .is_none_or(|c| !c.is_alphanumeric())
}

fn run(
    actions: &[Action],
    config: ExecutorConfig,
) -> (RecordingBody, RecordingSkills, crate::ExecutionReport) {
    let mut body = RecordingBody::default();
    let mut skills = RecordingSkills::default();
    let mut ex = Executor::new(config).unwrap();
    let watchdog = ex.watchdog(body.stop_handle());
    let report = ex
        .execute(
            actions,
            &mut Drive {
                body: &mut body,
                skills: &mut skills,
                watchdog: &watchdog,
            },
        )
        .unwrap();
    (body, skills, report)
}

fn is_moving(s: &crate::Segment) -> bool {
    [s.vx, s.vy, s.wz, s.vz, s.pitch_rate]
        .iter()
        .any(|v| *v != 0.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn only_motions_move_and_only_recognised_skills_run(text in messy_text()) {
        let Ok(actions) = parse(&text) else {
            // Unparsed text is never executed: the agent stops the body (agent tests).
            return Ok(());
        };
        let table = KeywordTable::default();
        for a in &actions {
            match a {
                Action::Manipulation(m) => prop_assert!(
                    table.manipulation_verbs().iter().any(|v| starts_with_words(m.text(), v)),
                    "{text:?} gave manipulation {:?}", m.text()
                ),
                Action::Speech(s) => prop_assert!(
                    table.speech_keywords().iter().any(|k| starts_with_words(s.text(), &k.keyword)),
                    "{text:?} gave speech {:?}", s.text()
                ),
                Action::Interaction(i) => prop_assert!(
                    table.preset_keywords().iter().any(|k| k.preset == i.preset()),
                    "{text:?} gave preset {:?}", i.preset()
                ),
                Action::Motion(_) | Action::Stop => {}
            }
        }
        let (body, skills, report) = run(&actions, ExecutorConfig::default());
        let moved = body.commands.iter().any(is_moving);
        prop_assert!(!moved || report.executed.iter().any(|a| a.as_motion().is_some()),
            "{text:?} moved the body without a motion");
        let nlas = report.executed.iter().filter(|a| a.is_nla() && **a != Action::Stop).count();
        prop_assert!(skills.0.len() <= nlas, "{text:?}: {:?}", skills.0);
    }

    #[test]
    fn every_decision_stays_within_its_budget(
        picks in prop::collection::vec((0usize..12, 0.0f64..5.0), 0..40),
        max_actions in 1usize..12,
        max_meters in 0.05f64..8.0,
        max_degrees in 1.0f64..400.0,
        max_seconds in 0.5f64..30.0,
    ) {
        let actions: Vec<Action> = picks.iter().map(|&(k, amount)| match k {
            10 => parse("Pick up the cup").unwrap().remove(0),
            11 => parse("Ask \"where?\"").unwrap().remove(0),
            k => {
                let kind = MotionKind::ALL[k];
                let amount = if kind.axis().is_angular() { amount * 72.0 } else { amount };
                Action::Motion(Motion::new(kind, amount).unwrap())
            }
        }).collect();
        let budget = DecisionBudget { max_actions, max_meters, max_degrees, max_seconds };
        let config = ExecutorConfig { budget, final_nla_stops: false, ..ExecutorConfig::default() };
        let (body, _, report) = run(&actions, config);
        let executed = &report.executed;
        prop_assert!(executed.len() <= max_actions);
        let motions: Vec<Motion> = executed.iter().filter_map(Action::as_motion).collect();
        let meters: f64 = motions.iter().filter(|m| !m.axis().is_angular()).map(|m| m.magnitude()).sum();
        let degrees: f64 = motions.iter().filter(|m| m.axis().is_angular()).map(|m| m.magnitude()).sum();
        prop_assert!(meters <= max_meters + 1e-9, "{meters} m > {max_meters}");
        prop_assert!(degrees <= max_degrees + 1e-9, "{degrees} deg > {max_degrees}");
        let planner = Planner::new(config.planner).unwrap();
        let planned: f64 = planner.plan(executed).iter().map(|s| config.safety.clamp(s).duration).sum();
        prop_assert!(planned <= max_seconds + 1e-6, "{planned} s > {max_seconds}");
        // What the body did: the plan plus, per segment, its ramps (speed up
        // and down at the acceleration limits, one tick of rounding, one at rest).
        let l = config.safety;
        let ramps = (l.max_vx.max(l.max_vy) / l.max_accel).max(l.max_wz / l.max_yaw_accel)
            + 3.0 * l.max_command_s;
        let segments = planner.plan(executed).len();
        let commanded: f64 = body.commands.iter().map(|c| c.duration).sum();
        prop_assert!(commanded <= max_seconds + ramps * segments as f64 + 1e-6,
            "{commanded} s commanded for a budget of {max_seconds} s");
        let walked = body.odo.pose_in_odom.x.hypot(body.odo.pose_in_odom.y);
        prop_assert!(walked <= max_meters + 0.05, "walked {walked} m > {max_meters}");
        prop_assert_eq!(report.truncation.is_some(), executed.len() < actions.len()
            || executed.iter().zip(&actions).any(|(a, b)| a != b));
    }
}

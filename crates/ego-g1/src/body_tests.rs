use super::*;
use crate::api::{API_GET_FSM_ID, API_SET_FSM_ID, API_SET_VELOCITY};
use crate::head::NoHead;
use crate::rpc::{Recorder, Scripted};
use ego_runtime::ManualClock;

fn body(rec: &Recorder, clock: &ManualClock) -> G1Body {
    G1Body::new(
        Arc::new(rec.clone()),
        Arc::new(clock.clone()),
        Box::new(NoHead),
        BodyConfig::default(),
    )
    .unwrap()
}

fn seg(vx: f64, wz: f64, duration: f64) -> Segment {
    Segment {
        vx,
        wz,
        duration,
        ..Segment::default()
    }
}

fn durations(rec: &Recorder) -> Vec<f64> {
    rec.sent()
        .iter()
        .filter(|r| r.api_id == API_SET_VELOCITY)
        .map(|r| r.parameter["duration"].as_f64().unwrap())
        .collect()
}

#[test]
fn starts_disarmed_and_sends_nothing() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    let e = b.command(&seg(0.2, 0.0, 1.0)).unwrap_err();
    let e = ego_runtime::error_chain(&e);
    assert!(e.contains("disarmed"), "{e}");
    b.stop(&StopCause::PlanDone).unwrap();
    assert!(rec.sent().is_empty());
}

#[test]
fn a_segment_is_sliced_into_finite_set_velocity_requests() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.enable().unwrap();
    let out = b.command(&seg(0.3, 0.1, 0.35)).unwrap();
    assert!((out.executed_s - 0.35).abs() < 1e-9 && !out.preempted);
    assert!(
        (clock.now() - 0.35).abs() < 1e-9,
        "slices take real (clock) time"
    );
    let d = durations(&rec);
    assert_eq!(d.len(), 4);
    for (got, want) in d.iter().zip([0.3, 0.3, 0.3, 0.25]) {
        assert!((got - want).abs() < 1e-9, "{d:?}");
    }
    let v = &rec.sent()[1].parameter["velocity"];
    assert_eq!(v, &serde_json::json!([0.3, 0.0, 0.1]));
    b.stop(&StopCause::PlanDone).unwrap();
    let last = rec.sent().last().cloned().unwrap();
    assert_eq!(
        last.parameter,
        serde_json::json!({"velocity": [0.0, 0.0, 0.0], "duration": 1.0})
    );
    let odo = b.odometry().unwrap();
    assert!(odo.pose_in_odom.x > 0.1 && odo.pose_in_odom.yaw > 0.03);
}

#[test]
fn a_failed_rpc_stops_and_reports() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.enable().unwrap();
    rec.script([Scripted::Code(0), Scripted::Code(7302)]);
    let e = b.command(&seg(0.3, 0.0, 1.0)).unwrap_err();
    let e = ego_runtime::error_chain(&e);
    assert!(e.contains("7302"), "{e}");
    let sent = rec.sent();
    let last = sent.last().unwrap();
    assert_eq!(last.api_id, API_SET_VELOCITY);
    assert_eq!(
        last.parameter["velocity"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
    assert_eq!(durations(&rec).len(), 3, "two slices, then StopMove");
}

#[test]
fn a_silent_robot_is_a_stale_state() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.enable().unwrap();
    clock.advance(2.0);
    rec.script([Scripted::Silent]);
    let e = b.command(&seg(0.3, 0.0, 1.0)).unwrap_err();
    let e = ego_runtime::error_chain(&e);
    assert!(e.contains("stale robot state"), "{e}");
    assert_eq!(
        rec.sent().last().unwrap().parameter["velocity"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
}

#[test]
fn enable_refuses_a_robot_that_is_not_walking() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.emergency_stop().unwrap();
    assert_eq!(rec.sent()[0].api_id, API_SET_FSM_ID);
    assert_eq!(rec.sent()[0].parameter, serde_json::json!({"data": 1}));
    let e = b.enable().unwrap_err();
    assert!(e.to_string().contains("FSM mode 1"), "{e}");
    assert!(!b.is_armed());
    assert_eq!(rec.sent()[1].api_id, API_GET_FSM_ID);
}

#[test]
fn the_stop_handle_sends_stop_move_itself_and_preempts() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.enable().unwrap();
    let h = b.stop_handle();
    h.raise(StopCause::Requested("operator".into()));
    let out = b.command(&seg(0.3, 0.0, 1.0)).unwrap();
    assert!(out.preempted && out.executed_s < 1e-9);
    for _ in 0..200 {
        if rec.sent().len() >= 2 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let sent = rec.sent();
    assert_eq!(sent.len(), 2, "GetFsmId, then the handle's StopMove");
    assert_eq!(
        sent[1].parameter["velocity"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
}

#[test]
fn dropping_an_armed_body_disarms_it_with_stop_move() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.enable().unwrap();
    let before = rec.sent().len();
    drop(b);
    let sent = rec.sent();
    assert_eq!(sent.len(), before + 1, "one StopMove on drop");
    let last = &sent[sent.len() - 1];
    assert_eq!(last.api_id, API_SET_VELOCITY);
    assert_eq!(
        last.parameter["velocity"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    drop(body(&rec, &clock));
    assert!(
        rec.sent().is_empty(),
        "a disarmed body sends nothing on drop"
    );
}

#[test]
fn odometry_is_dead_reckoned_with_its_yaw_wrapped() {
    // Regression: the G1's odometry yaw grew without bound over turns.
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock);
    b.enable().unwrap();
    // 0.3 rad/s for 25 s: 7.5 rad, more than a full turn.
    b.command(&seg(0.0, 0.3, 25.0)).unwrap();
    let yaw = b.odometry().unwrap().pose_in_odom.yaw;
    assert!(
        yaw > -std::f64::consts::PI && yaw <= std::f64::consts::PI,
        "{yaw}"
    );
    assert!((yaw - ego_runtime::wrap_angle(7.5)).abs() < 1e-6, "{yaw}");
}

#[test]
fn walking_modes_are_configurable_and_never_a_resting_one() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    // A robot in walk-run mode (801) is refused by default and accepted when asked for.
    rec.call(&Loco::default().set_fsm(801), 1.0).unwrap();
    let mut b = body(&rec, &clock);
    let e = ego_runtime::error_chain(&b.enable().unwrap_err());
    assert!(e.contains("801"), "{e}");
    let config = BodyConfig {
        walking_fsm: vec![500, 501, 801],
        ..BodyConfig::default()
    };
    let mut b = G1Body::new(
        Arc::new(rec.clone()),
        Arc::new(clock.clone()),
        Box::new(NoHead),
        config,
    )
    .unwrap();
    b.enable().unwrap();
    b.command(&seg(0.2, 0.0, 0.2)).unwrap();
    for bad in [vec![], vec![500, 1], vec![0], vec![4, 801], vec![-5]] {
        let config = BodyConfig {
            walking_fsm: bad.clone(),
            ..BodyConfig::default()
        };
        let e = G1Body::new(
            Arc::new(rec.clone()),
            Arc::new(clock.clone()),
            Box::new(NoHead),
            config,
        )
        .err()
        .unwrap_or_else(|| panic!("{bad:?} accepted"));
        assert!(e.to_string().contains("walking"), "{bad:?}: {e}");
    }
}

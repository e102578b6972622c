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

/// A posture that reports what `f(now)` says, fresh at every call.
struct FnPosture<F>(F);

impl<F: FnMut(f64) -> Option<f64> + Send> Posture for FnPosture<F> {
    fn latest(&mut self, now: f64) -> Option<Tilt> {
        (self.0)(now).map(|deg| Tilt { deg, at: now })
    }
    fn source(&self) -> &'static str {
        "test IMU"
    }
}

/// A posture whose readings stop coming at t = 0.2 s.
struct Frozen(Option<Tilt>);

impl Posture for Frozen {
    fn latest(&mut self, now: f64) -> Option<Tilt> {
        if now <= 0.2 {
            self.0 = Some(Tilt { deg: 2.0, at: now });
        }
        self.0
    }
    fn source(&self) -> &'static str {
        "rt/lowstate"
    }
}

fn with_posture(
    rec: &Recorder,
    clock: &ManualClock,
    f: impl FnMut(f64) -> Option<f64> + Send + 'static,
) -> G1Body {
    body(rec, clock).with_posture(Box::new(FnPosture(f)))
}

fn last_velocity(rec: &Recorder) -> serde_json::Value {
    rec.sent().last().unwrap().parameter["velocity"].clone()
}

#[test]
fn a_body_that_tips_over_mid_slice_stops_and_disarms() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    // Upright (3°) for the first quarter second, then 31° from upright.
    let mut b = with_posture(&rec, &clock, |now| {
        Some(if now < 0.25 { 3.0 } else { 31.0 })
    });
    b.enable().unwrap();
    let e = b.command(&seg(0.4, 0.0, 1.0)).unwrap_err();
    let e = ego_runtime::error_chain(&e);
    assert!(
        e.contains("leans 31.0° from upright (limit 25.0°, test IMU)"),
        "{e}"
    );
    assert_eq!(
        last_velocity(&rec),
        serde_json::json!([0.0, 0.0, 0.0]),
        "StopMove"
    );
    assert!(
        (0.25..0.27).contains(&clock.now()),
        "stopped at the next poll, not at the slice's end: {}",
        clock.now()
    );
    assert!(!b.is_armed());
    // The executor's stop after the failure: a StopMove whose reply is awaited; one the
    // robot refuses is sent again at the next stop, then no more once confirmed.
    let before = rec.sent().len();
    rec.script([Scripted::Code(7302)]);
    assert!(
        b.stop(&StopCause::PlanDone).is_err(),
        "a refused StopMove is an error"
    );
    b.stop(&StopCause::PlanDone).unwrap();
    assert_eq!(
        rec.sent().len(),
        before + 2,
        "sent again after it was refused"
    );
    assert_eq!(last_velocity(&rec), serde_json::json!([0.0, 0.0, 0.0]));
    b.stop(&StopCause::PlanDone).unwrap();
    assert_eq!(rec.sent().len(), before + 2, "at rest: nothing more");
    let again = b.command(&seg(0.4, 0.0, 1.0)).unwrap_err();
    assert!(ego_runtime::error_chain(&again).contains("disarmed"));
    assert!((b.odometry().unwrap().tilt_deg.unwrap() - 31.0).abs() < 1e-9);
}

#[test]
fn a_tilted_body_is_not_enabled_and_sends_nothing() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = with_posture(&rec, &clock, |_| Some(26.0));
    let e = b.enable().unwrap_err().to_string();
    assert!(e.contains("leans 26.0° from upright (limit 25.0°"), "{e}");
    assert!(!b.is_armed());
    assert!(durations(&rec).is_empty(), "nothing walked");
    let e = b.command(&seg(0.0, 0.3, 0.5)).unwrap_err();
    assert!(ego_runtime::error_chain(&e).contains("disarmed"));
    assert_eq!(b.odometry().unwrap().tilt_deg, Some(26.0));
}

#[test]
fn a_missing_or_old_posture_stops_motion() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = with_posture(&rec, &clock, |_| None);
    let e = b.enable().unwrap_err().to_string();
    assert!(
        e.contains("stale body posture on test IMU: no IMU reading yet"),
        "{e}"
    );
    let e = b.wait_for_posture(0.5).unwrap_err().to_string();
    assert!(e.contains("no IMU reading within 0.5 s"), "{e}");
    assert!(!b.is_armed() && durations(&rec).is_empty());

    // A reading that stops coming at t = 0.2 s: the slice after it is refused.
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut b = body(&rec, &clock).with_posture(Box::new(Frozen(None)));
    b.enable().unwrap();
    let e = b.command(&seg(0.3, 0.0, 2.0)).unwrap_err();
    let e = ego_runtime::error_chain(&e);
    assert!(
        e.contains("stale body posture on rt/lowstate: newest IMU reading 0.5"),
        "{e}"
    );
    assert_eq!(last_velocity(&rec), serde_json::json!([0.0, 0.0, 0.0]));
    assert!(b.is_armed(), "stale is not a fall: the body stays armed");
}

#[test]
fn tilt_limits_outside_0_to_90_degrees_are_refused() {
    for bad in [0.0, -5.0, 90.0, f64::NAN] {
        let config = BodyConfig {
            max_tilt_deg: bad,
            ..BodyConfig::default()
        };
        let e = G1Body::new(
            Arc::new(Recorder::new()),
            Arc::new(ManualClock::new()),
            Box::new(NoHead),
            config,
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("max_tilt_deg"), "{bad}: {e}");
    }
}

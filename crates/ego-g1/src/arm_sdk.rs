//! The G1's arms and Dex3-1 hands over DDS: GR00T's action chunks executed
//! through arm_sdk (`rt/arm_sdk`, blended with the walking controller by a
//! weight) and the hands' command topics, with the body and hand states read
//! back from `rt/lowstate` and `rt/dex3/<side>/state` or `rt/lf/dex3/<side>/state`
//! (whichever the robot publishes; the newest sample of the two).
//!
//! A streaming thread publishes at [`ArmConfig::command_hz`] while the arms are
//! engaged, as Unitree's examples and teleoperation code do, so the arms are
//! held between chunks while GR00T thinks. Each tick moves the commanded joints
//! toward the current targets under a speed limit, clamps them into the joint
//! limits, and checks that the body state is fresh and the arms follow; a
//! stale state or an arm lagging its command is a fault: the targets freeze
//! and the weight ramps to 0, handing the arms back to the walking controller.
//! The weight also ramps (never jumps) when engaging and releasing.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use rustdds::no_key::{DataReader, DataWriter};
use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, DomainParticipant, QosPolicies, TopicKind,
};

use crate::arm::ArmHand;
use crate::dds::{dds_err, qos};
use crate::error::{Error, Result};
use crate::gr00t::ActionChunk;
use crate::hg::{
    ARM_SDK_TOPIC, HAND_CMD_TYPE, HAND_STATE_TYPE, HandCmd, HandState, LOW_CMD_TYPE,
    LOW_STATE_TOPIC, LOW_STATE_TYPE, LowCmd, LowState, MotorCmd, Side,
};
use crate::joints::{
    ARM_JOINTS, ARM_SDK_WEIGHT, HAND_MOTORS, WAIST, arm_limits, arm_motors, clamped, dex3_mode,
    hand_limits, rate_limited,
};
use ego_runtime::{Clock, StopHandle};

/// How the arm driver moves the arms and hands.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmConfig {
    /// Commands per second on `rt/arm_sdk` and the hand topics.
    pub command_hz: f64,
    /// Rows of an action chunk per second (the rate the policy's data was recorded at).
    pub action_hz: f64,
    /// Rows executed from each chunk before asking for the next one (at most its 16).
    pub steps_per_chunk: usize,
    /// Fastest an arm joint's command moves, rad/s.
    pub arm_max_speed: f64,
    /// Fastest a hand joint's command moves, rad/s.
    pub hand_max_speed: f64,
    /// Arm (and held waist) position gain; unitree_sdk2's arm_sdk examples use 60.
    pub arm_kp: f64,
    /// Arm velocity gain (examples: 1.5).
    pub arm_kd: f64,
    /// Hand position gain (Unitree's teleoperation: 1.5).
    pub hand_kp: f64,
    /// Hand velocity gain (0.2).
    pub hand_kd: f64,
    /// Seconds for the weight to ramp 0 → 1.
    pub engage_s: f64,
    /// Seconds for the weight to ramp 1 → 0.
    pub release_s: f64,
    /// Oldest usable body or hand state, seconds.
    pub max_state_age_s: f64,
    /// Largest allowed gap between an arm joint's command and its position
    /// once engaged, rad; more is a fault (a collision or a blocked arm).
    pub max_tracking_error: f64,
}

impl Default for ArmConfig {
    fn default() -> ArmConfig {
        ArmConfig {
            command_hz: 100.0,
            action_hz: 30.0,
            steps_per_chunk: 16,
            arm_max_speed: 1.5,
            hand_max_speed: 6.0,
            arm_kp: 60.0,
            arm_kd: 1.5,
            hand_kp: 1.5,
            hand_kd: 0.2,
            engage_s: 1.0,
            release_s: 2.0,
            max_state_age_s: 0.25,
            max_tracking_error: 0.6,
        }
    }
}

impl ArmConfig {
    fn check(&self) -> Result<()> {
        let positive = [
            ("command_hz", self.command_hz, 1000.0),
            ("action_hz", self.action_hz, 200.0),
            ("arm_max_speed", self.arm_max_speed, 10.0),
            ("hand_max_speed", self.hand_max_speed, 20.0),
            ("arm_kp", self.arm_kp, 300.0),
            ("hand_kp", self.hand_kp, 20.0),
            ("engage_s", self.engage_s, 10.0),
            ("release_s", self.release_s, 10.0),
            ("max_state_age_s", self.max_state_age_s, 2.0),
            ("max_tracking_error", self.max_tracking_error, 3.0),
        ];
        for (field, v, cap) in positive {
            if !(v.is_finite() && v > 0.0 && v <= cap) {
                return Err(Error::Config {
                    field,
                    message: format!("{v} must be in (0, {cap}]"),
                });
            }
        }
        for (field, v) in [("arm_kd", self.arm_kd), ("hand_kd", self.hand_kd)] {
            if !(v.is_finite() && (0.0..=20.0).contains(&v)) {
                return Err(Error::Config {
                    field,
                    message: format!("{v} must be in [0, 20]"),
                });
            }
        }
        if !(1..=64).contains(&self.steps_per_chunk) {
            return Err(Error::Config {
                field: "steps_per_chunk",
                message: format!("{} must be in 1..=64", self.steps_per_chunk),
            });
        }
        Ok(())
    }
}

/// Joint targets: per arm 7 body joints, per hand 7 motors, left first.
#[derive(Debug, Clone, PartialEq, Default)]
struct Targets {
    arms: [Vec<f64>; 2],
    hands: [Vec<f64>; 2],
}

/// What the streaming thread and the caller share.
#[derive(Default)]
struct Shared {
    low: Option<(f64, LowState)>,
    /// Each hand's newest state: when it came, on which of [`Side::state_topics`], and it.
    hands: [Option<(f64, usize, HandState)>; 2],
    /// Where the joints should go.
    target: Targets,
    /// What was last sent.
    command: Targets,
    waist: [f64; 3],
    weight: f64,
    weight_target: f64,
    fault: Option<String>,
    /// The thread ends once the weight is back at 0.
    quit: bool,
}

impl Shared {
    fn engaged(&self) -> bool {
        self.weight > 0.0 || self.weight_target > 0.0
    }

    /// Body state no older than `max_age`, or why not.
    fn fresh_low(&self, now: f64, max_age: f64) -> std::result::Result<&LowState, String> {
        match &self.low {
            None => Err(format!("no body state on {LOW_STATE_TOPIC} yet")),
            Some((t, _)) if now - t > max_age => Err(format!(
                "body state on {LOW_STATE_TOPIC} is {:.3} s old (limit {max_age:.3} s)",
                now - t
            )),
            Some((_, s)) => Ok(s),
        }
    }

    fn fresh_hand(
        &self,
        side: Side,
        now: f64,
        max_age: f64,
    ) -> std::result::Result<&HandState, String> {
        // Every tick asks: the topic names are built only for an error.
        let topics = || side.state_topics();
        match &self.hands[side as usize] {
            None => {
                let [a, b] = topics();
                Err(format!("no hand state on {a} or {b} yet"))
            }
            Some((t, k, _)) if now - t > max_age => Err(format!(
                "hand state on {} is {:.3} s old (limit {max_age:.3} s)",
                topics()[*k],
                now - t
            )),
            Some((_, k, s)) if s.motor_state.len() < HAND_MOTORS => Err(format!(
                "hand state on {} has {} motors, expected {HAND_MOTORS}",
                topics()[*k],
                s.motor_state.len()
            )),
            Some((_, _, s)) => Ok(s),
        }
    }

    /// The measured joints in [`Targets`]' layout, if all states are fresh.
    fn measured(&self, now: f64, max_age: f64) -> std::result::Result<(Targets, [f64; 3]), String> {
        let low = self.fresh_low(now, max_age)?;
        let q = |i: usize| f64::from(low.motor_state[i].q);
        let arms = Side::BOTH.map(|s| arm_motors(s).iter().map(|&i| q(i)).collect());
        let mut hands: [Vec<f64>; 2] = Default::default();
        for side in Side::BOTH {
            let h = self.fresh_hand(side, now, max_age)?;
            hands[side as usize] = h.motor_state[..HAND_MOTORS]
                .iter()
                .map(|m| f64::from(m.q))
                .collect();
        }
        let waist = WAIST.map(q);
        plausible_reading(&arms, &hands, &waist)?;
        Ok((Targets { arms, hands }, waist))
    }
}

/// How far past its URDF limit a measured arm or hand joint may read before the
/// reading is taken for a fault (encoders settle a little past a hard stop).
const READING_MARGIN_RAD: f64 = 0.25;

/// Refuses a state whose joint positions no G1 can have: not finite, an arm or hand
/// joint more than [`READING_MARGIN_RAD`] past its limit, a waist joint past ±π.
/// The state becomes the hold command at engagement and the tracking reference
/// after: a NaN there would pass every later check (a comparison with NaN is false).
fn plausible_reading(
    arms: &[Vec<f64>; 2],
    hands: &[Vec<f64>; 2],
    waist: &[f64; 3],
) -> std::result::Result<(), String> {
    // Every tick reads: the joint's name is made only for a refusal.
    let check = |what: &dyn Fn() -> String, q: f64, (lo, hi): (f64, f64)| {
        let (lo, hi) = (lo - READING_MARGIN_RAD, hi + READING_MARGIN_RAD);
        if q.is_finite() && (lo..=hi).contains(&q) {
            Ok(())
        } else {
            Err(format!(
                "implausible joint state: {} reads {q} rad (a reading is taken in [{lo:.4}, {hi:.4}])",
                what()
            ))
        }
    };
    for side in Side::BOTH {
        let name = side.name();
        for ((q, joint), limits) in (arms[side as usize].iter())
            .zip(ARM_JOINTS)
            .zip(arm_limits(side))
        {
            check(&|| format!("{name} {joint}"), *q, limits)?;
        }
        for (k, (q, limits)) in (hands[side as usize].iter())
            .zip(hand_limits(side))
            .enumerate()
        {
            check(&|| format!("{name} hand motor {k}"), *q, limits)?;
        }
    }
    let pi = std::f64::consts::PI;
    for (q, joint) in waist.iter().zip(["waist yaw", "waist roll", "waist pitch"]) {
        // ±π, less the margin `check` adds: no body joint turns further.
        let within_pi = (-pi + READING_MARGIN_RAD, pi - READING_MARGIN_RAD);
        check(&|| joint.to_string(), *q, within_pi)?;
    }
    Ok(())
}

type LowWriter = DataWriter<LowCmd, CDRSerializerAdapter<LowCmd>>;
type HandWriter = DataWriter<HandCmd, CDRSerializerAdapter<HandCmd>>;
type LowReader = DataReader<LowState, CDRDeserializerAdapter<LowState>>;
type HandReader = DataReader<HandState, CDRDeserializerAdapter<HandState>>;

struct Endpoints {
    // Kept alive: dropping the last handle on the participant ends its event loop.
    _participant: DomainParticipant,
    arm_sdk: LowWriter,
    hand_cmd: [HandWriter; 2],
    low_state: LowReader,
    /// Per hand, a reader on each of [`Side::state_topics`].
    hand_state: [[HandReader; 2]; 2],
    /// Per hand and topic, whether a sample was seen (logged once).
    hand_seen: [[bool; 2]; 2],
}

fn two<T>(v: Vec<T>, what: &str) -> Result<[T; 2]> {
    <[T; 2]>::try_from(v).map_err(|_| Error::Config {
        field: "hands",
        message: format!("expected two {what}"),
    })
}

/// Commands: reliable (matching reliable and best-effort readers), the newest
/// only, a write blocking at most 5 ms; states: best-effort.
fn stream_qos(reliable: bool) -> QosPolicies {
    qos(reliable, 5, if reliable { 1 } else { 10 })
}

impl Endpoints {
    fn new(participant: &DomainParticipant) -> Result<Endpoints> {
        let publisher = participant
            .create_publisher(&stream_qos(true))
            .map_err(|e| dds_err("publisher", "-", e))?;
        let subscriber = participant
            .create_subscriber(&stream_qos(false))
            .map_err(|e| dds_err("subscriber", "-", e))?;
        let topic = |name: &str, ty: &str, reliable: bool| {
            participant
                .create_topic(
                    name.into(),
                    ty.into(),
                    &stream_qos(reliable),
                    TopicKind::NoKey,
                )
                .map_err(|e| dds_err("topic", name, e))
        };
        let t = topic(ARM_SDK_TOPIC, LOW_CMD_TYPE, true)?;
        let arm_sdk = publisher
            .create_datawriter_no_key_cdr::<LowCmd>(&t, Some(stream_qos(true)))
            .map_err(|e| dds_err("writer", ARM_SDK_TOPIC, e))?;
        let t = topic(LOW_STATE_TOPIC, LOW_STATE_TYPE, false)?;
        let low_state = subscriber
            .create_datareader_no_key_cdr::<LowState>(&t, Some(stream_qos(false)))
            .map_err(|e| dds_err("reader", LOW_STATE_TOPIC, e))?;
        let mut hand_cmd = Vec::new();
        let mut hand_state = Vec::new();
        for side in Side::BOTH {
            let c = side.cmd_topic();
            let t = topic(&c, HAND_CMD_TYPE, true)?;
            hand_cmd.push(
                publisher
                    .create_datawriter_no_key_cdr::<HandCmd>(&t, Some(stream_qos(true)))
                    .map_err(|e| dds_err("writer", &c, e))?,
            );
            let mut readers = Vec::new();
            for s in side.state_topics() {
                let t = topic(&s, HAND_STATE_TYPE, false)?;
                readers.push(
                    subscriber
                        .create_datareader_no_key_cdr::<HandState>(&t, Some(stream_qos(false)))
                        .map_err(|e| dds_err("reader", &s, e))?,
                );
            }
            hand_state.push(two(readers, "hand state readers")?);
        }
        Ok(Endpoints {
            _participant: participant.clone(),
            arm_sdk,
            hand_cmd: two(hand_cmd, "hand writers")?,
            low_state,
            hand_state: two(hand_state, "hand readers")?,
            hand_seen: [[false; 2]; 2],
        })
    }

    /// Takes every sample waiting and keeps the newest, stamped `now`.
    fn drain(&mut self, shared: &mut Shared, now: f64) {
        while let Ok(Some(s)) = self.low_state.take_next_sample() {
            shared.low = Some((now, s.into_value()));
        }
        for side in Side::BOTH {
            for (k, reader) in self.hand_state[side as usize].iter_mut().enumerate() {
                while let Ok(Some(s)) = reader.take_next_sample() {
                    shared.hands[side as usize] = Some((now, k, s.into_value()));
                    let seen = &mut self.hand_seen[side as usize][k];
                    if !*seen {
                        *seen = true;
                        tracing::info!("{} hand state on {}", side.name(), side.state_topics()[k]);
                    }
                }
            }
        }
    }
}

/// The G1's arms and Dex3-1 hands as GR00T's [`ArmHand`].
pub struct G1ArmHand {
    shared: Arc<Mutex<Shared>>,
    clock: Arc<dyn Clock>,
    config: ArmConfig,
    thread: Option<JoinHandle<()>>,
    stopped: Arc<AtomicBool>,
}

fn lock(shared: &Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    shared.lock().unwrap_or_else(PoisonError::into_inner)
}

fn arm_err(message: impl Into<String>) -> Error {
    Error::Arm {
        message: message.into(),
    }
}

impl G1ArmHand {
    /// Opens the arm and hand topics on `participant` and starts reading the
    /// states. Nothing is sent until the first chunk is executed. `clock`
    /// must be a wall clock: a thread streams the commands in real time.
    pub fn new(
        participant: &DomainParticipant,
        config: ArmConfig,
        clock: Arc<dyn Clock>,
    ) -> Result<G1ArmHand> {
        config.check()?;
        let endpoints = Endpoints::new(participant)?;
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stopped = Arc::new(AtomicBool::new(false));
        let thread = {
            let (shared, clock, config, stopped) = (
                Arc::clone(&shared),
                Arc::clone(&clock),
                config.clone(),
                Arc::clone(&stopped),
            );
            std::thread::Builder::new()
                .name("g1-arm-stream".into())
                .spawn(move || stream(endpoints, &shared, clock.as_ref(), &config, &stopped))
                .map_err(|e| arm_err(format!("cannot start the arm streaming thread: {e}")))?
        };
        Ok(G1ArmHand {
            shared,
            clock,
            config,
            thread: Some(thread),
            stopped,
        })
    }

    /// Waits until the body and both hands have reported a fresh state.
    pub fn wait_for_state(&self, timeout_s: f64) -> Result<()> {
        let start = self.clock.now();
        loop {
            let now = self.clock.now();
            let Err(why) = lock(&self.shared).measured(now, self.config.max_state_age_s) else {
                return Ok(());
            };
            if now - start > timeout_s {
                return Err(arm_err(format!(
                    "no usable robot state in {timeout_s:.1} s: {why}"
                )));
            }
            self.clock.sleep(0.01);
        }
    }

    /// The weight arm_sdk is blending with now (0: the walking controller has the arms).
    pub fn weight(&self) -> f64 {
        lock(&self.shared).weight
    }

    fn fault(&self) -> Result<()> {
        if self.stopped.load(Ordering::SeqCst) {
            return Err(arm_err("the arm streaming thread has ended"));
        }
        match &lock(&self.shared).fault {
            Some(f) => Err(arm_err(f.clone())),
            None => Ok(()),
        }
    }

    /// Holds the measured pose and ramps the weight to 1 (ended by `stop`, holding).
    fn engage(&mut self, stop: Option<&StopHandle>) -> Result<()> {
        {
            let mut s = lock(&self.shared);
            if s.fault.is_some() && s.weight == 0.0 {
                // A fault that has been released is cleared by a new engagement.
                s.fault = None;
            }
            if !s.engaged() {
                let (measured, waist) = s
                    .measured(self.clock.now(), self.config.max_state_age_s)
                    .map_err(arm_err)?;
                s.command = measured.clone();
                s.target = measured;
                s.waist = waist;
                s.weight_target = 1.0;
            }
        }
        self.wait_weight(1.0, self.config.engage_s, stop)
    }

    /// Once `stop` is raised, `done` of `rows` rows in: see [`G1ArmHand::hold_if_stopped`].
    fn check_stop(&self, stop: Option<&StopHandle>, done: usize, rows: usize) -> Result<()> {
        self.hold_if_stopped(stop, || format!("{done} of {rows} rows into the chunk"))
    }

    /// Once `stop` is raised: the arms hold what was last sent (the rate-limited command
    /// stops short of its target) and the error says where (`at`) and why.
    fn hold_if_stopped(
        &self,
        stop: Option<&StopHandle>,
        at: impl FnOnce() -> String,
    ) -> Result<()> {
        let Some(cause) = stop.and_then(StopHandle::cause) else {
            return Ok(());
        };
        let mut s = lock(&self.shared);
        s.target = s.command.clone();
        Err(arm_err(format!("stopped {}: {cause}", at())))
    }

    fn wait_weight(&self, want: f64, ramp_s: f64, stop: Option<&StopHandle>) -> Result<()> {
        let deadline = self.clock.now() + ramp_s * 2.0 + 1.0;
        loop {
            // An engagement takes a second: a stop raised meanwhile ends it at once.
            self.hold_if_stopped(stop, || "while engaging the arms".into())?;
            self.fault()?;
            if (self.weight() - want).abs() < 1e-9 {
                return Ok(());
            }
            if self.clock.now() > deadline {
                return Err(arm_err(format!(
                    "the arm_sdk weight did not reach {want} in {:.1} s",
                    ramp_s * 2.0 + 1.0
                )));
            }
            self.clock.sleep(0.005);
        }
    }
}

/// The chunk's rows as joint targets, clamped into the joint limits.
fn chunk_targets(chunk: &ActionChunk, rows: usize) -> Result<Vec<Targets>> {
    let part = |key: &str| -> Result<&(usize, usize, Vec<f64>)> {
        let p = chunk
            .parts
            .get(key)
            .ok_or_else(|| arm_err(format!("the action chunk has no `{key}`")))?;
        if p.1 != 7 || p.0 == 0 || p.2.len() != p.0 * p.1 {
            return Err(arm_err(format!(
                "`{key}` is ({}, {}), expected (rows, 7)",
                p.0, p.1
            )));
        }
        if let Some(bad) = p.2.iter().find(|v| !v.is_finite()) {
            return Err(arm_err(format!("`{key}` holds {bad}")));
        }
        Ok(p)
    };
    let arms = Side::BOTH.map(|s| format!("action.{}_arm", s.name()));
    let hands = Side::BOTH.map(|s| format!("action.{}_hand", s.name()));
    let parts = [&arms[0], &arms[1], &hands[0], &hands[1]]
        .map(|k| part(k))
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
    let n = parts.iter().map(|p| p.0).min().unwrap_or(0).min(rows);
    Ok((0..n)
        .map(|r| {
            let row = |p: &(usize, usize, Vec<f64>)| p.2[r * 7..(r + 1) * 7].to_vec();
            Targets {
                arms: Side::BOTH.map(|s| clamped(&row(parts[s as usize]), &arm_limits(s))),
                hands: Side::BOTH.map(|s| clamped(&row(parts[2 + s as usize]), &hand_limits(s))),
            }
        })
        .collect())
}

impl ArmHand for G1ArmHand {
    fn state(&mut self) -> Result<Vec<Vec<f64>>> {
        let s = lock(&self.shared);
        let (m, _) = s
            .measured(self.clock.now(), self.config.max_state_age_s)
            .map_err(arm_err)?;
        let [la, ra] = m.arms;
        let [lh, rh] = m.hands;
        Ok(vec![la, ra, lh, rh])
    }

    fn execute(&mut self, chunk: &ActionChunk, stop: Option<&StopHandle>) -> Result<()> {
        let rows = chunk_targets(chunk, self.config.steps_per_chunk)?;
        let n = rows.len();
        self.check_stop(stop, 0, n)?;
        self.engage(stop)?;
        let period = 1.0 / self.config.action_hz;
        for (done, t) in rows.into_iter().enumerate() {
            self.check_stop(stop, done, n)?;
            self.fault()?;
            lock(&self.shared).target = t;
            // A row lasts 1/action_hz (up to a second): the stop is read every 10 ms.
            match stop {
                Some(s) => {
                    s.sleep_unless_raised(self.clock.as_ref(), period);
                    self.check_stop(stop, done + 1, n)?;
                }
                None => self.clock.sleep(period),
            }
        }
        self.fault()
    }

    fn finish(&mut self) -> Result<()> {
        {
            let mut s = lock(&self.shared);
            if !s.engaged() {
                return Ok(());
            }
            s.weight_target = 0.0;
        }
        let deadline = self.clock.now() + self.config.release_s * 2.0 + 1.0;
        while self.weight() > 0.0 {
            if self.stopped.load(Ordering::SeqCst) || self.clock.now() > deadline {
                return Err(arm_err("the arms were not released in time"));
            }
            self.clock.sleep(0.005);
        }
        // A fault seen while releasing is still reported.
        self.fault()
    }
}

impl Drop for G1ArmHand {
    fn drop(&mut self) {
        {
            let mut s = lock(&self.shared);
            s.weight_target = 0.0;
            s.quit = true;
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The streaming loop: read states, and while engaged move, check and send.
fn stream(
    mut ep: Endpoints,
    shared: &Mutex<Shared>,
    clock: &dyn Clock,
    config: &ArmConfig,
    stopped: &AtomicBool,
) {
    let dt = 1.0 / config.command_hz;
    // A failing write fails on every 100 Hz tick: say so once a second, with the count.
    let mut write_warnings = Throttle::new(1.0);
    loop {
        let now = clock.now();
        let sends = {
            let mut s = lock(shared);
            ep.drain(&mut s, now);
            if s.engaged() {
                Some(tick(&mut s, now, dt, config))
            } else if s.quit {
                break;
            } else {
                None
            }
        };
        if let Some((low, hands)) = sends {
            if let Err(e) = ep.arm_sdk.write(low, None) {
                write_warnings.warn(now, &format!("arm_sdk write failed: {e:?}"));
            }
            for (w, h) in ep.hand_cmd.iter().zip(hands) {
                if let Err(e) = w.write(h, None) {
                    write_warnings.warn(now, &format!("Dex3 command write failed: {e:?}"));
                }
            }
        }
        let spent = clock.now() - now;
        clock.sleep((dt - spent).max(0.0));
    }
    stopped.store(true, Ordering::SeqCst);
}

/// Logs a repeated warning at most once per period, with how many were held back.
struct Throttle {
    period_s: f64,
    last: Option<f64>,
    held_back: u64,
}

impl Throttle {
    fn new(period_s: f64) -> Throttle {
        Throttle {
            period_s,
            last: None,
            held_back: 0,
        }
    }

    /// Whether a warning at `now` is logged (it is, then, with the count held back).
    fn warn(&mut self, now: f64, message: &str) -> bool {
        if self.last.is_some_and(|t| now - t < self.period_s) {
            self.held_back += 1;
            return false;
        }
        if self.held_back > 0 {
            tracing::warn!(
                held_back = self.held_back,
                "{message} (and {} more)",
                self.held_back
            );
        } else {
            tracing::warn!("{message}");
        }
        self.last = Some(now);
        self.held_back = 0;
        true
    }
}

/// One engaged tick: checks, the next commands, and the messages to send.
fn tick(s: &mut Shared, now: f64, dt: f64, c: &ArmConfig) -> (LowCmd, [HandCmd; 2]) {
    let mode_machine = s.low.as_ref().map_or(0, |(_, l)| l.mode_machine);
    match s.measured(now, c.max_state_age_s) {
        Err(why) => {
            if s.fault.is_none() {
                tracing::warn!("arm fault: {why}");
                s.fault = Some(why);
            }
        }
        Ok((measured, _)) if s.weight >= 1.0 => {
            for side in Side::BOTH {
                let (cmd, q) = (
                    &s.command.arms[side as usize],
                    &measured.arms[side as usize],
                );
                for (j, (a, b)) in cmd.iter().zip(q).enumerate() {
                    if (a - b).abs() > c.max_tracking_error && s.fault.is_none() {
                        let why = format!(
                            "{} {} is {b:.3} rad, {:.3} rad from its command {a:.3} (limit {:.3})",
                            side.name(),
                            ARM_JOINTS[j],
                            (a - b).abs(),
                            c.max_tracking_error
                        );
                        tracing::warn!("arm fault: {why}");
                        s.fault = Some(why);
                    }
                }
            }
        }
        Ok(_) => {}
    }
    if s.fault.is_some() {
        // Freeze where the commands are and hand the arms back.
        s.target = s.command.clone();
        s.weight_target = 0.0;
    }
    for side in Side::BOTH {
        let i = side as usize;
        s.command.arms[i] = clamped(
            &rate_limited(&s.command.arms[i], &s.target.arms[i], c.arm_max_speed * dt),
            &arm_limits(side),
        );
        s.command.hands[i] = clamped(
            &rate_limited(
                &s.command.hands[i],
                &s.target.hands[i],
                c.hand_max_speed * dt,
            ),
            &hand_limits(side),
        );
    }
    let ramp = if s.weight_target > s.weight {
        dt / c.engage_s
    } else {
        dt / c.release_s
    };
    s.weight = if s.weight_target > s.weight {
        (s.weight + ramp).min(s.weight_target)
    } else {
        (s.weight - ramp).max(s.weight_target)
    };
    (low_cmd(s, mode_machine, c), hand_cmds(s, c))
}

fn low_cmd(s: &Shared, mode_machine: u8, c: &ArmConfig) -> LowCmd {
    let mut cmd = LowCmd {
        mode_machine,
        ..LowCmd::default()
    };
    let hold = |q: f64| MotorCmd {
        mode: 1,
        q: q as f32,
        kp: c.arm_kp as f32,
        kd: c.arm_kd as f32,
        ..MotorCmd::default()
    };
    for side in Side::BOTH {
        for (&m, &q) in arm_motors(side).iter().zip(&s.command.arms[side as usize]) {
            cmd.motor_cmd[m] = hold(q);
        }
    }
    for (&m, &q) in WAIST.iter().zip(&s.waist) {
        cmd.motor_cmd[m] = hold(q);
    }
    cmd.motor_cmd[ARM_SDK_WEIGHT].q = s.weight as f32;
    cmd.sealed()
}

fn hand_cmds(s: &Shared, c: &ArmConfig) -> [HandCmd; 2] {
    Side::BOTH.map(|side| HandCmd {
        motor_cmd: s.command.hands[side as usize]
            .iter()
            .enumerate()
            .map(|(id, &q)| MotorCmd {
                mode: dex3_mode(id),
                q: q as f32,
                kp: c.hand_kp as f32,
                kd: c.hand_kd as f32,
                ..MotorCmd::default()
            })
            .collect(),
        reserve: [0; 4],
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // clamps and ramps land exactly on their bounds
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn a_fault_on_every_tick_is_logged_once_a_second() {
        // Regression: a failing arm_sdk write logged a warning 100 times a second.
        let mut t = Throttle::new(1.0);
        let logged = (0..300)
            .filter(|k| t.warn(f64::from(*k) * 0.01, "write failed"))
            .count();
        assert_eq!(logged, 3, "3 s of 100 Hz failures");
    }

    fn chunk(rows: usize, value: f64) -> ActionChunk {
        let mut parts = BTreeMap::new();
        for k in ["left_arm", "right_arm", "left_hand", "right_hand"] {
            parts.insert(format!("action.{k}"), (rows, 7, vec![value; rows * 7]));
        }
        ActionChunk { parts }
    }

    fn engaged_shared() -> Shared {
        let mut low = LowState::default();
        for m in &mut low.motor_state {
            m.q = 0.0;
        }
        let hand = HandState {
            motor_state: vec![crate::hg::MotorState::default(); 7],
            ..HandState::default()
        };
        let mut s = Shared {
            low: Some((0.0, low)),
            hands: [Some((0.0, 0, hand.clone())), Some((0.0, 1, hand))],
            ..Shared::default()
        };
        let (m, w) = s.measured(0.0, 1.0).unwrap();
        s.command = m.clone();
        s.target = m;
        s.waist = w;
        s.weight_target = 1.0;
        s
    }

    #[test]
    fn chunk_rows_are_clamped_and_checked() {
        let t = chunk_targets(&chunk(16, 9.0), 12).unwrap();
        assert_eq!(t.len(), 12, "only the configured prefix");
        assert_eq!(t[0].arms[0][0], 2.6704, "shoulder pitch upper limit");
        assert_eq!(t[0].hands[0][3], 0.0, "left finger opens no further than 0");
        let mut bad = chunk(16, 0.1);
        bad.parts.remove("action.right_hand");
        assert!(
            chunk_targets(&bad, 16)
                .unwrap_err()
                .to_string()
                .contains("action.right_hand")
        );
        let mut nan = chunk(16, 0.1);
        nan.parts.get_mut("action.left_arm").unwrap().2[3] = f64::NAN;
        assert!(
            chunk_targets(&nan, 16)
                .unwrap_err()
                .to_string()
                .contains("NaN")
        );
        let mut narrow = chunk(16, 0.1);
        narrow
            .parts
            .insert("action.left_arm".into(), (16, 6, vec![0.0; 96]));
        assert!(chunk_targets(&narrow, 16).is_err());
    }

    #[test]
    fn ticks_ramp_the_weight_limit_the_speed_and_seal_the_crc() {
        let c = ArmConfig::default();
        let dt = 0.01;
        let mut s = engaged_shared();
        s.target.arms[0] = vec![1.0; 7];
        let (first, hands) = tick(&mut s, 0.0, dt, &c);
        assert!((f64::from(first.motor_cmd[ARM_SDK_WEIGHT].q) - dt / c.engage_s).abs() < 1e-6);
        assert_eq!(first.crc, first.crc());
        let step = f64::from(first.motor_cmd[15].q);
        assert!((step - c.arm_max_speed * dt).abs() < 1e-6, "{step}");
        assert_eq!(first.motor_cmd[15].mode, 1);
        assert_eq!(first.motor_cmd[0].mode, 0, "legs are not commanded");
        assert_eq!(hands[1].motor_cmd.len(), 7);
        assert_eq!(hands[1].motor_cmd[6].mode, 0x16);
        for _ in 0..200 {
            let t = s.low.as_ref().unwrap().0;
            // The robot follows: measured = commanded.
            for side in Side::BOTH {
                let cmd = s.command.arms[side as usize].clone();
                let low = &mut s.low.as_mut().unwrap().1;
                for (&m, q) in arm_motors(side).iter().zip(cmd) {
                    low.motor_state[m].q = q as f32;
                }
            }
            tick(&mut s, t, dt, &c);
        }
        assert_eq!(s.weight, 1.0);
        assert!(s.fault.is_none(), "{:?}", s.fault);
        // Every left arm joint reached its target of 1.0 rad.
        assert!((s.command.arms[0][0] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn regression_an_implausible_joint_state_is_a_fault_not_a_command() {
        // A NaN position became the hold command and the tracking reference: NaN
        // passes every comparison, so it was sent with kp 60 and never faulted.
        let c = ArmConfig::default();
        for (motor, q, named) in [
            (18, f32::NAN, "left elbow reads NaN"),
            (25, 40.0, "right elbow reads 40"),
            (13, f32::INFINITY, "waist roll reads inf"),
            (12, -3.5, "waist yaw reads -3.5"),
        ] {
            let mut s = engaged_shared();
            s.low.as_mut().unwrap().1.motor_state[motor].q = q;
            let e = s.measured(0.0, 1.0).unwrap_err();
            assert!(e.contains(named) && e.contains("implausible"), "{e}");
            s.weight = 1.0;
            tick(&mut s, 0.0, 0.01, &c);
            let f = s.fault.clone().unwrap();
            assert!(f.contains(named), "{f}");
            assert_eq!(s.weight_target, 0.0, "a fault releases the arms");
        }
        let mut s = engaged_shared();
        s.hands[1].as_mut().unwrap().2.motor_state[4].q = f32::NAN;
        let e = s.measured(0.0, 1.0).unwrap_err();
        assert!(e.contains("right hand motor 4"), "{e}");
        // A joint a little past its limit (an encoder at a hard stop) still reads.
        let mut s = engaged_shared();
        s.low.as_mut().unwrap().1.motor_state[18].q = -1.2; // elbow limit -1.0472
        assert!(s.measured(0.0, 1.0).is_ok());
    }

    #[test]
    fn stale_state_and_a_lagging_arm_are_faults_that_release() {
        let c = ArmConfig::default();
        let mut s = engaged_shared();
        s.weight = 1.0;
        tick(&mut s, 0.1, 0.01, &c);
        assert!(s.fault.is_none());
        tick(&mut s, 0.3, 0.01, &c);
        assert!(s.fault.as_deref().unwrap().contains("old"), "{:?}", s.fault);
        assert_eq!(s.weight_target, 0.0);
        assert!(s.weight < 1.0);

        let mut s = engaged_shared();
        s.weight = 1.0;
        s.command.arms[1][3] = 1.0; // the right elbow commanded far from where it is
        s.target = s.command.clone();
        tick(&mut s, 0.0, 0.01, &c);
        let f = s.fault.clone().unwrap();
        assert!(f.contains("right elbow"), "{f}");
        assert_eq!(s.target, s.command, "targets frozen");
    }
}

//! The G1 body: velocity segments as finite-duration SetVelocity requests,
//! re-sent in short slices; StopMove at the end of a plan; Damp as the
//! emergency stop; disarmed until enabled; a stale state or failed RPC stops
//! motion and is returned. With a [`Posture`] (the robot's `rt/lowstate`), a body
//! that leans past `max_tilt_deg` stops and disarms, and one whose posture is stale
//! stops.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use ego_runtime::{Body, Clock, CommandOutcome, Odometry, Pose, Segment, StopCause, StopHandle};
use serde::{Deserialize, Serialize};

use crate::api::{FSM_DAMP, FSM_NOT_WALKING, FSM_STAND_UP, FSM_START, Loco, RpcRequest};
use crate::error::{Error, Result};
use crate::head::Head;
use crate::posture::{Posture, Tilt};
use crate::rpc::{Rpc, call_ok};

/// Body settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// The loco service name (`sport` in unitree_sdk2; `loco` in some Python versions).
    pub service: String,
    /// Longest time one SetVelocity request covers, seconds (default 0.1).
    pub slice_s: f64,
    /// The duration sent is the slice plus this margin: if the driver dies,
    /// the robot stops on its own this long after the last slice (default 0.2 s).
    pub deadman_margin_s: f64,
    /// How long to wait for a reply, seconds (default 0.25).
    pub rpc_timeout_s: f64,
    /// A good reply older than this is refreshed (an FSM read) before the next
    /// slice; no answer then is a stale state, seconds (default 0.5).
    pub state_max_age_s: f64,
    /// How often the FSM mode is read while walking, seconds (default 1.0).
    pub fsm_check_s: f64,
    /// FSM ids in which the robot walks ([`DEFAULT_WALKING_FSM`]); `--enable` refuses a
    /// robot in any other mode, and so does every FSM read while walking.
    pub walking_fsm: Vec<i64>,
    /// How often the stop flag is checked while a slice runs, seconds (default 0.01).
    pub poll_s: f64,
    /// The most the body may lean from upright while walking, degrees (default 25;
    /// the G1 stands within a few degrees, and falls well before 45).
    pub max_tilt_deg: f64,
}

/// The walking modes accepted by default: 500, the mode unitree_sdk2's
/// `G1LocoClient::Start()` sets (`g1_loco_client.hpp`), and 501, which the robot reports
/// while walking after it. Walk-run mode (801, used by G1 community code; not named in
/// unitree_sdk2) is accepted only when asked for (`--walking-fsm 500,501,801`).
pub const DEFAULT_WALKING_FSM: [i64; 2] = [FSM_START, 501];

impl Default for BodyConfig {
    fn default() -> BodyConfig {
        BodyConfig {
            service: crate::api::SPORT_SERVICE.to_string(),
            slice_s: 0.1,
            deadman_margin_s: 0.2,
            rpc_timeout_s: 0.25,
            state_max_age_s: 0.5,
            fsm_check_s: 1.0,
            walking_fsm: DEFAULT_WALKING_FSM.to_vec(),
            poll_s: 0.01,
            max_tilt_deg: 25.0,
        }
    }
}

impl BodyConfig {
    fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("slice_s", self.slice_s),
            ("deadman_margin_s", self.deadman_margin_s),
            ("rpc_timeout_s", self.rpc_timeout_s),
            ("state_max_age_s", self.state_max_age_s),
            ("fsm_check_s", self.fsm_check_s),
            ("poll_s", self.poll_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Config {
                    field,
                    message: format!("must be finite and > 0, got {v}"),
                });
            }
        }
        if !(self.max_tilt_deg.is_finite() && self.max_tilt_deg > 0.0 && self.max_tilt_deg < 90.0) {
            return Err(Error::Config {
                field: "max_tilt_deg",
                message: format!("must be within (0, 90) degrees, got {}", self.max_tilt_deg),
            });
        }
        if self.walking_fsm.is_empty() {
            return Err(Error::Config {
                field: "walking_fsm",
                message: "needs at least one walking mode".into(),
            });
        }
        if let Some(bad) =
            (self.walking_fsm.iter()).find(|f| FSM_NOT_WALKING.contains(f) || **f < 0)
        {
            return Err(Error::Config {
                field: "walking_fsm",
                message: format!(
                    "{bad} is not a walking mode (0 zero torque, 1 damp, 2 squat, 3 sit and 4 stand up never are)"
                ),
            });
        }
        if self.slice_s + self.deadman_margin_s > 2.0 {
            return Err(Error::Config {
                field: "slice_s + deadman_margin_s",
                message: "the robot's own deadman must stay under 2 s".into(),
            });
        }
        Ok(())
    }
}

/// The G1 walking body.
pub struct G1Body {
    rpc: Arc<dyn Rpc>,
    clock: Arc<dyn Clock>,
    head: Box<dyn Head>,
    loco: Loco,
    config: BodyConfig,
    armed: Arc<AtomicBool>,
    handle: StopHandle,
    odo: Odometry,
    last_good: Option<f64>,
    last_fsm_check: Option<f64>,
    warned_height: bool,
    moving: bool,
    posture: Option<Box<dyn Posture>>,
    /// The newest posture reading, for odometry (the step log).
    tilt: Option<Tilt>,
}

/// Whether a body is armed, read where it is needed (see [`G1Body::arming`]).
#[derive(Debug, Clone)]
pub struct Arming(Arc<AtomicBool>);

impl Arming {
    /// Whether the body is armed now.
    pub fn is_armed(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// Arming fixed on: for skills with no [`G1Body`] to follow (a test bench with the
    /// robot on its gantry, the tests).
    pub fn always() -> Arming {
        Arming(Arc::new(AtomicBool::new(true)))
    }
}

impl G1Body {
    /// A disarmed body. Raising its stop handle sends StopMove at once from the
    /// raising thread's side (without waiting for the executor).
    pub fn new(
        rpc: Arc<dyn Rpc>,
        clock: Arc<dyn Clock>,
        head: Box<dyn Head>,
        config: BodyConfig,
    ) -> Result<G1Body> {
        config.validate()?;
        let loco = Loco::new(&config.service);
        let armed = Arc::new(AtomicBool::new(false));
        let handle = {
            let (rpc, loco, armed) = (Arc::clone(&rpc), loco.clone(), Arc::clone(&armed));
            StopHandle::with_callback(Arc::new(move || {
                if armed.load(Ordering::SeqCst) {
                    // Never blocks: the write happens on its own thread.
                    let (rpc, req) = (Arc::clone(&rpc), loco.stop_move());
                    std::thread::spawn(move || {
                        if let Err(e) = rpc.send(&req) {
                            tracing::warn!(%e, "stop handle: StopMove not sent");
                        }
                    });
                }
            }))
        };
        Ok(G1Body {
            rpc,
            clock,
            head,
            loco,
            config,
            armed,
            handle,
            odo: Odometry::default(),
            last_good: None,
            last_fsm_check: None,
            warned_height: false,
            moving: false,
            posture: None,
            tilt: None,
        })
    }

    /// Watches `posture` while walking: before every slice and at every poll, a body
    /// leaning past `max_tilt_deg` gets StopMove and is disarmed ([`Error::Tilted`]),
    /// and one with no reading younger than `state_max_age_s` gets StopMove
    /// ([`Error::StalePosture`]). A robot's body always has one (`rt/lowstate`).
    #[must_use]
    pub fn with_posture(mut self, posture: Box<dyn Posture>) -> G1Body {
        self.posture = Some(posture);
        self
    }

    /// The posture check; `Ok` without a posture source.
    fn check_posture(&mut self) -> Result<()> {
        let Some(posture) = self.posture.as_mut() else {
            return Ok(());
        };
        let now = self.clock.now();
        self.tilt = posture.latest(now);
        let limit_s = self.config.state_max_age_s;
        match self.tilt {
            None => Err(Error::StalePosture {
                from: posture.source().to_string(),
                message: "no IMU reading yet".into(),
            }),
            Some(t) if now - t.at > limit_s => Err(Error::StalePosture {
                from: posture.source().to_string(),
                message: format!(
                    "newest IMU reading {:.3} s old (limit {limit_s:.3} s)",
                    now - t.at
                ),
            }),
            Some(t) if t.deg > self.config.max_tilt_deg => {
                // Disarmed first: nothing moves it again until someone enables it.
                self.armed.store(false, Ordering::SeqCst);
                Err(Error::Tilted {
                    tilt_deg: t.deg,
                    limit_deg: self.config.max_tilt_deg,
                    from: posture.source().to_string(),
                })
            }
            Some(_) => Ok(()),
        }
    }

    /// Whether motion commands are accepted.
    pub fn is_armed(&self) -> bool {
        self.armed.load(Ordering::SeqCst)
    }

    /// The body's arming as its skills see it: armed by [`G1Body::enable`], disarmed
    /// by a fault, a tilt or [`G1Body::disarm`]. [`crate::G1Skills`] moves no arm
    /// without it.
    pub fn arming(&self) -> Arming {
        Arming(Arc::clone(&self.armed))
    }

    /// Arms the body after checking that the robot answers and is in a
    /// walking FSM mode (start it with the remote, or [`G1Body::start_walking`]),
    /// and, with a posture source, that it stands within `max_tilt_deg` now.
    pub fn enable(&mut self) -> Result<()> {
        let fsm = self.read_fsm()?;
        self.check_posture()?;
        self.armed.store(true, Ordering::SeqCst);
        tracing::info!(fsm, tilt_deg = ?self.tilt.map(|t| t.deg), "G1 body enabled");
        Ok(())
    }

    /// Waits up to `timeout_s` (on the body's clock) for the first posture reading;
    /// at once without a posture source.
    pub fn wait_for_posture(&mut self, timeout_s: f64) -> Result<Option<Tilt>> {
        let Some(posture) = self.posture.as_mut() else {
            return Ok(None);
        };
        let until = self.clock.now() + timeout_s;
        loop {
            let now = self.clock.now();
            if let Some(t) = posture.latest(now) {
                self.tilt = Some(t);
                return Ok(Some(t));
            }
            if now >= until {
                return Err(Error::StalePosture {
                    from: posture.source().to_string(),
                    message: format!("no IMU reading within {timeout_s:.1} s"),
                });
            }
            self.clock.sleep(0.02);
        }
    }

    /// Disarms: StopMove, then no motion until [`G1Body::enable`].
    pub fn disarm(&mut self) -> Result<()> {
        let was = self.armed.swap(false, Ordering::SeqCst);
        if was {
            self.call(&self.loco.stop_move())?;
        }
        Ok(())
    }

    /// The unitree_sdk2 start sequence: damp, stand up, start (FSM 1, 4, 500).
    /// The robot must hang on its gantry or stand on the floor with someone at
    /// the remote.
    pub fn start_walking(&mut self) -> Result<()> {
        for fsm in [FSM_DAMP, FSM_STAND_UP, FSM_START] {
            self.call(&self.loco.set_fsm(fsm))?;
        }
        Ok(())
    }

    /// The emergency stop: Damp (FSM 1), then disarmed. The robot goes limp
    /// under damping; it falls unless held.
    pub fn emergency_stop(&mut self) -> Result<()> {
        self.armed.store(false, Ordering::SeqCst);
        self.call(&self.loco.damp()).map(|_| ())
    }

    fn call(&mut self, req: &RpcRequest) -> Result<crate::rpc::Reply> {
        let reply = call_ok(self.rpc.as_ref(), req, self.config.rpc_timeout_s)?;
        self.last_good = Some(self.clock.now());
        Ok(reply)
    }

    fn read_fsm(&mut self) -> Result<i64> {
        let req = self.loco.get_fsm();
        let reply = self.call(&req)?;
        self.last_fsm_check = Some(self.clock.now());
        let fsm = serde_json::from_str::<serde_json::Value>(&reply.data)
            .ok()
            .and_then(|v| v.get("data").and_then(serde_json::Value::as_i64))
            .ok_or_else(|| Error::BadReply {
                service: req.service.clone(),
                api_id: req.api_id,
                data: reply.data.clone(),
                message: "expected {\"data\": <fsm id>}".into(),
            })?;
        if !self.config.walking_fsm.contains(&fsm) {
            return Err(Error::NotWalking {
                fsm_id: fsm,
                expected: self.config.walking_fsm.clone(),
            });
        }
        Ok(fsm)
    }

    /// Checks the state before a slice: an FSM read when due, and a good
    /// reply younger than `state_max_age_s`.
    fn check_state(&mut self) -> Result<()> {
        let now = self.clock.now();
        let age = self.last_good.map_or(f64::INFINITY, |t| now - t);
        let due = self
            .last_fsm_check
            .is_none_or(|t| now - t >= self.config.fsm_check_s);
        if !due && age <= self.config.state_max_age_s {
            return Ok(());
        }
        // Old state (after an idle decision, say) is refreshed before moving;
        // a robot that does not answer then is stale.
        match self.read_fsm() {
            Err(Error::Timeout { .. }) if age > self.config.state_max_age_s => {
                Err(Error::StaleState {
                    age_s: self
                        .last_good
                        .map_or(f64::INFINITY, |t| self.clock.now() - t),
                    limit_s: self.config.state_max_age_s,
                })
            }
            other => other.map(|_| ()),
        }
    }

    /// Best effort StopMove after a failure; the failure is what is returned.
    fn halt_after(&mut self, e: Error) -> Error {
        if let Err(stop) = self.rpc.send(&self.loco.stop_move()) {
            tracing::warn!(%stop, "StopMove after a failure was not sent");
        }
        e
    }

    /// Dead reckoning of the commanded velocities (see `ego_runtime::pose` for
    /// the odometry frame); yaw stays wrapped.
    fn integrate(&mut self, s: &Segment, dt: f64) {
        self.odo.pose_in_odom = self.odo.pose_in_odom.advanced(s.vx, s.vy, s.wz, dt);
    }

    fn run(&mut self, s: &Segment) -> Result<CommandOutcome> {
        if !self.is_armed() {
            return Err(Error::Disarmed);
        }
        let mut out = CommandOutcome::default();
        if s.pitch_rate != 0.0 {
            self.head.pitch_for(s.pitch_rate, s.duration)?;
        }
        if s.vz != 0.0 && !self.warned_height {
            // SetStandHeight (7104) takes an absolute height in undocumented units.
            tracing::warn!("Rise/Lower are not sent to the G1 (SetStandHeight units unknown)");
            self.warned_height = true;
        }
        let walking = s.vx != 0.0 || s.vy != 0.0 || s.wz != 0.0;
        if !walking && self.moving {
            // Coming to rest (before a skill, say): StopMove instead of a zero slice.
            self.moving = false;
            if let Err(e) = self.call(&self.loco.stop_move()) {
                return Err(self.halt_after(e));
            }
        }
        let mut remaining = s.duration.max(0.0);
        while remaining > 1e-9 {
            if self.handle.is_raised() {
                out.preempted = true;
                return Ok(out);
            }
            let dt = remaining.min(self.config.slice_s);
            let t0 = self.clock.now();
            if walking {
                if let Err(e) = self.check_posture().and_then(|()| self.check_state()) {
                    return Err(self.halt_after(e));
                }
                let req =
                    self.loco
                        .set_velocity(s.vx, s.vy, s.wz, dt + self.config.deadman_margin_s);
                if let Err(e) = self.call(&req) {
                    return Err(self.halt_after(e));
                }
                self.moving = true;
            }
            loop {
                let left = t0 + dt - self.clock.now();
                if left <= 1e-9 {
                    break;
                }
                if walking && let Err(e) = self.check_posture() {
                    let done = (self.clock.now() - t0).clamp(0.0, dt);
                    self.integrate(s, done);
                    return Err(self.halt_after(e));
                }
                if self.handle.is_raised() {
                    let done = (self.clock.now() - t0).clamp(0.0, dt);
                    self.integrate(s, done);
                    out.executed_s += done;
                    out.preempted = true;
                    return Ok(out);
                }
                self.clock.sleep(left.min(self.config.poll_s));
            }
            self.integrate(s, dt);
            out.executed_s += dt;
            remaining -= dt;
        }
        Ok(out)
    }
}

#[cfg(test)]
#[path = "body_tests.rs"]
mod tests;

/// Disarms an armed body however its owner ends (an error returned after
/// `enable`, a panic, the end of an episode): StopMove, then no more motion.
impl Drop for G1Body {
    fn drop(&mut self) {
        if self.is_armed()
            && let Err(e) = self.disarm()
        {
            tracing::warn!(%e, "disarming the G1 body on drop: StopMove not sent");
        }
    }
}

impl Body for G1Body {
    fn command(&mut self, segment: &Segment) -> ego_runtime::Result<CommandOutcome> {
        Ok(self.run(segment)?)
    }

    fn stop(&mut self, cause: &StopCause) -> ego_runtime::Result<()> {
        tracing::debug!(%cause, "G1 stop");
        // A body disarmed while it walked (a tilt, a fault) still gets a StopMove whose
        // reply is awaited, not only the stop handle's unanswered one.
        if !self.is_armed() && !self.moving {
            return Ok(());
        }
        let req = self.loco.stop_move();
        self.call(&req)?;
        // Only once it is confirmed: a StopMove that failed is sent again next time.
        self.moving = false;
        Ok(())
    }

    /// Dead reckoning of the commanded velocities (the G1's RPC gives no
    /// pose); head pitch from the head; the body's tilt from its posture source.
    fn odometry(&mut self) -> ego_runtime::Result<Odometry> {
        let now = self.clock.now();
        if let Some(p) = self.posture.as_mut() {
            self.tilt = p.latest(now);
        }
        Ok(Odometry {
            pose_in_odom: Pose {
                pitch: self.head.pitch(),
                ..self.odo.pose_in_odom
            },
            t: now,
            tilt_deg: self.tilt.map(|t| t.deg),
        })
    }

    fn stop_handle(&self) -> StopHandle {
        self.handle.clone()
    }

    fn now(&self) -> f64 {
        self.clock.now()
    }
}

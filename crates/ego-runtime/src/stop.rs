//! Stop requests: why motion stopped, and a handle that stops a body from
//! another thread.

use std::fmt;

use crate::clock::Clock;

/// How often [`StopHandle::sleep_unless_raised`] reads the flag, seconds.
pub const STOP_POLL_S: f64 = 0.01;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// Why the body was stopped.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "cause", content = "detail", rename_all = "snake_case")]
pub enum StopCause {
    /// The plan finished (the end of every plan stops the body).
    PlanDone,
    /// The model said `Stop and no action`.
    PolicyStop,
    /// A terminal natural language action ended the episode.
    TerminalAction,
    /// The policy returned an error.
    PolicyError(String),
    /// The policy did not answer in time.
    PolicyTimeout,
    /// The policy's answer could not be parsed or held nothing usable.
    Unusable(String),
    /// No fresh command arrived within the watchdog period.
    Watchdog,
    /// A stop was requested (operator, emergency stop).
    Requested(String),
    /// A driver failed (body, camera, skills).
    Fault(String),
    /// The episode's step limit.
    StepLimit,
}

impl fmt::Display for StopCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopCause::PlanDone => f.write_str("plan done"),
            StopCause::PolicyStop => f.write_str("policy said stop"),
            StopCause::TerminalAction => f.write_str("terminal action"),
            StopCause::PolicyError(e) => write!(f, "policy error: {e}"),
            StopCause::PolicyTimeout => f.write_str("policy timeout"),
            StopCause::Unusable(e) => write!(f, "unusable decision: {e}"),
            StopCause::Watchdog => f.write_str("watchdog: no fresh command"),
            StopCause::Requested(who) => write!(f, "stop requested by {who}"),
            StopCause::Fault(e) => write!(f, "fault: {e}"),
            StopCause::StepLimit => f.write_str("step limit"),
        }
    }
}

/// A cloneable, thread-safe stop flag. A body checks it while it holds a
/// command and stops at once when it is raised; raising it never blocks.
#[derive(Clone, Default)]
pub struct StopHandle {
    raised: Arc<AtomicBool>,
    cause: Arc<Mutex<Option<StopCause>>>,
    on_raise: Option<Arc<dyn Fn() + Send + Sync>>,
}

impl fmt::Debug for StopHandle {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StopHandle")
            .field("raised", &self.is_raised())
            .field("cause", &self.cause())
            .field("on_raise", &self.on_raise.is_some())
            .finish()
    }
}

impl StopHandle {
    /// A new, lowered flag.
    pub fn new() -> StopHandle {
        StopHandle::default()
    }

    /// A flag that also runs `on_raise` when raised (a robot driver sends its
    /// stop command from there, without waiting for the executor).
    pub fn with_callback(on_raise: Arc<dyn Fn() + Send + Sync>) -> StopHandle {
        StopHandle {
            on_raise: Some(on_raise),
            ..StopHandle::default()
        }
    }

    /// Raises the flag with its cause (the first cause raised is kept).
    pub fn raise(&self, cause: StopCause) {
        {
            let mut c = self.cause.lock().unwrap_or_else(PoisonError::into_inner);
            if c.is_none() {
                *c = Some(cause);
            }
            // Under the lock: [`StopHandle::take`] sees the flag and its cause together.
            self.raised.store(true, Ordering::SeqCst);
        }
        if let Some(f) = &self.on_raise {
            f();
        }
    }

    /// Why the flag was raised, if it is.
    pub fn cause(&self) -> Option<StopCause> {
        if !self.is_raised() {
            return None;
        }
        self.cause
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Whether the flag is raised.
    pub fn is_raised(&self) -> bool {
        self.raised.load(Ordering::SeqCst)
    }

    /// Lowers the flag (the executor does, before a new plan).
    pub fn clear(&self) {
        self.take();
    }

    /// Waits `seconds` on `clock`, reading the flag every [`STOP_POLL_S`]: `None` when
    /// the time is up, the cause as soon as the flag is raised (at once if it already
    /// is). For a driver's waits that must end with a stop: a preset's hold, a row of
    /// an action chunk.
    pub fn sleep_unless_raised(&self, clock: &dyn Clock, seconds: f64) -> Option<StopCause> {
        let until = clock.now() + seconds;
        loop {
            if let Some(cause) = self.cause() {
                return Some(cause);
            }
            let left = until - clock.now();
            if left.is_nan() || left <= 0.0 {
                return None;
            }
            clock.sleep(left.min(STOP_POLL_S));
        }
    }

    /// Lowers the flag and returns why it was raised, in one step: a raise that comes
    /// while this runs is either taken here or stays raised, never lost.
    pub fn take(&self) -> Option<StopCause> {
        let mut cause = self.cause.lock().unwrap_or_else(PoisonError::into_inner);
        if self.raised.swap(false, Ordering::SeqCst) {
            cause.take()
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sleep_ends_at_its_time_or_within_a_poll_of_a_raise() {
        let clock = crate::ManualClock::new();
        let h = StopHandle::new();
        assert_eq!(h.sleep_unless_raised(&clock, 0.5), None);
        assert!((clock.now() - 0.5).abs() < 1e-9);
        assert_eq!(h.sleep_unless_raised(&clock, f64::NAN), None);
        h.raise(StopCause::Requested("operator".into()));
        let before = clock.now();
        assert!(h.sleep_unless_raised(&clock, 10.0).is_some());
        assert!(
            (clock.now() - before).abs() < 1e-12,
            "raised: no wait at all"
        );
        // Raised while sleeping, on a real clock: seen within a poll or two.
        let h = StopHandle::new();
        let raiser = {
            let h = h.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(100));
                h.raise(StopCause::Requested("operator".into()));
            })
        };
        let clock = crate::SystemClock::new();
        let t = std::time::Instant::now();
        assert!(h.sleep_unless_raised(&clock, 30.0).is_some());
        raiser.join().unwrap();
        assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
    }

    #[test]
    fn take_lowers_the_flag_and_hands_over_the_first_cause() {
        let h = StopHandle::new();
        assert_eq!(h.take(), None);
        h.raise(StopCause::Watchdog);
        h.raise(StopCause::Requested("later".into()));
        assert!(h.is_raised());
        assert_eq!(h.take(), Some(StopCause::Watchdog));
        assert!(!h.is_raised());
        assert_eq!(h.cause(), None);
        assert_eq!(h.take(), None);
    }

    #[test]
    fn a_raise_racing_a_take_is_taken_or_stays_raised() {
        for round in 0..500 {
            let h = StopHandle::new();
            let raiser = {
                let h = h.clone();
                std::thread::spawn(move || {
                    for _ in 0..round % 7 {
                        std::hint::spin_loop();
                    }
                    h.raise(StopCause::Requested(format!("round {round}")));
                })
            };
            let mut taken = Vec::new();
            while !raiser.is_finished() {
                taken.extend(h.take());
            }
            raiser.join().unwrap();
            taken.extend(h.take());
            assert_eq!(
                taken,
                [StopCause::Requested(format!("round {round}"))],
                "round {round}: the raise is seen exactly once, with its cause"
            );
        }
    }
}

//! The clock, passed in: the robot's drivers slice, wait and judge staleness
//! on it, and the executor's watchdog measures starvation on it. A simulated
//! episode runs on the world's simulated time, a test on a [`ManualClock`],
//! a robot on the [`SystemClock`].

use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Monotonic seconds and sleeping.
pub trait Clock: Send + Sync {
    /// Seconds since an arbitrary, fixed origin.
    fn now(&self) -> f64;
    /// Waits `seconds` (a fake clock advances instead).
    fn sleep(&self, seconds: f64);
}

/// The wall clock: seconds since the clock was made.
#[derive(Debug, Clone, Copy)]
pub struct SystemClock {
    origin: Instant,
}

impl SystemClock {
    /// A clock whose zero is now.
    pub fn new() -> SystemClock {
        SystemClock {
            origin: Instant::now(),
        }
    }
}

impl Default for SystemClock {
    fn default() -> SystemClock {
        SystemClock::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }
    fn sleep(&self, seconds: f64) {
        // Not `from_secs_f64`: past `Duration::MAX` (1e20 s) it panics. Callers bound
        // their waits; a longer one sleeps as long as a `Duration` can, as the manual
        // clock advances by all of it.
        if seconds.is_finite() && seconds > 0.0 {
            std::thread::sleep(Duration::try_from_secs_f64(seconds).unwrap_or(Duration::MAX));
        }
    }
}

/// A clock that only moves when slept on or advanced (tests, dry runs).
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    t: Arc<Mutex<f64>>,
}

impl ManualClock {
    /// A clock at zero.
    pub fn new() -> ManualClock {
        ManualClock::default()
    }

    /// Moves the clock forward.
    pub fn advance(&self, seconds: f64) {
        *self.t.lock().unwrap_or_else(PoisonError::into_inner) += seconds.max(0.0);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> f64 {
        *self.t.lock().unwrap_or_else(PoisonError::into_inner)
    }
    fn sleep(&self, seconds: f64) {
        if seconds.is_finite() {
            self.advance(seconds);
        }
    }
}

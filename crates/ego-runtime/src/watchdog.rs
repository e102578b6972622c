//! The watchdog: a thread that stops the body when no fresh command arrives
//! within its period while a plan runs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::clock::Clock;
use crate::stop::{StopCause, StopHandle};

struct Shared {
    armed: AtomicBool,
    fired: AtomicBool,
    quit: AtomicBool,
    /// When it was last fed, seconds on its clock.
    last_feed: Mutex<f64>,
    clock: Arc<dyn Clock>,
}

impl Shared {
    fn now(&self) -> f64 {
        self.clock.now()
    }
}

/// A running watchdog. It looks ten times a period (wall-clock polling) at
/// its clock and, when armed and starved for longer than its period on that
/// clock, raises the stop handle once. On a simulated clock a slow machine
/// cannot starve it: simulated time only moves with commands. Dropping it
/// ends the thread.
pub struct Watchdog {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Watchdog {
    /// Starts a watchdog that raises `stop` after `period` without a feed,
    /// measured on `clock`.
    pub fn start(period: Duration, stop: StopHandle, clock: Arc<dyn Clock>) -> Watchdog {
        let shared = Arc::new(Shared {
            armed: AtomicBool::new(false),
            fired: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            last_feed: Mutex::new(clock.now()),
            clock,
        });
        let s = Arc::clone(&shared);
        let tick = (period / 10).max(Duration::from_millis(1));
        let period_s = period.as_secs_f64();
        let thread = std::thread::spawn(move || {
            while !s.quit.load(Ordering::SeqCst) {
                std::thread::sleep(tick);
                if !s.armed.load(Ordering::SeqCst) {
                    continue;
                }
                // The time first, then the last feed: a feed in between makes the
                // difference negative. The other order reads a stale feed against a
                // newer time, and simulated time runs far ahead of this thread.
                let now = s.now();
                let last = *s.last_feed.lock().unwrap_or_else(PoisonError::into_inner);
                if now - last > period_s && !s.fired.swap(true, Ordering::SeqCst) {
                    s.armed.store(false, Ordering::SeqCst);
                    stop.raise(StopCause::Watchdog);
                }
            }
        });
        Watchdog {
            shared,
            thread: Some(thread),
        }
    }

    /// Marks a fresh command.
    pub fn feed(&self) {
        *self
            .shared
            .last_feed
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = self.shared.now();
    }

    /// Starts watching (a plan begins); feeds once.
    pub fn arm(&self) {
        self.feed();
        self.shared.fired.store(false, Ordering::SeqCst);
        self.shared.armed.store(true, Ordering::SeqCst);
    }

    /// Stops watching (the plan ended and the body was stopped).
    pub fn disarm(&self) {
        self.shared.armed.store(false, Ordering::SeqCst);
    }

    /// Whether it fired since it was last armed.
    pub fn fired(&self) -> bool {
        self.shared.fired.load(Ordering::SeqCst)
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            // The thread only sleeps and checks flags; it ends within a tick.
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{ManualClock, SystemClock};

    #[test]
    fn fires_when_starved_and_not_when_fed() {
        let stop = StopHandle::new();
        // Wide margins so a loaded CI machine cannot make it flaky.
        let w = Watchdog::start(
            Duration::from_millis(400),
            stop.clone(),
            Arc::new(SystemClock::new()),
        );
        w.arm();
        for _ in 0..10 {
            std::thread::sleep(Duration::from_millis(10));
            w.feed();
        }
        assert!(!stop.is_raised(), "fed every 10 ms, period 400 ms");
        std::thread::sleep(Duration::from_millis(1500));
        assert!(stop.is_raised());
        assert_eq!(stop.cause(), Some(StopCause::Watchdog));
        assert!(w.fired());
    }

    #[test]
    fn disarmed_never_fires() {
        let stop = StopHandle::new();
        let w = Watchdog::start(
            Duration::from_millis(20),
            stop.clone(),
            Arc::new(SystemClock::new()),
        );
        std::thread::sleep(Duration::from_millis(100));
        assert!(!stop.is_raised());
        drop(w);
    }

    #[test]
    fn regression_a_fast_simulated_clock_fed_in_time_never_trips_it() {
        // Found by the determinism test: the thread read the last feed, then the
        // time, and simulated time had run on in between.
        let stop = StopHandle::new();
        let clock = ManualClock::new();
        let w = Watchdog::start(
            Duration::from_millis(500),
            stop.clone(),
            Arc::new(clock.clone()),
        );
        w.arm();
        let t = std::time::Instant::now();
        while t.elapsed() < Duration::from_millis(600) {
            // 0.4 s of clock time between feeds: within the 0.5 s period.
            w.feed();
            clock.advance(0.4);
        }
        assert!(
            !stop.is_raised(),
            "fired though fed every 0.4 s of clock time"
        );
    }

    #[test]
    fn on_a_manual_clock_only_clock_time_starves_it() {
        let stop = StopHandle::new();
        let clock = ManualClock::new();
        let w = Watchdog::start(
            Duration::from_millis(20),
            stop.clone(),
            Arc::new(clock.clone()),
        );
        w.arm();
        // Wall-clock time passes, the clock's does not: a busy machine is no fault.
        std::thread::sleep(Duration::from_millis(200));
        assert!(!stop.is_raised());
        clock.advance(0.5);
        for _ in 0..200 {
            if stop.is_raised() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(stop.cause(), Some(StopCause::Watchdog));
    }
}

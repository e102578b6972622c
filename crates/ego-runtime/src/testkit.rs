//! Test doubles for the executor and agent tests: a body that integrates
//! commands exactly, skills that record calls, a camera on the body's clock.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use ego_action::{Interaction, Manipulation, Speech};
use image::RgbImage;

use crate::error::Result;
use crate::segment::Segment;
use crate::stop::{StopCause, StopHandle};
use crate::traits::{Body, Camera, CommandOutcome, Frame, Odometry, SkillOutcome, Skills};

/// A body that integrates commands exactly and records them; optionally
/// collides after some commands or blocks inside one.
#[derive(Default)]
pub struct RecordingBody {
    pub odo: Odometry,
    pub commands: Vec<Segment>,
    pub stops: Vec<StopCause>,
    pub handle: StopHandle,
    pub collide_after: Option<usize>,
    pub block_on: Option<usize>,
    /// The clock a [`ClockCamera`] reads.
    pub clock: Arc<Mutex<f64>>,
}

impl Body for RecordingBody {
    fn command(&mut self, s: &Segment) -> Result<CommandOutcome> {
        self.commands.push(*s);
        if self.block_on == Some(self.commands.len()) {
            // A hung driver: wait until the watchdog raises the stop.
            for _ in 0..400 {
                if self.handle.is_raised() {
                    return Ok(CommandOutcome {
                        preempted: true,
                        ..CommandOutcome::default()
                    });
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        if self.collide_after.is_some_and(|n| self.commands.len() > n) {
            return Ok(CommandOutcome {
                collided: true,
                ..CommandOutcome::default()
            });
        }
        self.odo.pose_in_odom = self.odo.pose_in_odom.advanced(s.vx, s.vy, s.wz, s.duration);
        // The shared clock leads: whatever else moved it (a slow policy) counts too.
        let mut clock = self.clock.lock().unwrap();
        *clock += s.duration;
        self.odo.t = *clock;
        Ok(CommandOutcome {
            executed_s: s.duration,
            ..CommandOutcome::default()
        })
    }
    fn stop(&mut self, cause: &StopCause) -> Result<()> {
        self.stops.push(cause.clone());
        Ok(())
    }
    fn odometry(&mut self) -> Result<Odometry> {
        Ok(self.odo)
    }
    fn stop_handle(&self) -> StopHandle {
        self.handle.clone()
    }
    fn now(&self) -> f64 {
        *self.clock.lock().unwrap()
    }
}

#[derive(Default)]
pub struct RecordingSkills(pub Vec<String>);

impl Skills for RecordingSkills {
    fn speak(&mut self, s: &Speech) -> Result<SkillOutcome> {
        self.0.push(format!("speak {} {}", s.verb(), s.utterance()));
        Ok(SkillOutcome::ok("spoken"))
    }
    fn interact(&mut self, i: &Interaction) -> Result<SkillOutcome> {
        self.0.push(format!("preset {}", i.preset()));
        Ok(SkillOutcome::ok("done"))
    }
    fn manipulate(&mut self, m: &Manipulation) -> Result<SkillOutcome> {
        self.0.push(format!("manipulate {}", m.text()));
        Ok(SkillOutcome::failed("nothing to grab"))
    }
}

/// A camera whose frames are stamped with the body's clock.
pub struct ClockCamera {
    pub clock: Arc<Mutex<f64>>,
    pub next_id: u64,
    /// Frames are this much older than the clock.
    pub lag_s: f64,
}

impl Camera for ClockCamera {
    fn capture(&mut self) -> Result<Frame> {
        self.next_id += 1;
        let t = *self.clock.lock().unwrap() - self.lag_s;
        Ok(Frame {
            id: self.next_id,
            t,
            image: Arc::new(RgbImage::new(64, 48)),
            jpeg: None,
        })
    }
}

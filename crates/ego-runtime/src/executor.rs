//! The executor: plans actions into segments, passes every command through the
//! safety layer, holds them on the body in short fresh commands under the
//! watchdog, and routes natural language actions to the skills.

use std::sync::Arc;
use std::time::Duration;

use ego_action::{Action, Route};
use serde::{Deserialize, Serialize};

use crate::budget::{Budgeted, DecisionBudget, Truncation};
use crate::clock::{Clock, SystemClock};
use crate::error::Result;
use crate::planner::{PlanStep, Planner, PlannerConfig};
use crate::safety::{Ramp, SafetyLimits, profile};
use crate::segment::Segment;
use crate::stop::{StopCause, StopHandle};
use crate::traits::{Body, SkillOutcome, Skills};
use crate::watchdog::Watchdog;

/// Executor settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExecutorConfig {
    /// How actions become segments.
    pub planner: PlannerConfig,
    /// The safety limits.
    pub safety: SafetyLimits,
    /// How much one decision may do.
    pub budget: DecisionBudget,
    /// A natural language action at the end of a decision ends the episode (the
    /// paper's implicit stop).
    pub final_nla_stops: bool,
}

impl Default for ExecutorConfig {
    fn default() -> ExecutorConfig {
        ExecutorConfig {
            planner: PlannerConfig::default(),
            safety: SafetyLimits::default(),
            budget: DecisionBudget::default(),
            final_nla_stops: true,
        }
    }
}

/// One skill call and its result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkillRecord {
    /// The action text.
    pub action: String,
    /// Where it was routed.
    pub route: Route,
    /// What the skill said.
    pub outcome: SkillOutcome,
}

/// What executing one decision did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExecutionReport {
    /// The actions executed: the decision within its budget.
    pub executed: Vec<Action>,
    /// Set when the decision was cut to its budget.
    pub truncation: Option<Truncation>,
    /// The planned segments, before the safety layer.
    pub planned: Vec<Segment>,
    /// Commands sent to the body.
    pub commands: usize,
    /// Seconds of motion commanded.
    pub commanded_s: f64,
    /// Collisions (the rest of the plan is dropped after one).
    pub collisions: u32,
    /// Skill calls.
    pub skills: Vec<SkillRecord>,
    /// Set when the decision ends the episode (`Stop and no action`, or a
    /// terminal NLA).
    pub ending: Option<StopCause>,
    /// Set when a stop request (watchdog, operator) cut the plan short.
    pub preempted: Option<StopCause>,
    /// Time spent planning, milliseconds.
    pub plan_ms: f64,
}

/// Runs decisions on a body and skills.
pub struct Executor {
    planner: Planner,
    config: ExecutorConfig,
    ramp: Ramp,
    clock: Arc<dyn Clock>,
}

/// The parts an executor drives for one decision.
pub struct Drive<'a> {
    /// The body.
    pub body: &'a mut dyn Body,
    /// The skills.
    pub skills: &'a mut dyn Skills,
    /// The watchdog watching the body.
    pub watchdog: &'a Watchdog,
}

impl Executor {
    /// An executor with validated settings.
    pub fn new(config: ExecutorConfig) -> Result<Executor> {
        config.safety.validate()?;
        config.budget.validate()?;
        Ok(Executor {
            planner: Planner::new(config.planner)?,
            config,
            ramp: Ramp::default(),
            clock: Arc::new(SystemClock::new()),
        })
    }

    /// Uses `clock` for the watchdog (a simulated world's time in episodes,
    /// the system clock by default).
    #[must_use]
    pub fn with_clock(mut self, clock: Arc<dyn Clock>) -> Executor {
        self.clock = clock;
        self
    }

    /// The settings.
    pub fn config(&self) -> &ExecutorConfig {
        &self.config
    }

    /// `actions` cut to the decision budget. A motion's time is that of its
    /// own segment after the safety clamp (merging a turn into a move only
    /// shortens the total).
    pub fn budget(&self, actions: &[Action]) -> Budgeted {
        self.config.budget.apply(actions, |m| {
            self.planner
                .segment(m)
                .map_or(0.0, |seg| self.config.safety.clamp(&seg).duration)
        })
    }

    /// A watchdog for `stop`, with this executor's period.
    pub fn watchdog(&self, stop: StopHandle) -> Watchdog {
        Watchdog::start(
            Duration::from_secs_f64(self.config.safety.watchdog_s),
            stop,
            Arc::clone(&self.clock),
        )
    }

    /// Executes one decision's actions, cut to the decision budget (the
    /// report says what ran and what was cut). The body is always stopped at
    /// the end, whatever happened; driver errors are returned after that stop.
    pub fn execute(
        &mut self,
        actions: &[Action],
        drive: &mut Drive<'_>,
    ) -> Result<ExecutionReport> {
        let stop = drive.body.stop_handle();
        let Budgeted {
            actions,
            truncation,
        } = self.budget(actions);
        if let Some(t) = &truncation {
            tracing::debug!(%t, "decision cut to its budget");
        }
        // A cut decision's last action is not the answer's last: no implicit stop.
        let final_nla_stops = truncation.is_none();
        let mut report = ExecutionReport {
            truncation,
            ..ExecutionReport::default()
        };
        drive.watchdog.arm();
        let result = self.run_steps(&actions, final_nla_stops, drive, &stop, &mut report);
        report.executed = actions;
        drive.watchdog.disarm();
        self.ramp.reset();
        let cause = stop
            .cause()
            .or_else(|| report.ending.clone())
            .unwrap_or(StopCause::PlanDone);
        tracing::debug!(%cause, commands = report.commands, "plan ended, body stopped");
        let stopped = drive.body.stop(&cause);
        // Taken in one step: a raise between a check and a clear would be lost, and the
        // episode would go on past it.
        if let Some(raised) = stop.take()
            && report.preempted.is_none()
        {
            report.preempted = Some(raised);
        }
        result?;
        stopped?;
        Ok(report)
    }

    fn run_steps(
        &mut self,
        actions: &[Action],
        final_nla_stops: bool,
        drive: &mut Drive<'_>,
        stop: &StopHandle,
        report: &mut ExecutionReport,
    ) -> Result<()> {
        let t = std::time::Instant::now();
        let steps = self.planner.plan_steps(actions);
        report.plan_ms = t.elapsed().as_secs_f64() * 1e3;
        report.planned = steps
            .iter()
            .filter_map(|s| {
                if let PlanStep::Move(seg) = s {
                    Some(*seg)
                } else {
                    None
                }
            })
            .collect();
        let last_is_nla = final_nla_stops
            && actions
                .last()
                .is_some_and(|a| a.is_nla() && *a != Action::Stop);
        for (i, step) in steps.iter().enumerate() {
            match step {
                PlanStep::Move(seg) => {
                    if !self.hold(seg, drive, stop, report)? {
                        return Ok(());
                    }
                }
                PlanStep::Nla(action) => {
                    if !self.settle(drive, stop, report)? {
                        return Ok(());
                    }
                    // A body already at rest sends nothing in `settle`, so a stop raised
                    // since the last command is seen here, before any skill starts.
                    if stop.is_raised() {
                        return Ok(());
                    }
                    // The body is at rest; a skill (a manipulation policy) may take far
                    // longer than the watchdog period and guards its own motion.
                    drive.watchdog.disarm();
                    let outcome = run_skill(action, drive.skills);
                    drive.watchdog.arm();
                    let outcome = outcome?;
                    report.skills.push(SkillRecord {
                        action: action.to_string(),
                        route: action.route(),
                        outcome,
                    });
                    if self.config.final_nla_stops && last_is_nla && i + 1 == steps.len() {
                        report.ending = Some(StopCause::TerminalAction);
                    }
                }
                PlanStep::Stop => {
                    self.settle(drive, stop, report)?;
                    report.ending = Some(StopCause::PolicyStop);
                    return Ok(());
                }
            }
        }
        self.settle(drive, stop, report)?;
        Ok(())
    }

    /// Holds one segment through the safety layer in fresh short commands: a
    /// velocity profile from rest to rest that keeps the segment's exact
    /// displacement within the acceleration limits ([`profile`]). Returns false
    /// when the plan must end (stop request or collision).
    fn hold(
        &mut self,
        seg: &Segment,
        drive: &mut Drive<'_>,
        stop: &StopHandle,
        report: &mut ExecutionReport,
    ) -> Result<bool> {
        let limits = self.config.safety;
        // Each profile starts at rest: bring a previous motion down first.
        if !self.settle(drive, stop, report)? {
            return Ok(false);
        }
        for cmd in profile(&limits.clamp(seg), &limits) {
            self.ramp.set_last(cmd);
            if !self.send(&cmd, drive, stop, report)? {
                return Ok(false);
            }
        }
        Ok(true)
    }

    /// Ramps the commanded velocity down to rest (the deceleration tail that
    /// gives back what the ramp-up lagged).
    fn settle(
        &mut self,
        drive: &mut Drive<'_>,
        stop: &StopHandle,
        report: &mut ExecutionReport,
    ) -> Result<bool> {
        let limits = self.config.safety;
        let still = Segment::default();
        // Bounded: from the largest speed at the smallest acceleration.
        let max_ticks = 1
            + ((limits.max_vx.max(limits.max_vy) / limits.max_accel)
                .max(limits.max_wz / limits.max_yaw_accel)
                / limits.max_command_s)
                .ceil() as usize;
        for _ in 0..max_ticks {
            if self.ramp.last().is_still() || is_zero_velocity(&self.ramp.last()) {
                break;
            }
            let cmd = self.ramp.toward(&still, limits.max_command_s, &limits);
            if !self.send(&cmd, drive, stop, report)? {
                return Ok(false);
            }
        }
        self.ramp.reset();
        Ok(true)
    }

    fn send(
        &mut self,
        cmd: &Segment,
        drive: &mut Drive<'_>,
        stop: &StopHandle,
        report: &mut ExecutionReport,
    ) -> Result<bool> {
        if stop.is_raised() {
            return Ok(false);
        }
        drive.watchdog.feed();
        let outcome = drive.body.command(cmd)?;
        report.commands += 1;
        report.commanded_s += outcome.executed_s;
        if outcome.preempted || stop.is_raised() {
            return Ok(false);
        }
        if outcome.collided {
            report.collisions += 1;
            self.ramp.reset();
            return Ok(false);
        }
        Ok(true)
    }
}

fn is_zero_velocity(s: &Segment) -> bool {
    s.vx == 0.0 && s.vy == 0.0 && s.wz == 0.0 && s.vz == 0.0 && s.pitch_rate == 0.0
}

fn run_skill(action: &Action, skills: &mut dyn Skills) -> Result<SkillOutcome> {
    match action {
        Action::Speech(s) => skills.speak(s),
        Action::Interaction(i) => skills.interact(i),
        Action::Manipulation(m) => skills.manipulate(m),
        Action::Motion(_) | Action::Stop => Ok(SkillOutcome::failed("not a skill action")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{RecordingBody, RecordingSkills};

    fn run(text: &str, body: &mut RecordingBody, skills: &mut RecordingSkills) -> ExecutionReport {
        let mut ex = Executor::new(ExecutorConfig::default()).unwrap();
        let watchdog = ex.watchdog(body.stop_handle());
        let actions = ego_action::parse(text).unwrap();
        ex.execute(
            &actions,
            &mut Drive {
                body,
                skills,
                watchdog: &watchdog,
            },
        )
        .unwrap()
    }

    #[test]
    fn commands_obey_the_limits_and_the_plan_ends_stopped() {
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        let r = run(
            "Turn left 90 degrees; Move forward 2.0 meters",
            &mut body,
            &mut skills,
        );
        let l = SafetyLimits::default();
        let mut prev = Segment::default();
        for c in &body.commands {
            assert!(c.duration <= l.max_command_s + 1e-12);
            assert!(c.vx.abs() <= l.max_vx + 1e-12 && c.wz.abs() <= l.max_wz + 1e-12);
            assert!((c.vx - prev.vx).abs() <= l.max_accel * c.duration + 1e-9);
            assert!((c.wz - prev.wz).abs() <= l.max_yaw_accel * c.duration + 1e-9);
            prev = *c;
        }
        assert!(
            prev.vx.abs() < 1e-9 && prev.wz.abs() < 1e-9,
            "the last command is at rest"
        );
        assert_eq!(body.stops, [StopCause::PlanDone]);
        assert_eq!(r.commands, body.commands.len());
        assert!(r.ending.is_none() && r.preempted.is_none());
    }

    #[test]
    fn ramped_execution_keeps_the_planned_displacement() {
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        run("Move forward 2.0 meters", &mut body, &mut skills);
        assert!(
            (body.odo.pose_in_odom.x - 2.0).abs() < 0.02,
            "x = {}",
            body.odo.pose_in_odom.x
        );
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        run("Turn left 90 degrees", &mut body, &mut skills);
        assert!(
            (body.odo.pose_in_odom.yaw - std::f64::consts::FRAC_PI_2).abs() < 0.02,
            "yaw = {}",
            body.odo.pose_in_odom.yaw
        );
    }

    #[test]
    fn stop_ends_the_decision_and_skips_the_rest() {
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        let r = run(
            "Stop and no action; Move forward 1 meter",
            &mut body,
            &mut skills,
        );
        assert_eq!(r.ending, Some(StopCause::PolicyStop));
        assert!(body.commands.is_empty());
    }

    #[test]
    fn a_final_nla_is_an_implicit_stop_and_a_middle_one_is_not() {
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        let r = run(
            "Move forward 0.3 m; Say hi to the man",
            &mut body,
            &mut skills,
        );
        assert_eq!(r.ending, Some(StopCause::TerminalAction));
        assert_eq!(skills.0, ["preset say_hi"]);
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        let r = run("Ask \"Where?\"; Move forward 0.3 m", &mut body, &mut skills);
        assert!(r.ending.is_none());
        assert_eq!(skills.0, ["speak ask Where?"]);
        assert_eq!(r.skills[0].route, Route::Speech);
    }

    #[test]
    fn the_body_is_still_before_a_skill_runs() {
        let (mut body, mut skills) = (RecordingBody::default(), RecordingSkills::default());
        let r = run("Move forward 1 m; Pick up the cup", &mut body, &mut skills);
        let last = body.commands.last().unwrap();
        assert!(last.vx.abs() < 1e-9);
        assert!(!r.skills[0].outcome.success);
        assert_eq!(r.skills[0].outcome.reason, "nothing to grab");
    }

    #[test]
    fn a_collision_drops_the_rest_of_the_plan() {
        let mut body = RecordingBody {
            collide_after: Some(3),
            ..RecordingBody::default()
        };
        let mut skills = RecordingSkills::default();
        let r = run("Move forward 2 m; Pick up the cup", &mut body, &mut skills);
        assert_eq!(r.collisions, 1);
        assert_eq!(body.commands.len(), 4);
        assert!(skills.0.is_empty());
        assert_eq!(body.stops, [StopCause::PlanDone]);
    }

    #[test]
    fn a_stop_request_preempts_a_running_segment() {
        let mut body = RecordingBody {
            block_on: Some(3),
            ..RecordingBody::default()
        };
        let handle = body.stop_handle();
        let operator = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            handle.raise(StopCause::Requested("operator".into()));
        });
        let mut skills = RecordingSkills::default();
        let r = run("Move forward 2 m; Pick up the cup", &mut body, &mut skills);
        operator.join().unwrap();
        assert_eq!(r.preempted, Some(StopCause::Requested("operator".into())));
        assert_eq!(body.stops, [StopCause::Requested("operator".into())]);
        assert_eq!(body.commands.len(), 3);
        assert!(skills.0.is_empty());
    }

    /// Skills that raise the body's stop during the first one (an operator pressing
    /// stop while the robot speaks).
    struct RaisingSkills {
        done: RecordingSkills,
        handle: StopHandle,
    }

    impl Skills for RaisingSkills {
        fn speak(&mut self, s: &ego_action::Speech) -> Result<crate::SkillOutcome> {
            self.handle.raise(StopCause::Requested("operator".into()));
            self.done.speak(s)
        }
        fn interact(&mut self, i: &ego_action::Interaction) -> Result<crate::SkillOutcome> {
            self.done.interact(i)
        }
        fn manipulate(&mut self, m: &ego_action::Manipulation) -> Result<crate::SkillOutcome> {
            self.done.manipulate(m)
        }
    }

    #[test]
    fn a_stop_raised_while_the_body_rests_keeps_the_next_skill_from_starting() {
        let mut body = RecordingBody::default();
        let mut skills = RaisingSkills {
            done: RecordingSkills::default(),
            handle: body.stop_handle(),
        };
        let mut ex = Executor::new(ExecutorConfig::default()).unwrap();
        let watchdog = ex.watchdog(body.stop_handle());
        let actions = ego_action::parse("Ask \"Where?\"; Say hi to the man").unwrap();
        let r = ex
            .execute(
                &actions,
                &mut Drive {
                    body: &mut body,
                    skills: &mut skills,
                    watchdog: &watchdog,
                },
            )
            .unwrap();
        assert_eq!(
            skills.done.0,
            ["speak ask Where?"],
            "no preset after the stop"
        );
        assert_eq!(r.preempted, Some(StopCause::Requested("operator".into())));
        assert_eq!(body.stops, [StopCause::Requested("operator".into())]);
        assert!(!body.handle.is_raised(), "taken for the next plan");
    }

    #[test]
    fn the_watchdog_stops_a_body_whose_command_hangs() {
        let mut body = RecordingBody {
            block_on: Some(2),
            ..RecordingBody::default()
        };
        let mut skills = RecordingSkills::default();
        let r = run("Move forward 2 m", &mut body, &mut skills);
        assert_eq!(r.preempted, Some(StopCause::Watchdog));
        assert_eq!(body.stops, [StopCause::Watchdog]);
        assert_eq!(
            body.commands.len(),
            2,
            "nothing is sent after the watchdog fired"
        );
        assert!(
            !body.handle.is_raised(),
            "the flag is cleared for the next plan"
        );
    }
}

//! The agent loop: capture → episode memory → sample → policy → parse →
//! plan → execute, until `Stop and no action`, a terminal NLA, a stop, or the
//! step limit. Every step is recorded.

use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use ego_action::Action;
use ego_context::{EpisodeMemory, ImageOptions, Sample};
use ego_policy::{CameraImage, Decision, FrameStep, Policy};
use serde::{Deserialize, Serialize};

use crate::budget::Truncation;
use crate::error::{Error, Result, check_range, error_chain};
use crate::executor::{Drive, ExecutionReport, Executor, ExecutorConfig, SkillRecord};
use crate::segment::Segment;
use crate::stop::StopCause;
use crate::traits::{Body, Camera, Odometry, Skills};
use crate::watchdog::Watchdog;

/// Agent settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Decisions before the episode is cut off.
    pub max_steps: u32,
    /// The longest a decision may take, seconds; then the body stops and the
    /// episode ends.
    pub decide_timeout_s: f64,
    /// The oldest camera frame the agent acts on, seconds.
    pub max_frame_age_s: f64,
    /// The oldest decision the agent acts on, seconds from its frame's capture to the
    /// decision's arrival: a slow answer is about a world that has moved on.
    pub max_decision_age_s: f64,
    /// The executor.
    pub executor: ExecutorConfig,
}

impl Default for AgentConfig {
    fn default() -> AgentConfig {
        AgentConfig {
            max_steps: 40,
            decide_timeout_s: 30.0,
            max_frame_age_s: 1.0,
            max_decision_age_s: 5.0,
            executor: ExecutorConfig::default(),
        }
    }
}

/// Where the time of one step went, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepTimings {
    /// Getting the frame.
    pub capture_ms: f64,
    /// Memory and sample (resize, encode).
    pub context_ms: f64,
    /// The policy's decision.
    pub decide_ms: f64,
    /// Planning segments.
    pub plan_ms: f64,
    /// Executing on the body and skills.
    pub execute_ms: f64,
}

/// Everything one decision step did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step number from 0.
    pub step: u32,
    /// The camera frame decided on.
    pub frame_id: u64,
    /// Its capture time, seconds.
    pub frame_t: f64,
    /// The model's raw text (empty when it failed).
    pub raw: String,
    /// The actions executed, canonical text: the parsed answer within the
    /// decision budget.
    pub actions: Vec<String>,
    /// Set when the answer was cut to the decision budget: which limit, how
    /// many actions ran and were dropped, which motion was shortened.
    #[serde(default)]
    pub truncated: Option<Truncation>,
    /// Why the text could not be used, if it could not.
    pub error: Option<String>,
    /// The planned segments.
    pub segments: Vec<Segment>,
    /// Commands sent to the body.
    pub commands: usize,
    /// Odometry before executing.
    pub pose_before: Odometry,
    /// Odometry after executing.
    pub pose_after: Odometry,
    /// Collisions during this step.
    pub collisions: u32,
    /// Skill calls and what they resolved to.
    pub events: Vec<SkillRecord>,
    /// Set on the step that stopped the body for a reason other than the end
    /// of its plan.
    pub stop: Option<StopCause>,
    /// Time per phase.
    pub timings: StepTimings,
}

/// The outcome of one episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The instruction.
    pub instruction: String,
    /// Every step.
    pub steps: Vec<StepRecord>,
    /// Why the episode ended.
    pub end: StopCause,
    /// Whether the policy ended it (Stop or a terminal NLA).
    pub ended_by_policy: bool,
}

impl EpisodeRecord {
    /// The NLA the episode is judged on: the last non-stop NLA, else
    /// `Stop and no action` if the policy stopped, else empty.
    pub fn final_nla(&self) -> String {
        let nlas = self
            .steps
            .iter()
            .flat_map(|s| s.events.iter().map(|e| e.action.clone()));
        nlas.last().unwrap_or_else(|| {
            if self.end == StopCause::PolicyStop {
                ego_action::STOP_TEXT.to_string()
            } else {
                String::new()
            }
        })
    }

    /// Collisions over the episode.
    pub fn collisions(&self) -> u32 {
        self.steps.iter().map(|s| s.collisions).sum()
    }
}

/// The parts the agent drives.
pub struct AgentIo<'a> {
    /// The body.
    pub body: &'a mut dyn Body,
    /// The head camera.
    pub camera: &'a mut dyn Camera,
    /// The skills.
    pub skills: &'a mut dyn Skills,
}

/// What the agent asks of its policy thread.
enum Request {
    /// A new episode with its seed.
    Begin(u64),
    /// The next decision.
    Decide(Input),
}

/// What a decision is made from: the sample, or (for a policy keeping the episode
/// itself) the newest frame.
enum Input {
    Sample(Sample),
    Frame(FrameStep),
}

/// One episode's state in the agent: the memory samples are built from, or, for a
/// frame-driven policy, the count of frames and the actions since the last one.
struct EpisodeState {
    memory: EpisodeMemory,
    instruction: Arc<str>,
    frames: u64,
    executed: Option<String>,
}

/// A policy on its own thread, so a decision that hangs can be abandoned.
struct PolicyWorker {
    requests: Sender<Request>,
    answers: Receiver<ego_policy::Result<Decision>>,
    busy: bool,
}

impl PolicyWorker {
    fn start(mut policy: Box<dyn Policy + Send>) -> PolicyWorker {
        let (requests, rx) = mpsc::channel::<Request>();
        let (tx, answers) = mpsc::channel();
        // Detached on purpose: a hung policy cannot be cancelled, only left.
        std::thread::spawn(move || {
            for request in rx {
                match request {
                    Request::Begin(seed) => policy.begin_episode(seed),
                    Request::Decide(input) => {
                        let decision = match &input {
                            Input::Sample(sample) => policy.decide(sample),
                            Input::Frame(step) => policy.decide_frame(step),
                        };
                        if tx.send(decision).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        PolicyWorker {
            requests,
            answers,
            busy: false,
        }
    }

    fn decide(
        &mut self,
        input: Input,
        timeout: Duration,
    ) -> std::result::Result<Decision, StopCause> {
        if self.busy {
            return Err(StopCause::PolicyTimeout);
        }
        if self.requests.send(Request::Decide(input)).is_err() {
            return Err(StopCause::PolicyError("the policy thread ended".into()));
        }
        match self.answers.recv_timeout(timeout) {
            Ok(Ok(d)) => Ok(d),
            Ok(Err(e)) => Err(StopCause::PolicyError(error_chain(&e))),
            Err(RecvTimeoutError::Timeout) => {
                self.busy = true;
                Err(StopCause::PolicyTimeout)
            }
            Err(RecvTimeoutError::Disconnected) => {
                Err(StopCause::PolicyError("the policy thread panicked".into()))
            }
        }
    }
}

/// Runs episodes: one policy, one executor.
pub struct Agent {
    config: AgentConfig,
    executor: Executor,
    worker: PolicyWorker,
    images: ImageOptions,
    /// The policy decides from frames ([`Policy::wants_frames`]): no samples are built.
    frames: bool,
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

impl Agent {
    /// An agent deciding with `policy`.
    pub fn new(config: AgentConfig, policy: Box<dyn Policy + Send>) -> Result<Agent> {
        check_range("decide_timeout_s", config.decide_timeout_s, 0.001, 86_400.0)?;
        check_range("max_frame_age_s", config.max_frame_age_s, 0.001, 3_600.0)?;
        check_range(
            "max_decision_age_s",
            config.max_decision_age_s,
            0.001,
            86_400.0,
        )?;
        if !(1..=100_000).contains(&config.max_steps) {
            return Err(Error::OutOfRange {
                field: "max_steps",
                value: f64::from(config.max_steps),
                min: 1.0,
                max: 100_000.0,
            });
        }
        let frames = policy.wants_frames();
        Ok(Agent {
            config,
            executor: Executor::new(config.executor)?,
            worker: PolicyWorker::start(policy),
            images: ImageOptions::default(),
            frames,
        })
    }

    /// Uses `clock` for the executor's watchdog (a simulated world's time in
    /// simulated episodes; the system clock by default).
    #[must_use]
    pub fn with_clock(mut self, clock: std::sync::Arc<dyn crate::clock::Clock>) -> Agent {
        self.executor = self.executor.with_clock(clock);
        self
    }

    /// Uses these image options for the episode memory.
    #[must_use]
    pub fn with_image_options(mut self, images: ImageOptions) -> Agent {
        self.images = images;
        self
    }

    /// Runs one episode; the policy gets `seed` first (a sampling policy
    /// derives each step's seed from it). `on_step` sees each step as it is
    /// recorded (for live output). Driver errors end the episode with the body
    /// stopped and are recorded as a fault, not returned: the record is never
    /// lost.
    pub fn run(
        &mut self,
        instruction: &str,
        seed: u64,
        io: &mut AgentIo<'_>,
        on_step: &mut dyn FnMut(&StepRecord),
    ) -> EpisodeRecord {
        // A worker that is gone shows at the first decision, as a policy error.
        let _ = self.worker.requests.send(Request::Begin(seed));
        let watchdog = self.executor.watchdog(io.body.stop_handle());
        let mut episode = EpisodeState {
            memory: EpisodeMemory::with_options(instruction, self.images.clone()),
            instruction: instruction.into(),
            frames: 0,
            executed: None,
        };
        let mut steps = Vec::new();
        let mut end = StopCause::StepLimit;
        let mut by_policy = false;
        for step in 0..self.config.max_steps {
            match self.step(step, &mut episode, io, &watchdog) {
                Ok((record, outcome)) => {
                    on_step(&record);
                    steps.push(record);
                    if let Some((cause, policy)) = outcome {
                        end = cause;
                        by_policy = policy;
                        break;
                    }
                }
                Err((record, cause)) => {
                    // Stop first, whatever failed; a failing stop is recorded too.
                    let cause = match io.body.stop(&cause) {
                        Ok(()) => cause,
                        Err(e) => StopCause::Fault(format!(
                            "{cause}; and the stop failed: {}",
                            error_chain(&e)
                        )),
                    };
                    let mut record = *record;
                    record.stop = Some(cause.clone());
                    on_step(&record);
                    steps.push(record);
                    end = cause;
                    break;
                }
            }
        }
        if end == StopCause::StepLimit
            && let Err(e) = io.body.stop(&StopCause::StepLimit)
        {
            end = StopCause::Fault(format!(
                "step limit; and the stop failed: {}",
                error_chain(&e)
            ));
        }
        match &end {
            StopCause::PolicyStop | StopCause::TerminalAction | StopCause::StepLimit => {
                tracing::info!(cause = %end, steps = steps.len(), "episode ended, body stopped");
            }
            cause => {
                tracing::warn!(%cause, steps = steps.len(), "episode ended early, body stopped");
            }
        }
        EpisodeRecord {
            instruction: instruction.to_string(),
            steps,
            end,
            ended_by_policy: by_policy,
        }
    }

    /// What the policy decides from: the sample of the memory with the new frame, or the
    /// frame itself for a policy that keeps the episode.
    fn input(
        &self,
        episode: &mut EpisodeState,
        t: f64,
        image: Arc<image::RgbImage>,
        jpeg: Option<Arc<[u8]>>,
    ) -> std::result::Result<Input, ego_context::Error> {
        if self.frames {
            let image = match jpeg {
                Some(jpeg) => CameraImage::Jpeg(jpeg),
                None => CameraImage::Pixels(image),
            };
            let step = FrameStep {
                instruction: Arc::clone(&episode.instruction),
                index: episode.frames,
                t,
                image,
                executed: episode.executed.take(),
            };
            episode.frames += 1;
            return Ok(Input::Frame(step));
        }
        episode.memory.push_frame(t, image)?;
        Ok(Input::Sample(episode.memory.sample()?))
    }

    /// Records the actions executed after the newest frame.
    fn remember(
        &self,
        episode: &mut EpisodeState,
        executed: &[Action],
    ) -> std::result::Result<(), ego_context::Error> {
        if self.frames {
            episode.executed = Some(ego_action::print(executed));
            return Ok(());
        }
        episode.memory.record_actions(executed)?;
        // Keeps the episode's memory at one small JPEG per old frame.
        episode.memory.compact().map(drop)
    }

    /// One step. `Ok((record, Some(end)))` ends the episode normally; `Err`
    /// carries the partial record and the cause to stop with.
    #[allow(clippy::type_complexity)] // private: the step's two ways out
    fn step(
        &mut self,
        step: u32,
        episode: &mut EpisodeState,
        io: &mut AgentIo<'_>,
        watchdog: &Watchdog,
    ) -> std::result::Result<(StepRecord, Option<(StopCause, bool)>), (Box<StepRecord>, StopCause)>
    {
        let mut rec = StepRecord {
            step,
            frame_id: 0,
            frame_t: 0.0,
            raw: String::new(),
            actions: Vec::new(),
            truncated: None,
            error: None,
            segments: Vec::new(),
            commands: 0,
            pose_before: Odometry::default(),
            pose_after: Odometry::default(),
            collisions: 0,
            events: Vec::new(),
            stop: None,
            timings: StepTimings::default(),
        };
        let fault = |rec: &StepRecord, e: &(dyn std::error::Error + 'static)| {
            (Box::new(rec.clone()), StopCause::Fault(error_chain(e)))
        };

        let t = Instant::now();
        let frame = io.camera.capture().map_err(|e| fault(&rec, &e))?;
        rec.frame_id = frame.id;
        rec.frame_t = frame.t;
        rec.timings.capture_ms = ms(t.elapsed());
        let age = io.body.now() - frame.t;
        if age > self.config.max_frame_age_s {
            let e = Error::StaleFrame {
                frame_id: frame.id,
                age_s: age,
                limit_s: self.config.max_frame_age_s,
            };
            return Err(fault(&rec, &e));
        }

        let t = Instant::now();
        let input = self
            .input(episode, frame.t, frame.image, frame.jpeg)
            .map_err(|e| fault(&rec, &e))?;
        rec.timings.context_ms = ms(t.elapsed());

        let t = Instant::now();
        let decision = self
            .worker
            .decide(input, Duration::from_secs_f64(self.config.decide_timeout_s));
        rec.timings.decide_ms = ms(t.elapsed());
        let decision = decision.map_err(|cause| (Box::new(rec.clone()), cause))?;
        rec.raw.clone_from(&decision.raw);
        let age = io.body.now() - frame.t;
        if age > self.config.max_decision_age_s {
            let e = Error::StaleDecision {
                frame_id: frame.id,
                age_s: age,
                limit_s: self.config.max_decision_age_s,
            };
            return Err(fault(&rec, &e));
        }
        let actions: Vec<Action> = match decision.parsed {
            Ok(a) => a,
            Err(e) => {
                rec.error = Some(e.to_string());
                return Err((Box::new(rec), StopCause::Unusable(e.to_string())));
            }
        };

        rec.pose_before = io.body.odometry().map_err(|e| fault(&rec, &e))?;
        let t = Instant::now();
        let mut drive = Drive {
            body: &mut *io.body,
            skills: &mut *io.skills,
            watchdog,
        };
        let report: ExecutionReport = match self.executor.execute(&actions, &mut drive) {
            Ok(report) => report,
            Err(e) => {
                // Where the body was when it failed (and how it leaned) is part of the record.
                if let Ok(after) = io.body.odometry() {
                    rec.pose_after = after;
                }
                return Err(fault(&rec, &e));
            }
        };
        rec.actions = report.executed.iter().map(ToString::to_string).collect();
        rec.truncated = report.truncation;
        self.remember(episode, &report.executed)
            .map_err(|e| fault(&rec, &e))?;
        rec.timings.plan_ms = report.plan_ms;
        rec.timings.execute_ms = ms(t.elapsed()) - report.plan_ms;
        rec.segments = report.planned;
        rec.commands = report.commands;
        rec.collisions = report.collisions;
        rec.events = report.skills;
        rec.pose_after = io.body.odometry().map_err(|e| fault(&rec, &e))?;
        if let Some(cause) = report.preempted {
            rec.stop = Some(cause.clone());
            return Ok((rec, Some((cause, false))));
        }
        Ok(match report.ending {
            Some(cause) => {
                rec.stop = Some(cause.clone());
                (rec, Some((cause, true)))
            }
            None => (rec, None),
        })
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use ego_policy::ScriptedPolicy;

    use super::*;
    use crate::testkit::{ClockCamera, RecordingBody, RecordingSkills};

    struct HangingPolicy;

    impl Policy for HangingPolicy {
        fn model(&self) -> &'static str {
            "hangs"
        }
        fn decide(&mut self, _sample: &Sample) -> ego_policy::Result<Decision> {
            std::thread::sleep(Duration::from_secs(30));
            Err(ego_policy::Error::Config("never".into()))
        }
    }

    fn run_with(
        policy: Box<dyn Policy + Send>,
        config: AgentConfig,
        lag_s: f64,
    ) -> (EpisodeRecord, RecordingBody) {
        let clock = Arc::new(Mutex::new(0.0));
        let mut body = RecordingBody {
            clock: Arc::clone(&clock),
            ..RecordingBody::default()
        };
        let mut camera = ClockCamera {
            clock,
            next_id: 0,
            lag_s,
        };
        let mut skills = RecordingSkills::default();
        let mut agent = Agent::new(config, policy).unwrap();
        let mut seen = 0;
        let record = agent.run(
            "Approach the man and say hi",
            7,
            &mut AgentIo {
                body: &mut body,
                camera: &mut camera,
                skills: &mut skills,
            },
            &mut |_| seen += 1,
        );
        assert_eq!(seen, record.steps.len());
        (record, body)
    }

    /// A policy that keeps its episode itself: it records the frames it is handed.
    struct FramePolicy {
        seen: Arc<Mutex<Vec<FrameStep>>>,
        answers: Vec<&'static str>,
    }

    impl Policy for FramePolicy {
        fn model(&self) -> &'static str {
            "frames"
        }
        fn decide(&mut self, _sample: &Sample) -> ego_policy::Result<Decision> {
            panic!("a frame policy is never handed a sample");
        }
        fn wants_frames(&self) -> bool {
            true
        }
        fn decide_frame(&mut self, step: &FrameStep) -> ego_policy::Result<Decision> {
            let mut seen = self.seen.lock().unwrap();
            let text = self.answers[seen.len()];
            seen.push(step.clone());
            Ok(Decision::from_text(
                "frames",
                text,
                Duration::ZERO,
                Duration::ZERO,
                1,
            ))
        }
    }

    #[test]
    fn a_frame_policy_gets_each_frame_and_the_actions_executed_since_the_last() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let policy = FramePolicy {
            seen: Arc::clone(&seen),
            answers: vec![
                "Move forward 0.5 m",
                "Turn left 30 degrees; Look down 10 degrees",
                "Say hi to the man",
            ],
        };
        let (r, _) = run_with(Box::new(policy), AgentConfig::default(), 0.0);
        assert_eq!(r.end, StopCause::TerminalAction);
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 3);
        assert_eq!(seen.iter().map(|s| s.index).collect::<Vec<_>>(), [0, 1, 2]);
        assert_eq!(seen[0].executed, None);
        assert_eq!(
            seen[1].executed.as_deref(),
            Some("Move forward 0.50 meters")
        );
        assert_eq!(
            seen[2].executed.as_deref(),
            Some("Turn left 30.0 degrees; Look down 10.0 degrees")
        );
        assert_eq!(&*seen[0].instruction, "Approach the man and say hi");
        assert!(seen.windows(2).all(|w| w[0].t <= w[1].t));
        // The test camera sends pixels, no JPEG: they are handed over as pixels.
        assert!(matches!(seen[0].image, CameraImage::Pixels(_)));
    }

    #[test]
    fn a_scripted_episode_ends_on_its_terminal_nla() {
        let policy = ScriptedPolicy::new(
            "s",
            [
                "Move forward 0.5 m",
                "Turn left 30 degrees; Say hi to the man",
            ],
        );
        let (r, body) = run_with(Box::new(policy), AgentConfig::default(), 0.0);
        assert_eq!(r.steps.len(), 2);
        assert!(r.ended_by_policy);
        assert_eq!(r.end, StopCause::TerminalAction);
        assert_eq!(r.final_nla(), "Say hi to the man");
        assert_eq!(r.steps[0].actions, ["Move forward 0.50 meters"]);
        assert!((r.steps[0].pose_after.pose_in_odom.x - 0.5).abs() < 0.02);
        assert_eq!(r.steps[1].frame_id, 2);
        assert_eq!(body.stops.last(), Some(&StopCause::TerminalAction));
    }

    #[test]
    fn the_step_limit_ends_an_episode_that_never_stops() {
        let policy = ScriptedPolicy::new("s", ["Turn left 10 degrees"; 5]);
        let config = AgentConfig {
            max_steps: 3,
            ..AgentConfig::default()
        };
        let (r, _) = run_with(Box::new(policy), config, 0.0);
        assert_eq!(r.steps.len(), 3);
        assert_eq!(r.end, StopCause::StepLimit);
        assert!(!r.ended_by_policy);
        assert_eq!(r.final_nla(), "");
    }

    #[test]
    fn a_hanging_policy_stops_the_body_and_ends_the_episode() {
        let config = AgentConfig {
            decide_timeout_s: 0.2,
            ..AgentConfig::default()
        };
        let t = Instant::now();
        let (r, body) = run_with(Box::new(HangingPolicy), config, 0.0);
        assert!(t.elapsed() < Duration::from_secs(10));
        assert_eq!(r.end, StopCause::PolicyTimeout);
        assert_eq!(body.stops, [StopCause::PolicyTimeout]);
        assert!(body.commands.is_empty(), "never moves without a decision");
        assert_eq!(r.steps[0].stop, Some(StopCause::PolicyTimeout));
    }

    #[test]
    fn unparsed_output_never_moves_the_robot() {
        let policy = ScriptedPolicy::new("s", ["Turn left some degrees; Move forward 1 m"]);
        let (r, body) = run_with(Box::new(policy), AgentConfig::default(), 0.0);
        assert!(matches!(r.end, StopCause::Unusable(_)), "{:?}", r.end);
        assert!(body.commands.is_empty());
        assert!(
            r.steps[0]
                .error
                .as_deref()
                .is_some_and(|e| e.contains("unreadable magnitude"))
        );
        assert_eq!(r.steps[0].raw, "Turn left some degrees; Move forward 1 m");
    }

    #[test]
    fn a_policy_error_stops_the_body() {
        let policy = ScriptedPolicy::new("s", Vec::<String>::new());
        let (r, body) = run_with(Box::new(policy), AgentConfig::default(), 0.0);
        assert!(matches!(r.end, StopCause::PolicyError(_)), "{:?}", r.end);
        assert!(body.commands.is_empty());
        assert_eq!(body.stops.len(), 1);
    }

    #[test]
    fn a_stale_frame_stops_the_loop() {
        let policy = ScriptedPolicy::new("s", ["Move forward 0.5 m"; 3]);
        let (r, body) = run_with(Box::new(policy), AgentConfig::default(), 5.0);
        assert!(
            matches!(&r.end, StopCause::Fault(e) if e.contains("stale")),
            "{:?}",
            r.end
        );
        assert!(body.commands.is_empty());
    }

    /// Answers `Move forward 1 m` after `think_s` seconds of the shared clock.
    struct SlowPolicy {
        clock: Arc<Mutex<f64>>,
        think_s: f64,
    }

    impl Policy for SlowPolicy {
        fn model(&self) -> &'static str {
            "slow"
        }
        fn decide(&mut self, _sample: &Sample) -> ego_policy::Result<Decision> {
            *self.clock.lock().unwrap() += self.think_s;
            Ok(Decision::from_text(
                "slow",
                "Move forward 1 m",
                Duration::ZERO,
                Duration::ZERO,
                1,
            ))
        }
    }

    #[test]
    fn a_decision_that_comes_too_long_after_its_frame_never_moves_the_robot() {
        for (think_s, moves) in [(4.9, true), (5.1, false)] {
            let clock = Arc::new(Mutex::new(0.0));
            let mut body = RecordingBody {
                clock: Arc::clone(&clock),
                ..RecordingBody::default()
            };
            let mut camera = ClockCamera {
                clock: Arc::clone(&clock),
                next_id: 0,
                lag_s: 0.0,
            };
            let config = AgentConfig {
                max_steps: 1,
                ..AgentConfig::default()
            };
            let policy = SlowPolicy { clock, think_s };
            let mut agent = Agent::new(config, Box::new(policy)).unwrap();
            let r = agent.run(
                "Walk to the door",
                7,
                &mut AgentIo {
                    body: &mut body,
                    camera: &mut camera,
                    skills: &mut RecordingSkills::default(),
                },
                &mut |_| {},
            );
            assert_eq!(!body.commands.is_empty(), moves, "{think_s} s: {:?}", r.end);
            if !moves {
                assert!(
                    matches!(&r.end, StopCause::Fault(e) if e.contains("stale decision")),
                    "{:?}",
                    r.end
                );
                assert_eq!(r.steps[0].raw, "Move forward 1 m", "the answer is recorded");
            }
        }
        let bad = AgentConfig {
            max_decision_age_s: f64::NAN,
            ..AgentConfig::default()
        };
        assert!(Agent::new(bad, Box::new(HangingPolicy)).is_err());
    }

    #[test]
    fn records_serialize() {
        let policy = ScriptedPolicy::new("s", ["Stop and no action"]);
        let (r, _) = run_with(Box::new(policy), AgentConfig::default(), 0.0);
        assert_eq!(r.end, StopCause::PolicyStop);
        assert_eq!(r.final_nla(), "Stop and no action");
        let j = serde_json::to_string(&r.steps[0]).unwrap();
        assert!(
            j.contains("\"timings\"") && j.contains("\"decide_ms\""),
            "{j}"
        );
        let back: StepRecord = serde_json::from_str(&j).unwrap();
        assert_eq!(back, r.steps[0]);
    }
}

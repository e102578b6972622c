//! `egoactor run --robot g1`: an episode on a real Unitree G1, or with
//! `--dry-run --actions TEXT` the requests it would send, printed one JSON
//! object per line without touching a network.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use ego_g1::{
    ArmConfig, BodyConfig, DdsNetwork, DdsRpc, Espeak, G1ArmHand, G1Body, G1DataConfig, G1Skills,
    Gr00tClient, Gr00tManipulator, Head, ImageServerCamera, LineHead, LowStatePosture, Mute,
    NoHead, PresetTable, Recorder, Rpc, Speaker, VoiceService, g1_executor_config,
};
use ego_runtime::{
    Agent, AgentConfig, AgentIo, Body, Clock, Drive, Executor, ManualClock, SystemClock,
};

use super::bounds::in_range;
use super::episode_args::{AgentArgs, PolicyArgs};

/// Options of the robot path of `egoactor run`.
#[derive(clap::Args, Debug)]
pub struct RobotArgs {
    /// Drive a robot instead of the simulator: g1 (a Unitree G1 over DDS).
    #[arg(long, value_name = "ROBOT")]
    pub robot: Option<String>,
    /// Print the requests the robot would get (one JSON object per line), send nothing.
    #[arg(long, requires = "robot", requires = "actions")]
    pub dry_run: bool,
    /// The action text to execute with --dry-run, e.g. "Turn left 30.0 degrees; Say hi to the boy".
    #[arg(long, value_name = "TEXT", requires = "dry_run")]
    pub actions: Option<String>,
    /// The instruction for a robot episode.
    #[arg(long, value_name = "TEXT")]
    pub instruction: Option<String>,
    /// DDS domain of the robot (the G1 uses 0).
    #[arg(long, default_value_t = 0)]
    pub domain: u16,
    /// The network interface wired to the robot (e.g. enp3s0, on 192.168.123.0/24):
    /// DDS discovery and multicast use only its addresses. Default: every interface.
    #[arg(long, value_name = "NAME")]
    pub interface: Option<String>,
    /// Name of the loco service: auto (probe which answers), sport or loco. The robot's
    /// firmware decides it (`ai_sport` 8.2 and later answer on sport), not the SDK.
    #[arg(long, default_value = "auto", value_parser = ["auto", "sport", "loco"])]
    pub loco_service: String,
    /// Arm the body: without it every motion command is refused.
    #[arg(long)]
    pub enable: bool,
    /// FSM modes in which the robot counts as walking: 500 (`unitree_sdk2`'s
    /// `G1LocoClient::Start`) and 501 (reported while walking after it); add 801 for
    /// walk-run mode. `--enable` refuses a robot in any other mode; 0-4 (zero torque,
    /// damp, squat, sit, stand up) are refused here.
    #[arg(long, value_name = "IDS", value_delimiter = ',', default_values_t = ego_g1::DEFAULT_WALKING_FSM,
          value_parser = clap::value_parser!(i64).range(5..=100_000))]
    pub walking_fsm: Vec<i64>,
    /// The most the body may lean from upright while walking, degrees (its IMU on
    /// `rt/lowstate`): past it the body is stopped and disarmed; with no IMU reading
    /// younger than 0.5 s it is stopped.
    #[arg(long, default_value_t = 25.0, value_parser = in_range(1.0, 60.0))]
    pub max_tilt_deg: f64,
    /// The G1 image server, e.g. <tcp://192.168.123.164:5555>, or a V4L2 device
    /// (/dev/video0; needs a build with `--features v4l2`).
    #[arg(long, value_name = "URL")]
    pub camera: Option<String>,
    /// A device or file the head's pitch targets are written to (JSON lines); none: Look is a no-op.
    #[arg(long, value_name = "PATH")]
    pub head_device: Option<PathBuf>,
    /// Speech backend: espeak (espeak-ng on this computer), voice (the G1 voice service) or none.
    #[arg(long, default_value = "espeak")]
    pub speech: String,
    /// Preset table (TOML, `[[preset.<id>]]` steps) replacing the default one.
    #[arg(long, value_name = "FILE")]
    pub presets: Option<PathBuf>,
    /// How long to wait for each reply from the robot, seconds; a later reply stops the body.
    #[arg(long, default_value_t = 0.25, value_parser = in_range(0.01, 5.0))]
    pub rpc_timeout: f64,
    /// The GR00T N1.5 inference server for manipulation (e.g. <tcp://192.168.123.222:5555>,
    /// `unitree_g1` data config). Its action chunks drive the arms (`rt/arm_sdk`) and the Dex3-1
    /// hands, once `--enable` arms the robot; without it, manipulation commands report failure.
    #[arg(long, value_name = "URL")]
    pub gr00t: Option<String>,
    /// Action chunks run per manipulation command (each up to 16 rows at --gr00t-hz).
    #[arg(long, default_value_t = 8, requires = "gr00t",
        value_parser = clap::value_parser!(u32).range(1..=100))]
    pub gr00t_chunks: u32,
    /// Rows of an action chunk per second (the rate the policy's data was recorded at).
    #[arg(long, default_value_t = 30.0, requires = "gr00t", value_parser = in_range(1.0, 200.0))]
    pub gr00t_hz: f64,
    /// Rows executed from each 16-row chunk before asking again (NVIDIA's examples run 12).
    #[arg(long, default_value_t = 16, requires = "gr00t",
        value_parser = clap::value_parser!(u32).range(1..=64))]
    pub gr00t_steps: u32,
    /// How long to wait for each GR00T answer, seconds.
    #[arg(long, default_value_t = 5.0, requires = "gr00t", value_parser = in_range(0.1, 60.0))]
    pub gr00t_timeout: f64,
    /// Fastest an arm joint's command may move, rad/s.
    #[arg(long, default_value_t = 1.5, requires = "gr00t", value_parser = in_range(0.01, 3.0))]
    pub arm_max_speed: f64,
    /// Oldest usable arm/hand state from the robot, seconds.
    #[arg(long, default_value_t = 0.25, requires = "gr00t", value_parser = in_range(0.01, 2.0))]
    pub arm_state_age: f64,
    /// Largest walking speed on the robot, m/s.
    #[arg(long, default_value_t = ego_g1::G1_MAX_SPEED, value_parser = in_range(0.01, 1.0))]
    pub max_speed: f64,
    /// Largest turning rate on the robot, rad/s.
    #[arg(long, default_value_t = ego_g1::G1_MAX_YAW_RATE, value_parser = in_range(0.01, 1.5))]
    pub max_yaw_rate: f64,
}

/// A speaker for dry runs: espeak-ng would run here, nothing is sent.
struct DryRunSpeaker;

impl Speaker for DryRunSpeaker {
    fn say(&mut self, text: &str) -> ego_g1::Result<String> {
        eprintln!("(dry run) espeak-ng would say: {text}");
        Ok("espeak-ng (dry run)".into())
    }
}

impl RobotArgs {
    /// Whether the robot path was asked for.
    pub fn wanted(&self) -> bool {
        self.robot.is_some()
    }

    fn check(&self) -> anyhow::Result<()> {
        // Numeric options are range-checked by clap (see `bounds`).
        match self.robot.as_deref() {
            Some("g1") => Ok(()),
            Some(other) => bail!("unknown --robot `{other}` (expected g1)"),
            None => bail!("--robot is required"),
        }
    }

    fn presets(&self) -> anyhow::Result<PresetTable> {
        match &self.presets {
            None => Ok(PresetTable::default()),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading presets {}", p.display()))?;
                Ok(PresetTable::from_toml(&text, &p.display().to_string())?)
            }
        }
    }

    fn speaker(&self, rpc: &Arc<dyn Rpc>, dry: bool) -> anyhow::Result<Box<dyn Speaker>> {
        Ok(match self.speech.as_str() {
            "espeak" if dry => Box::new(DryRunSpeaker),
            "espeak" => Box::new(Espeak::new()),
            "voice" => Box::new(VoiceService::new(Arc::clone(rpc), 0, 1.0)),
            "none" => Box::new(Mute),
            other => bail!("unknown --speech `{other}` (expected espeak, voice or none)"),
        })
    }

    fn head(&self) -> anyhow::Result<Box<dyn Head>> {
        Ok(match &self.head_device {
            Some(p) => Box::new(LineHead::open(p, -0.6, 0.6)?),
            None => Box::new(NoHead),
        })
    }

    /// The loco service names to try, most likely first: both for `auto`, else the one
    /// named.
    fn loco_candidates(&self) -> Vec<&str> {
        match self.loco_service.as_str() {
            "auto" => ego_g1::LOCO_SERVICES.to_vec(),
            one => vec![one],
        }
    }

    /// The body's settings; `service` is the loco service the robot answers on.
    fn body_config(&self, service: &str) -> BodyConfig {
        BodyConfig {
            service: service.to_string(),
            rpc_timeout_s: self.rpc_timeout,
            walking_fsm: self.walking_fsm.clone(),
            max_tilt_deg: self.max_tilt_deg,
            ..BodyConfig::default()
        }
    }

    /// The G1's executor (its speeds, limits and forward factor) with the
    /// motion mode and decision budget of the command line.
    fn agent_config(
        &self,
        agent: &AgentArgs,
        decide_timeout_s: f64,
    ) -> anyhow::Result<AgentConfig> {
        let mut executor = g1_executor_config(self.max_speed, self.max_yaw_rate);
        let asked = agent.config(decide_timeout_s)?;
        executor.planner.mode = asked.executor.planner.mode;
        executor.budget = asked.executor.budget;
        Ok(AgentConfig {
            max_steps: agent.max_steps,
            decide_timeout_s,
            max_decision_age_s: asked.max_decision_age_s,
            executor,
            ..AgentConfig::default()
        })
    }

    /// Runs the robot path.
    /// Runs the robot path; a sampling policy derives its step seeds from `seed`.
    pub fn run(&self, policy: &PolicyArgs, agent: &AgentArgs, seed: u64) -> anyhow::Result<()> {
        self.check()?;
        if self.dry_run {
            return self.dry_run(agent);
        }
        self.episode(policy, agent, seed)
    }

    fn dry_run(&self, agent: &AgentArgs) -> anyhow::Result<()> {
        let text = self
            .actions
            .as_deref()
            .context("--dry-run needs --actions TEXT")?;
        let actions =
            ego_action::parse(text).with_context(|| format!("parsing --actions `{text}`"))?;
        let recorder = Recorder::new().printing();
        let rpc: Arc<dyn Rpc> = Arc::new(recorder);
        // A clock that moves only when slept on: the plan's timing without the wait.
        let clock: Arc<dyn Clock> = Arc::new(ManualClock::new());
        // No robot to probe: `auto` prints the requests as the current firmware's `sport`.
        let service = self.loco_candidates()[0];
        let mut body = G1Body::new(
            Arc::clone(&rpc),
            Arc::clone(&clock),
            self.head()?,
            self.body_config(service),
        )?;
        body.enable()?;
        let mut skills = G1Skills::new(
            Arc::clone(&rpc),
            clock,
            self.speaker(&rpc, true)?,
            self.presets()?,
            1.0,
            body.arming(),
            body.stop_handle(),
        );
        let config = self.agent_config(agent, 30.0)?;
        let mut ex = Executor::new(config.executor)?;
        let watchdog = ex.watchdog(body.stop_handle());
        let report = ex.execute(
            &actions,
            &mut Drive {
                body: &mut body,
                skills: &mut skills,
                watchdog: &watchdog,
            },
        )?;
        for s in &report.skills {
            if !s.outcome.success {
                eprintln!("(dry run) {}: {}", s.action, s.outcome.reason);
            }
        }
        if let Some(t) = &report.truncation {
            eprintln!("(dry run) decision {t}");
        }
        Ok(())
    }

    fn episode(&self, policy: &PolicyArgs, agent: &AgentArgs, seed: u64) -> anyhow::Result<()> {
        let instruction = self
            .instruction
            .as_deref()
            .context("a robot episode needs --instruction TEXT")?;
        let endpoint = self
            .camera
            .as_deref()
            .context("a robot episode needs --camera tcp://<robot>:5555 (the G1 image server)")?;
        anyhow::ensure!(
            policy.name().is_some(),
            "a robot episode needs --policy (http, native, replay:FILE or stop)"
        );
        let decider = policy.robot_policy()?;
        let clock: Arc<dyn Clock> = Arc::new(SystemClock::new());
        let network = DdsNetwork {
            domain: self.domain,
            interface: self.interface.clone(),
        };
        let participant = network.participant()?;
        let candidates = self.loco_candidates();
        let mut services = candidates.clone();
        services.extend(["arm", "voice"]);
        let dds = DdsRpc::new(&participant, &services)?;
        let rpc: Arc<dyn Rpc> = Arc::new(dds);
        let service = ego_g1::probe_loco_service(rpc.as_ref(), &candidates, 0.5, 15.0)
            .context("waiting for the G1")?;
        eprintln!("the G1 answers on the `{service}` loco service");
        let mut body = G1Body::new(
            Arc::clone(&rpc),
            Arc::clone(&clock),
            self.head()?,
            self.body_config(&service),
        )?
        .with_posture(Box::new(LowStatePosture::new(&participant)?));
        if let Some(t) = body
            .wait_for_posture(5.0)
            .context("reading the body's IMU (rt/lowstate)")?
        {
            eprintln!(
                "the G1 leans {:.1}° from upright (limit {:.1}°)",
                t.deg, self.max_tilt_deg
            );
        }
        // Ctrl-C or SIGTERM: the robot stops (StopMove at once, then the episode ends and
        // the arms are released); a second one ends the process.
        let interrupted = body.stop_handle();
        stop_on_signal(interrupted.clone())?;
        if self.enable {
            body.enable().context("enabling the G1 body")?;
        } else {
            eprintln!("the body is disarmed (no --enable): motion commands will be refused");
        }
        let config = self.agent_config(agent, policy.decide_timeout)?;
        let mut camera = open_camera(endpoint, &clock, config.max_frame_age_s)?;
        let mut skills = G1Skills::new(
            Arc::clone(&rpc),
            Arc::clone(&clock),
            self.speaker(&rpc, false)?,
            self.presets()?,
            1.0,
            body.arming(),
            body.stop_handle(),
        );
        match &self.gr00t {
            // Disarmed means the arms too: nothing is sent on rt/arm_sdk without --enable.
            Some(_) if !self.enable => eprintln!(
                "the arms are disarmed too (no --enable): manipulation commands will be refused"
            ),
            Some(url) => {
                let camera = open_camera(endpoint, &clock, config.max_frame_age_s)?;
                let stop = body.stop_handle();
                skills = skills.with_manipulator(self.manipulator(
                    url,
                    &participant,
                    &clock,
                    camera,
                    stop,
                )?);
            }
            None => {}
        }
        // Interrupted while it started (the camera, GR00T): no episode.
        if let Some(cause) = interrupted.cause() {
            bail!("{cause} before the episode began");
        }
        let mut agent_loop = Agent::new(config, decider)?;
        let record = agent_loop.run(
            instruction,
            seed,
            &mut AgentIo {
                body: &mut body,
                camera: camera.as_mut(),
                skills: &mut skills,
            },
            &mut print_step,
        );
        if let Err(e) = body.disarm() {
            eprintln!("disarm at the end failed: {e}");
        }
        println!("end: {}", record.end);
        Ok(())
    }
}

impl RobotArgs {
    /// GR00T on the arms and hands: the client, the arm/hand driver on the
    /// robot's participant (waiting for its state), and a camera of its own.
    fn manipulator(
        &self,
        url: &str,
        participant: &ego_g1::DomainParticipant,
        clock: &Arc<dyn Clock>,
        camera: Box<dyn ego_runtime::Camera>,
        stop: ego_runtime::StopHandle,
    ) -> anyhow::Result<Box<dyn ego_g1::Manipulator>> {
        let arm_config = ArmConfig {
            action_hz: self.gr00t_hz,
            steps_per_chunk: self.gr00t_steps as usize,
            arm_max_speed: self.arm_max_speed,
            max_state_age_s: self.arm_state_age,
            ..ArmConfig::default()
        };
        let arms = G1ArmHand::new(participant, arm_config, Arc::clone(clock))?;
        arms.wait_for_state(5.0)
            .context("reading the arms and hands (rt/lowstate, rt/dex3/*/state)")?;
        let mut client = Gr00tClient::new(url, self.gr00t_timeout)?;
        client
            .ping()
            .with_context(|| format!("pinging the GR00T server at {url}"))?;
        Ok(Box::new(
            Gr00tManipulator::new(
                client,
                G1DataConfig::default(),
                camera,
                arms,
                self.gr00t_chunks as usize,
            )
            .with_stop(stop),
        ))
    }
}

/// The live line of a step, and one line per skill call with its outcome.
/// Model text is escaped: an answer cannot send control sequences to the
/// operator's terminal.
fn print_step(s: &ego_runtime::StepRecord) {
    println!(
        "step {:>2}  {}{}{}{}",
        s.step,
        ego_action::escape_controls(&s.actions.join("; ")),
        // The body's lean from upright (its IMU) after the step.
        s.pose_after
            .tilt_deg
            .map(|t| format!("  tilt {t:.1}°"))
            .unwrap_or_default(),
        s.truncated
            .as_ref()
            .map(|t| format!("  truncated: {t}"))
            .unwrap_or_default(),
        s.stop
            .as_ref()
            .map(|c| format!("  stop: {}", ego_action::escape_controls(&c.to_string())))
            .unwrap_or_default()
    );
    for e in &s.events {
        println!(
            "         {}: {} ({})",
            ego_action::escape_controls(&e.action),
            if e.outcome.success { "done" } else { "failed" },
            ego_action::escape_controls(&e.outcome.reason)
        );
    }
}

fn open_camera(
    source: &str,
    clock: &Arc<dyn Clock>,
    max_age_s: f64,
) -> anyhow::Result<Box<dyn ego_runtime::Camera>> {
    if source.starts_with("/dev/") {
        #[cfg(feature = "v4l2")]
        return Ok(Box::new(ego_g1::V4l2Camera::open(
            source,
            640,
            480,
            Arc::clone(clock),
            max_age_s,
        )?));
        #[cfg(not(feature = "v4l2"))]
        bail!(
            "--camera {source}: this egoactor was built without V4L2 (cargo build --features v4l2)"
        );
    }
    Ok(Box::new(ImageServerCamera::connect(
        source,
        Arc::clone(clock),
        max_age_s,
        5.0,
    )?))
}

/// Ctrl-C or SIGTERM on the robot path: the first raises the body's stop (its callback
/// sends `StopMove` at once; the executor ends the decision, the episode ends and the arms
/// are released), a second ends the process at once (exit 130). The walking policy's
/// deadman stops the legs either way.
fn stop_on_signal(stop: ego_runtime::StopHandle) -> anyhow::Result<()> {
    let signals = std::sync::atomic::AtomicUsize::new(0);
    ctrlc::set_handler(move || {
        if signals.fetch_add(1, std::sync::atomic::Ordering::SeqCst) == 0 {
            eprintln!("interrupted: stopping the robot (once more to quit at once)");
            stop.raise(ego_runtime::StopCause::Requested(
                "Ctrl-C or SIGTERM".into(),
            ));
        } else {
            std::process::exit(130);
        }
    })
    .context("installing the Ctrl-C and SIGTERM handler")
}

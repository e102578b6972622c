//! The simulator behind the runtime's traits: one world shared by the body,
//! the camera, the skills and (for the oracle) the policy. [`SimIo`] gives the
//! agent all three for a world; [`SimIo::execute`] runs one decision through
//! the runtime's executor, safety layer and watchdog — the one motion model
//! the benchmark, the data builders, `sim replay` and the oracle's tests share.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use ego_action::{Action, Interaction, Manipulation, Speech};
use ego_runtime::{
    AgentIo, Body, Camera, Clock, CommandOutcome, Drive, ExecutionReport, Executor, Frame,
    Odometry, Segment, SkillOutcome, Skills, StopCause, StopHandle, Watchdog,
};

use crate::event::Event;
use crate::render::Renderer;
use crate::world::World;

/// A world shared between the parts that drive and watch it.
pub type SharedWorld = Arc<Mutex<World>>;

/// Locks a shared world (a poisoned lock still holds a usable world).
pub fn lock(world: &SharedWorld) -> MutexGuard<'_, World> {
    world.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The body, camera and skills of one world.
pub struct SimIo {
    /// The world they share.
    pub world: SharedWorld,
    /// The body.
    pub body: SimBody,
    /// The head camera.
    pub camera: SimCamera,
    /// The skills.
    pub skills: SimSkills,
}

impl SimIo {
    /// The agent's parts for `world`.
    pub fn new(world: World) -> SimIo {
        SimIo::shared(Arc::new(Mutex::new(world)))
    }

    /// The agent's parts for run `run` of `episode`: its world with the noise
    /// drawn for that run ([`crate::Episode::world_options`]), the one setup the
    /// benchmark and the data builders share.
    pub fn for_episode(
        episode: &crate::task::Episode,
        run: usize,
        noise: crate::body::NoiseMode,
    ) -> crate::error::Result<SimIo> {
        Ok(SimIo::new(
            episode.world(episode.world_options(run, noise))?,
        ))
    }

    /// The agent's parts for a world that others (the oracle) also read.
    pub fn shared(world: SharedWorld) -> SimIo {
        SimIo {
            body: SimBody::new(world.clone()),
            camera: SimCamera::new(world.clone()),
            skills: SimSkills::new(world.clone()),
            world,
        }
    }

    /// The world's simulated time as a clock: give it to the agent
    /// ([`ego_runtime::Agent::with_clock`]) so its watchdog runs on simulated
    /// time, which only moves with commands.
    pub fn clock(&self) -> Arc<dyn Clock> {
        Arc::new(SimClock {
            world: self.world.clone(),
        })
    }

    /// The three as the agent loop takes them.
    pub fn agent_io(&mut self) -> AgentIo<'_> {
        AgentIo {
            body: &mut self.body,
            camera: &mut self.camera,
            skills: &mut self.skills,
        }
    }

    /// Executes one decision's actions on this world with `executor` (its
    /// budget, safety limits, ramps and watchdog), as the agent would.
    pub fn execute(
        &mut self,
        executor: &mut Executor,
        actions: &[Action],
    ) -> ego_runtime::Result<ExecutionReport> {
        let period = std::time::Duration::from_secs_f64(executor.config().safety.watchdog_s);
        let watchdog = Watchdog::start(period, self.body.stop_handle(), self.clock());
        executor.execute(
            actions,
            &mut Drive {
                body: &mut self.body,
                skills: &mut self.skills,
                watchdog: &watchdog,
            },
        )
    }

    /// The world, unshared again once the other holders are gone (a clone
    /// of it otherwise).
    pub fn into_world(self) -> World {
        let SimIo {
            world,
            body,
            camera,
            skills,
        } = self;
        drop((body, camera, skills));
        match Arc::try_unwrap(world) {
            Ok(m) => m.into_inner().unwrap_or_else(PoisonError::into_inner),
            Err(shared) => lock(&shared).clone(),
        }
    }
}

/// Simulated time: the world's clock.
struct SimClock {
    world: SharedWorld,
}

impl Clock for SimClock {
    fn now(&self) -> f64 {
        lock(&self.world).time()
    }

    fn sleep(&self, seconds: f64) {
        // Time passes standing still.
        if seconds.is_finite() && seconds > 0.0 {
            lock(&self.world).step(&Segment::idle(seconds));
        }
    }
}

/// The simulated body.
pub struct SimBody {
    world: SharedWorld,
    handle: StopHandle,
    /// Every stop and its cause, for the episode log.
    pub stops: Vec<StopCause>,
}

impl SimBody {
    /// The body of `world`.
    pub fn new(world: SharedWorld) -> SimBody {
        SimBody {
            world,
            handle: StopHandle::new(),
            stops: Vec::new(),
        }
    }
}

impl Body for SimBody {
    fn command(&mut self, segment: &Segment) -> ego_runtime::Result<CommandOutcome> {
        if self.handle.is_raised() {
            return Ok(CommandOutcome {
                preempted: true,
                ..CommandOutcome::default()
            });
        }
        let out = lock(&self.world).step(segment);
        Ok(CommandOutcome {
            executed_s: out.executed,
            collided: out.collided,
            preempted: false,
        })
    }

    fn stop(&mut self, cause: &StopCause) -> ego_runtime::Result<()> {
        // The simulated body holds no velocity between commands: stopping is
        // recording why.
        self.stops.push(cause.clone());
        Ok(())
    }

    fn odometry(&mut self) -> ego_runtime::Result<Odometry> {
        // The simulated body knows where it is: its odometry frame is the world frame.
        let w = lock(&self.world);
        Ok(Odometry {
            pose_in_odom: w.pose_in_world(),
            t: w.time(),
            // The simulated body does not lean.
            tilt_deg: None,
        })
    }

    fn stop_handle(&self) -> StopHandle {
        self.handle.clone()
    }

    fn now(&self) -> f64 {
        lock(&self.world).time()
    }
}

/// The simulated head camera.
pub struct SimCamera {
    world: SharedWorld,
    renderer: Renderer,
    next_id: u64,
    /// Keep every frame captured (for `--save-frames`).
    pub keep: bool,
    /// The frames kept.
    pub frames: Vec<Frame>,
}

impl SimCamera {
    /// The camera of `world`.
    pub fn new(world: SharedWorld) -> SimCamera {
        SimCamera {
            world,
            renderer: Renderer::new(),
            next_id: 0,
            keep: false,
            frames: Vec::new(),
        }
    }
}

impl Camera for SimCamera {
    fn capture(&mut self) -> ego_runtime::Result<Frame> {
        let (image, t) = {
            let mut w = lock(&self.world);
            (w.render(&mut self.renderer), w.time())
        };
        let frame = Frame {
            id: self.next_id,
            t,
            image: Arc::new(image),
            jpeg: None,
        };
        self.next_id += 1;
        if self.keep {
            self.frames.push(frame.clone());
        }
        Ok(frame)
    }
}

/// The simulated skills: each typed NLA acts on the world and records an event.
pub struct SimSkills {
    world: SharedWorld,
}

impl SimSkills {
    /// The skills of `world`.
    pub fn new(world: SharedWorld) -> SimSkills {
        SimSkills { world }
    }

    fn act(&mut self, action: &Action) -> SkillOutcome {
        let ev: Event = lock(&self.world).act(action);
        let target = ev
            .target
            .as_deref()
            .map(|t| format!(" → {t}"))
            .unwrap_or_default();
        let reason = format!("{:?}{target}: {}", ev.kind, ev.detail);
        if ev.ok {
            SkillOutcome::ok(reason)
        } else {
            SkillOutcome::failed(reason)
        }
    }
}

impl Skills for SimSkills {
    fn speak(&mut self, speech: &Speech) -> ego_runtime::Result<SkillOutcome> {
        Ok(self.act(&Action::Speech(speech.clone())))
    }

    fn interact(&mut self, interaction: &Interaction) -> ego_runtime::Result<SkillOutcome> {
        Ok(self.act(&Action::Interaction(interaction.clone())))
    }

    fn manipulate(&mut self, manipulation: &Manipulation) -> ego_runtime::Result<SkillOutcome> {
        Ok(self.act(&Action::Manipulation(manipulation.clone())))
    }
}

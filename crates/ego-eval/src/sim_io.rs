//! The simulator behind the runtime's traits: one world shared by the body,
//! the camera, the skills and (for the oracle) the policy.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use ego_action::parse;
use ego_runtime::{
    Body, Camera, CommandOutcome, Frame, Odometry, Segment, SkillOutcome, Skills, StopCause,
    StopHandle,
};
use ego_sim::{Event, Renderer, World};

/// A world shared between the parts that drive and watch it.
pub type SharedWorld = Arc<Mutex<World>>;

/// Locks a shared world (a poisoned lock still holds a usable world).
pub fn lock(world: &SharedWorld) -> MutexGuard<'_, World> {
    world.lock().unwrap_or_else(PoisonError::into_inner)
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
        let w = lock(&self.world);
        let p = w.pose();
        Ok(Odometry {
            x: p.x,
            y: p.y,
            yaw: p.yaw,
            height: p.height,
            pitch: p.pitch,
            t: w.time(),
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
        };
        self.next_id += 1;
        if self.keep {
            self.frames.push(frame.clone());
        }
        Ok(frame)
    }
}

/// The simulated skills: each NLA acts on the world and records an event.
pub struct SimSkills {
    world: SharedWorld,
}

impl SimSkills {
    /// The skills of `world`.
    pub fn new(world: SharedWorld) -> SimSkills {
        SimSkills { world }
    }

    fn act(&mut self, text: &str) -> SkillOutcome {
        let Some(action) = parse(text)
            .ok()
            .and_then(|mut a| if a.len() == 1 { a.pop() } else { None })
        else {
            return SkillOutcome::failed(format!("`{text}` is not one natural language action"));
        };
        let ev: Event = lock(&self.world).act(&action);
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
    fn speak(&mut self, verb: &str, utterance: &str) -> ego_runtime::Result<SkillOutcome> {
        let text = format!("{} \"{}\"", capitalize(verb), utterance.replace('"', "'"));
        Ok(self.act(&text))
    }

    fn interact(&mut self, _preset: &str, text: &str) -> ego_runtime::Result<SkillOutcome> {
        Ok(self.act(text))
    }

    fn manipulate(&mut self, command: &str) -> ego_runtime::Result<SkillOutcome> {
        Ok(self.act(command))
    }
}

fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

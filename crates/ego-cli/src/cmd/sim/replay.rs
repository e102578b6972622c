//! `egoactor sim replay`: execute action text in a scene and print the end state.

use std::io::Write;

use anyhow::Context;
use ego_runtime::{Executor, ExecutorConfig, MotionMode, PlannerConfig, StopCause};
use ego_sim::{NoiseMode, SimIo, World, WorldOptions, lock};

use crate::ExitError;
use crate::cmd::bounds::in_range;

/// Executes the actions from a start pose through the runtime's executor
/// (safety clamp, ramps, watchdog; stopping at `Stop and no action`): each run
/// of motions is one decision (up to 64 under the largest decision budget, so
/// a turn and a move still merge), each NLA one of its own (so a collision
/// drops the rest of its motions, not the NLAs after it). Prints
/// `{"x","y","yaw_deg","pitch_deg","height","collisions","stopped","time","events":[...]}`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene JSON file, or `gen:SUITE:SEED[:INDEX]` (the episode's held object applies).
    #[arg(long, value_name = "FILE|gen:SUITE:SEED")]
    scene: String,
    /// `X,Y,YAW_DEG[,PITCH_DEG[,HEIGHT]]`; default: the generated episode's start.
    #[arg(long, value_name = "X,Y,YAW_DEG", allow_hyphen_values = true)]
    start: Option<String>,
    /// Action text, e.g. "Turn left 20.0 degrees; Move forward 0.60 meters".
    #[arg(long)]
    actions: String,
    /// How consecutive turn and forward actions become segments.
    #[arg(long, default_value = "merged", value_name = "merged|sequential")]
    motion: String,
    /// Factor applied to forward distances.
    #[arg(long, default_value_t = 1.0, value_parser = in_range(0.1, 3.0))]
    forward_factor: f64,
    /// Actuation noise.
    #[arg(long, default_value = "off", value_name = "off|paper")]
    noise: String,
    /// Seed of the noise model.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Slide along obstacles instead of stopping at contact.
    #[arg(long)]
    sliding: bool,
    /// Print JSON (the default output is one readable line).
    #[arg(long)]
    json: bool,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let (scene, episode) = super::load_scene(&self.scene)?;
        let start = match (&self.start, &episode) {
            (Some(p), _) => super::parse_pose(p)?,
            (None, Some(e)) => e.start,
            (None, None) => anyhow::bail!("--start is required for a scene file"),
        };
        let mode: MotionMode = self.motion.parse()?;
        let noise: NoiseMode = self.noise.parse()?;
        let mut config = ExecutorConfig {
            planner: PlannerConfig {
                mode,
                forward_factor: self.forward_factor,
                ..PlannerConfig::default()
            },
            // A replay is a logged sequence of many decisions, not one answer.
            final_nla_stops: false,
            ..ExecutorConfig::default()
        };
        config.budget.max_actions = 64;
        config.budget.max_meters = 50.0;
        config.budget.max_degrees = 3600.0;
        config.budget.max_seconds = 600.0;
        let mut executor = Executor::new(config)?;
        let mut options = WorldOptions {
            noise,
            seed: self.seed,
            ..WorldOptions::default()
        };
        options.body.sliding = self.sliding;
        let actions = ego_action::parse(&self.actions).map_err(|e| ExitError {
            code: 2,
            message: e.to_string(),
        })?;
        let world = match &episode {
            Some(e) => e.world_from(start, options)?,
            None => World::new(scene, start, options)?,
        };
        let mut io = SimIo::new(world);
        let mut stopped = false;
        for decision in replay_decisions(&actions, config.budget.max_actions) {
            let report = io.execute(&mut executor, decision)?;
            if let Some(t) = &report.truncation {
                eprintln!("replay {t}");
            }
            if report.ending == Some(StopCause::PolicyStop) {
                stopped = true;
                break;
            }
        }
        let world = lock(&io.world);
        let p = world.pose_in_world();
        let out = serde_json::json!({
            "x": p.x,
            "y": p.y,
            "yaw_deg": p.yaw.to_degrees(),
            "pitch_deg": p.pitch.to_degrees(),
            "height": p.height,
            "collisions": world.collision_count(),
            "stopped": stopped,
            "time": world.time(),
            "events": world.events(),
        });
        let mut stdout = std::io::stdout().lock();
        if self.json {
            writeln!(
                stdout,
                "{}",
                serde_json::to_string(&out).context("encoding JSON")?
            )?;
        } else {
            writeln!(
                stdout,
                "x {:.3}  y {:.3}  yaw {:.1} deg  pitch {:.1} deg  height {:.2}  collisions {}  events {}",
                p.x,
                p.y,
                p.yaw.to_degrees(),
                p.pitch.to_degrees(),
                p.height,
                world.collision_count(),
                world.events().len()
            )?;
            for e in world.events() {
                writeln!(
                    stdout,
                    "  {} -> {} ({})",
                    e.action,
                    e.target.as_deref().unwrap_or("-"),
                    e.detail
                )?;
            }
        }
        Ok(())
    }
}

/// The replayed actions as decisions: runs of at most `max` motions, and each
/// natural language action (or stop) alone.
fn replay_decisions(actions: &[ego_action::Action], max: usize) -> Vec<&[ego_action::Action]> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, a) in actions.iter().enumerate() {
        if a.is_nla() {
            out.extend(actions[start..i].chunks(max));
            out.push(&actions[i..=i]);
            start = i + 1;
        }
    }
    out.extend(actions[start..].chunks(max));
    out
}

//! `egoactor plan`: the velocity segments the planner makes of action text.

use std::io::Write;

use ego_runtime::{Executor, ExecutorConfig, MotionMode, Planner, PlannerConfig};

use super::bounds::in_range;
use super::episode_args::BudgetArgs;
use crate::ExitError;

/// Prints the planned segments `{"vx","vy","wz","vz","pitch_rate","duration"}`
/// (m/s, rad/s, s, body frame) of the actions within the decision budget, as
/// the executor would run them; NLAs and the stop are not segments. A cut is
/// reported on stderr.
#[derive(clap::Args)]
pub struct Args {
    /// Action text, e.g. "Turn left 20.0 degrees; Move forward 0.60 meters".
    #[arg(long)]
    actions: String,
    /// How consecutive turn and forward actions become segments.
    #[arg(long, default_value = "merged", value_name = "merged|sequential")]
    motion: String,
    /// Factor applied to forward distances (the paper's G1 uses 1.2).
    #[arg(long, default_value_t = 1.0, value_parser = in_range(0.1, 3.0))]
    forward_factor: f64,
    /// Print a JSON array (the default is one line per segment).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    budget: BudgetArgs,
}

impl Args {
    pub fn run(self) -> anyhow::Result<()> {
        let mode: MotionMode = self.motion.parse()?;
        let config = ExecutorConfig {
            planner: PlannerConfig {
                mode,
                forward_factor: self.forward_factor,
                ..PlannerConfig::default()
            },
            budget: self.budget.budget(),
            ..ExecutorConfig::default()
        };
        let planner = Planner::new(config.planner)?;
        let executor = Executor::new(config)?;
        let actions = ego_action::parse(&self.actions).map_err(|e| ExitError {
            code: 2,
            message: e.to_string(),
        })?;
        let budgeted = executor.budget(&actions);
        if let Some(t) = &budgeted.truncation {
            eprintln!("decision {t}");
        }
        let segments = planner.plan(&budgeted.actions);
        let mut out = std::io::stdout().lock();
        if self.json {
            writeln!(out, "{}", serde_json::to_string(&segments)?)?;
        } else {
            for s in &segments {
                writeln!(
                    out,
                    "vx {:.3}  vy {:.3}  wz {:.4}  vz {:.3}  pitch_rate {:.4}  duration {:.3}",
                    s.vx, s.vy, s.wz, s.vz, s.pitch_rate, s.duration
                )?;
            }
        }
        Ok(())
    }
}

//! The executor: actions to motion segments and skill calls, body/camera/skill traits, and the safety layer.
//!
//! For now this crate holds the motion planner that turns structured language
//! actions into velocity [`Segment`]s (`{vx, vy, wz, vz, pitch_rate,
//! duration}`, body frame, SI units). The simulator is its first body; the real
//! robot driver will use the same planner.
//!
//! ```
//! use ego_runtime::{Planner, PlannerConfig};
//! let actions = ego_action::parse("Turn left 20.0 degrees; Move forward 0.60 meters").unwrap();
//! let segments = Planner::new(PlannerConfig::default()).unwrap().plan(&actions);
//! assert_eq!(segments.len(), 1); // merged into one arc
//! ```

mod agent;
mod budget;
mod clock;
mod error;
mod executor;
mod planner;
pub mod pose;
#[cfg(test)]
mod proptests;
mod safety;
mod segment;
mod stop;
#[cfg(test)]
mod testkit;
mod traits;
mod watchdog;

pub use self::agent::{Agent, AgentConfig, AgentIo, EpisodeRecord, StepRecord, StepTimings};
pub use self::budget::{BudgetLimit, Budgeted, DecisionBudget, Truncation};
pub use self::clock::{Clock, ManualClock, SystemClock};
pub use self::error::{Error, Result, error_chain};
pub use self::executor::{Drive, ExecutionReport, Executor, ExecutorConfig, SkillRecord};
pub use self::planner::{MotionMode, PlanStep, Planner, PlannerConfig, Speeds};
pub use self::pose::{Pose, wrap_angle};
pub use self::safety::{Ramp, SafetyLimits, profile};
pub use self::segment::Segment;
pub use self::stop::{STOP_POLL_S, StopCause, StopHandle};
pub use self::traits::{Body, Camera, CommandOutcome, Frame, Odometry, SkillOutcome, Skills};
pub use self::watchdog::Watchdog;

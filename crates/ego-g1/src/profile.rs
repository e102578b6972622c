//! The G1 motion profile: the paper's forward factor and conservative speeds.

use ego_runtime::{DecisionBudget, ExecutorConfig, PlannerConfig, SafetyLimits, Speeds};

/// Executor settings for the G1: forward distances × 1.2 (the paper's
/// deployment), walking at most 0.3 m/s and turning at most 0.3 rad/s
/// unless `max_speed` / `max_yaw_rate` say otherwise.
pub fn g1_executor_config(max_speed: f64, max_yaw_rate: f64) -> ExecutorConfig {
    let speeds = Speeds {
        forward: max_speed,
        backward: max_speed.min(0.2),
        lateral: max_speed.min(0.2),
        yaw: max_yaw_rate,
        pitch: 0.5,
        height: 0.05,
    };
    ExecutorConfig {
        planner: PlannerConfig {
            speeds,
            forward_factor: 1.2,
            ..PlannerConfig::default()
        },
        safety: SafetyLimits {
            max_vx: max_speed,
            max_vy: max_speed,
            max_wz: max_yaw_rate,
            max_vz: 0.05,
            max_pitch_rate: 0.5,
            max_accel: 0.6,
            max_yaw_accel: 0.8,
            max_command_s: 0.1,
            watchdog_s: 0.5,
        },
        budget: DecisionBudget::default(),
        final_nla_stops: true,
    }
}

/// The default G1 walking speed, m/s.
pub const G1_MAX_SPEED: f64 = 0.3;
/// The default G1 turning rate, rad/s.
pub const G1_MAX_YAW_RATE: f64 = 0.3;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_is_valid_and_conservative() {
        let c = g1_executor_config(G1_MAX_SPEED, G1_MAX_YAW_RATE);
        c.safety.validate().unwrap();
        ego_runtime::Planner::new(c.planner).unwrap();
        assert!((c.planner.forward_factor - 1.2).abs() < 1e-12);
        assert!(c.safety.max_vx <= 0.3 && c.safety.max_wz <= 0.3);
    }
}

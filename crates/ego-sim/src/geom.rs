//! The pose type and angle wrapping are the runtime's ([`ego_runtime::pose`]):
//! the simulator's poses are poses in its world frame.

pub use ego_runtime::{Pose, wrap_angle};

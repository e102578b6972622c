//! The executor: actions to motion segments and skill calls, body/camera/skill traits, and the safety layer.

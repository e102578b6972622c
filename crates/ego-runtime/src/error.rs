//! Errors of the executor.

/// Anything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A planner setting that cannot be used.
    #[error("invalid planner configuration: {field} = {value} ({reason})")]
    InvalidConfig {
        /// The setting, e.g. `speeds.forward`.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A motion mode name that is not `merged` or `sequential`.
    #[error("unknown motion mode `{0}` (expected `merged` or `sequential`)")]
    UnknownMotionMode(String),
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

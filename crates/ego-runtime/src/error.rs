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
    /// A safety limit that cannot be used.
    #[error("invalid safety limit: {field} = {value}")]
    InvalidLimit {
        /// The limit, e.g. `max_vx`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A body, head, camera or skill driver failed.
    #[error("{component} failed: {message}")]
    Driver {
        /// Which part: `body`, `head`, `camera`, `skills`.
        component: &'static str,
        /// What went wrong.
        message: String,
    },
    /// A camera frame too old to act on.
    #[error("stale camera frame {frame_id}: {age_s:.3} s old (limit {limit_s:.3} s)")]
    StaleFrame {
        /// The frame.
        frame_id: u64,
        /// Its age, seconds.
        age_s: f64,
        /// The limit, seconds.
        limit_s: f64,
    },
    /// A setting outside its range.
    #[error("{field} = {value} is outside its range [{min}, {max}]")]
    OutOfRange {
        /// The setting, e.g. `max_meters_per_decision`.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The smallest value allowed.
        min: f64,
        /// The largest value allowed.
        max: f64,
    },
    /// A motion mode name that is not `merged` or `sequential`.
    #[error("unknown motion mode `{0}` (expected `merged` or `sequential`)")]
    UnknownMotionMode(String),
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `Ok` when `value` is finite and within `[min, max]`.
pub(crate) fn check_range(field: &'static str, value: f64, min: f64, max: f64) -> Result<()> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

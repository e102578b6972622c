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
    /// A body, head, camera or skill driver failed; `source` is the driver's
    /// own error, with its chain.
    #[error("{component} failed")]
    Driver {
        /// Which part: `body`, `head`, `camera`, `skills`.
        component: &'static str,
        /// The driver's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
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
    /// A decision that came too long after its frame to act on.
    #[error(
        "stale decision on camera frame {frame_id}: it came {age_s:.3} s after the frame (limit {limit_s:.3} s)"
    )]
    StaleDecision {
        /// The frame it decided on.
        frame_id: u64,
        /// Seconds from the frame to the decision.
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

/// An error with its sources, `outer: inner: innermost`, for the records
/// (`StopCause`, `steps.jsonl`) that keep errors as text.
pub fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut next = e.source();
    while let Some(s) = next {
        let text = s.to_string();
        // Some errors print their source in their own message: say it once.
        if !out.ends_with(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        next = s.source();
    }
    out
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driver_errors_keep_their_source_and_the_records_their_chain() {
        let io = std::io::Error::other("RPC 7105 unanswered within 0.25 s");
        let e = Error::Driver {
            component: "body",
            source: Box::new(io),
        };
        assert_eq!(e.to_string(), "body failed");
        let source = std::error::Error::source(&e).map(ToString::to_string);
        assert_eq!(source.as_deref(), Some("RPC 7105 unanswered within 0.25 s"));
        assert_eq!(
            error_chain(&e),
            "body failed: RPC 7105 unanswered within 0.25 s"
        );
    }
}

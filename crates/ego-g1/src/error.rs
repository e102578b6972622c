//! Errors of the G1 driver.

/// Anything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The DDS middleware failed (participant, topic, reader or writer).
    #[error("DDS {what} failed on `{topic}`: {message}")]
    Dds {
        /// What was being done: `participant`, `topic`, `writer`, `reader`, `write`.
        what: &'static str,
        /// The topic, or `-` for the participant.
        topic: String,
        /// The middleware's message.
        message: String,
    },
    /// An RPC got no reply in time.
    #[error("{service} api {api_id}: no reply within {timeout_s:.3} s (request id {id})")]
    Timeout {
        /// The service (`sport`, `arm`, `voice`).
        service: String,
        /// The api id.
        api_id: i64,
        /// The request id.
        id: i64,
        /// The time waited, seconds.
        timeout_s: f64,
    },
    /// The robot answered with a non-zero status code.
    #[error("{service} api {api_id}: robot answered code {code} ({meaning})")]
    Status {
        /// The service.
        service: String,
        /// The api id.
        api_id: i64,
        /// The status code.
        code: i32,
        /// What the code means, as unitree_sdk2 names it.
        meaning: &'static str,
    },
    /// No loco service answered the FSM probe.
    #[error("no loco service answered GetFsmId within {waited_s:.1} s (tried {tried:?}): {last}")]
    NoLocoService {
        /// The service names probed.
        tried: Vec<String>,
        /// How long it probed, seconds.
        waited_s: f64,
        /// The last error.
        last: String,
    },
    /// A motion command while the body is disarmed.
    #[error(
        "the G1 body is disarmed: call enable() (the `--enable` flag) before commanding motion"
    )]
    Disarmed,
    /// The robot's state is older than allowed.
    #[error("stale robot state: last good reply {age_s:.3} s ago (limit {limit_s:.3} s)")]
    StaleState {
        /// Age of the newest good reply, seconds.
        age_s: f64,
        /// The limit, seconds.
        limit_s: f64,
    },
    /// The body leans further than allowed (IMU on `rt/lowstate`): motion stopped and the
    /// body disarmed.
    #[error(
        "the G1 leans {tilt_deg:.1}° from upright (limit {limit_deg:.1}°, {from}): stopped and disarmed"
    )]
    Tilted {
        /// The measured tilt, degrees.
        tilt_deg: f64,
        /// The limit, degrees.
        limit_deg: f64,
        /// Where the reading came from.
        from: String,
    },
    /// The body's posture (IMU) is missing or older than allowed.
    #[error("stale body posture on {from}: {message}")]
    StalePosture {
        /// Where readings should come from.
        from: String,
        /// How old, or that none came.
        message: String,
    },
    /// The robot is in an FSM mode that does not walk.
    #[error("the robot is in FSM mode {fsm_id}, not a walking mode (expected one of {expected:?})")]
    NotWalking {
        /// The reported FSM id.
        fsm_id: i64,
        /// The accepted ids.
        expected: Vec<i64>,
    },
    /// A reply that could not be read.
    #[error("{service} api {api_id}: unreadable reply data `{data}`: {message}")]
    BadReply {
        /// The service.
        service: String,
        /// The api id.
        api_id: i64,
        /// The reply data.
        data: String,
        /// Why it could not be read.
        message: String,
    },
    /// A setting that cannot be used.
    #[error("invalid G1 setting {field}: {message}")]
    Config {
        /// The setting.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A file or device could not be used.
    #[error("{what}: {source} ({path})")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file or device.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A speech backend failed.
    #[error("speech failed: {0}")]
    Speech(String),
    /// A ZMQ socket failed.
    #[error("ZMQ {what} on {endpoint}: {message}")]
    Zmq {
        /// What was being done.
        what: &'static str,
        /// The endpoint.
        endpoint: String,
        /// The cause.
        message: String,
    },
    /// The camera has no fresh frame.
    #[error("camera {endpoint}: {message}")]
    Camera {
        /// The source.
        endpoint: String,
        /// What is wrong.
        message: String,
    },
    /// The GR00T policy server failed or answered something unusable.
    #[error("GR00T server {endpoint}: {message}")]
    Gr00t {
        /// The endpoint.
        endpoint: String,
        /// What is wrong.
        message: String,
    },
    /// The arm/hand driver refused or stopped (stale state, a lagging arm, a bad chunk).
    #[error("G1 arms: {message}")]
    Arm {
        /// What happened.
        message: String,
    },
    /// An array in the `.npy` format could not be read or written.
    #[error("npy: {0}")]
    Npy(String),
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl From<Error> for ego_runtime::Error {
    fn from(e: Error) -> ego_runtime::Error {
        let component = match &e {
            Error::Camera { .. } => "camera",
            Error::Speech(_) | Error::Gr00t { .. } | Error::Npy(_) | Error::Arm { .. } => "skills",
            _ => "body",
        };
        ego_runtime::Error::Driver {
            component,
            source: Box::new(e),
        }
    }
}

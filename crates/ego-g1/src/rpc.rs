//! The RPC seam: the body and skills send [`RpcRequest`]s through an [`Rpc`];
//! DDS on the robot, a recorder for dry runs and tests.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use serde_json::json;

use crate::api::{API_GET_FSM_ID, API_SET_FSM_ID, RpcRequest, status_meaning};
use crate::error::{Error, Result};

/// A reply: the status code and the data text.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Reply {
    /// 0 on success.
    pub code: i32,
    /// The reply's JSON text (may be empty).
    pub data: String,
}

/// Sends requests and waits for their replies.
pub trait Rpc: Send + Sync {
    /// Sends `req` and waits up to `timeout_s` for the reply with its id.
    fn call(&self, req: &RpcRequest, timeout_s: f64) -> Result<Reply>;
    /// Sends `req` without waiting (the stop path: it must never block on the robot).
    fn send(&self, req: &RpcRequest) -> Result<()>;
}

/// Calls and turns a non-zero status into [`Error::Status`].
pub fn call_ok(rpc: &dyn Rpc, req: &RpcRequest, timeout_s: f64) -> Result<Reply> {
    let reply = rpc.call(req, timeout_s)?;
    if reply.code != 0 {
        return Err(Error::Status {
            service: req.service.clone(),
            api_id: req.api_id,
            code: reply.code,
            meaning: status_meaning(reply.code),
        });
    }
    Ok(reply)
}

/// The loco service names a G1 may answer on: `sport` (unitree_sdk2's `G1LocoClient`,
/// firmware with `ai_sport` 8.2 and later) and `loco` (older firmware).
pub const LOCO_SERVICES: [&str; 2] = ["sport", "loco"];

/// Which of `candidates` answers a `GetFsmId` (the loco services' harmless probe),
/// asking each in turn every `per_try_s` until one answers or `wait_s` has passed.
/// The robot's firmware, not the SDK, decides the name, so it is found, not guessed.
pub fn probe_loco_service(
    rpc: &dyn Rpc,
    candidates: &[&str],
    per_try_s: f64,
    wait_s: f64,
) -> Result<String> {
    let start = std::time::Instant::now();
    let mut last = String::from("nothing tried");
    loop {
        for &service in candidates {
            match rpc.call(&crate::api::Loco::new(service).get_fsm(), per_try_s) {
                Ok(_) => return Ok(service.to_string()),
                Err(e) => last = e.to_string(),
            }
        }
        if start.elapsed().as_secs_f64() >= wait_s || candidates.is_empty() {
            return Err(Error::NoLocoService {
                tried: candidates.iter().map(|s| (*s).to_string()).collect(),
                waited_s: start.elapsed().as_secs_f64(),
                last,
            });
        }
    }
}

/// What a [`Recorder`] does with a request after the scripted ones run out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scripted {
    /// Answer with this code.
    Code(i32),
    /// Do not answer (a timeout).
    Silent,
}

#[derive(Default)]
struct RecorderState {
    sent: Vec<RpcRequest>,
    script: VecDeque<Scripted>,
    fsm: i64,
    print: bool,
}

/// An in-process robot: records every request, answers `GetFsmId` with the
/// last `SetFsmId`, and can be scripted to fail (dry runs, unit tests).
#[derive(Clone)]
pub struct Recorder {
    state: Arc<Mutex<RecorderState>>,
}

impl Default for Recorder {
    fn default() -> Recorder {
        Recorder::new()
    }
}

impl Recorder {
    /// A recorder whose robot reports FSM 500 (walking).
    pub fn new() -> Recorder {
        Recorder {
            state: Arc::new(Mutex::new(RecorderState {
                fsm: crate::api::FSM_START,
                ..RecorderState::default()
            })),
        }
    }

    /// Also prints each request as its dry-run JSON line on stdout.
    #[must_use]
    pub fn printing(self) -> Recorder {
        self.lock().print = true;
        self
    }

    /// The next requests get these answers, in order; later ones get code 0.
    pub fn script(&self, answers: impl IntoIterator<Item = Scripted>) {
        self.lock().script.extend(answers);
    }

    /// Every request so far.
    pub fn sent(&self) -> Vec<RpcRequest> {
        self.lock().sent.clone()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, RecorderState> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn record(&self, req: &RpcRequest) -> Option<Scripted> {
        let mut s = self.lock();
        if s.print {
            println!("{}", req.to_json_line());
        }
        s.sent.push(req.clone());
        let answer = s.script.pop_front();
        if req.api_id == API_SET_FSM_ID
            && let Some(id) = req
                .parameter
                .get("data")
                .and_then(serde_json::Value::as_i64)
        {
            s.fsm = id;
        }
        answer
    }
}

impl Rpc for Recorder {
    fn call(&self, req: &RpcRequest, timeout_s: f64) -> Result<Reply> {
        match self.record(req) {
            Some(Scripted::Silent) => Err(Error::Timeout {
                service: req.service.clone(),
                api_id: req.api_id,
                id: 0,
                timeout_s,
            }),
            Some(Scripted::Code(code)) if code != 0 => Ok(Reply {
                code,
                data: String::new(),
            }),
            _ => {
                let data = if req.api_id == API_GET_FSM_ID {
                    json!({ "data": self.lock().fsm }).to_string()
                } else {
                    String::new()
                };
                Ok(Reply { code: 0, data })
            }
        }
    }

    fn send(&self, req: &RpcRequest) -> Result<()> {
        self.record(req);
        Ok(())
    }
}

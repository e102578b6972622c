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

//! The G1's RPC over DDS: `unitree_api::msg::dds_::Request_` on
//! `rt/api/<service>/request`, `Response_` on `rt/api/<service>/response`,
//! replies matched to requests by `identity.id`.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use rustdds::no_key::{DataReader, DataWriter};
use rustdds::policy::{History, Reliability};
use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, DomainParticipant, QosPolicies, QosPolicyBuilder,
    TopicKind,
};
use serde::{Deserialize, Serialize};

use crate::api::{RpcRequest, request_topic, response_topic};
use crate::error::{Error, Result};
use crate::rpc::{Reply, Rpc};

/// The request type's name on the wire.
pub(crate) const REQUEST_TYPE: &str = "unitree_api::msg::dds_::Request_";
/// The response type's name on the wire.
pub(crate) const RESPONSE_TYPE: &str = "unitree_api::msg::dds_::Response_";

/// `RequestIdentity_`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestIdentity {
    /// Request id; the reply carries it back.
    pub id: i64,
    /// The api id.
    pub api_id: i64,
}

/// `RequestLease_`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestLease {
    /// Lease id (0: none).
    pub id: i64,
}

/// `RequestPolicy_`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestPolicy {
    /// Priority (0).
    pub priority: i32,
    /// Ask for no reply.
    pub noreply: bool,
}

/// `RequestHeader_`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RequestHeader {
    /// Identity.
    pub identity: RequestIdentity,
    /// Lease.
    pub lease: RequestLease,
    /// Policy.
    pub policy: RequestPolicy,
}

/// `unitree_api::msg::dds_::Request_`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Request {
    /// Header.
    pub header: RequestHeader,
    /// JSON text.
    pub parameter: String,
    /// Binary payload.
    pub binary: Vec<u8>,
}

/// `ResponseStatus_`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResponseStatus {
    /// 0 on success.
    pub code: i32,
}

/// `ResponseHeader_`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ResponseHeader {
    /// The request's identity.
    pub identity: RequestIdentity,
    /// Status.
    pub status: ResponseStatus,
}

/// `unitree_api::msg::dds_::Response_`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Response {
    /// Header.
    pub header: ResponseHeader,
    /// JSON text.
    pub data: String,
    /// Binary payload.
    pub binary: Vec<u8>,
}

type Writer = DataWriter<Request, CDRSerializerAdapter<Request>>;
type Reader = DataReader<Response, CDRDeserializerAdapter<Response>>;
type Pending = Arc<Mutex<HashMap<i64, Sender<(i64, Reply)>>>>;

/// RPC clients for some services on one DDS domain.
pub struct DdsRpc {
    // Kept alive: dropping the participant ends discovery.
    _participant: DomainParticipant,
    writers: HashMap<String, Mutex<Writer>>,
    pending: Pending,
    next_id: AtomicI64,
    quit: Arc<AtomicBool>,
}

pub(crate) fn dds_err(what: &'static str, topic: &str, e: impl std::fmt::Debug) -> Error {
    Error::Dds {
        what,
        topic: topic.to_string(),
        message: format!("{e:?}"),
    }
}

/// Reliable (blocking a write at most `block_ms`) or best-effort, keeping the last `depth` samples.
pub(crate) fn qos(reliable: bool, block_ms: u64, depth: i32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(if reliable {
            Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(block_ms as i64),
            }
        } else {
            Reliability::BestEffort
        })
        .history(History::KeepLast { depth })
        .build()
}

/// RPC requests: reliable, a write blocking at most 100 ms; replies best-effort.
fn rpc_qos(reliable: bool) -> QosPolicies {
    qos(reliable, 100, 10)
}

impl DdsRpc {
    /// Makes a request writer and a response reader for each service on
    /// `participant` (see [`DdsNetwork::participant`](crate::DdsNetwork::participant)).
    /// Discovery takes a moment: requests written before the robot's readers
    /// have matched are lost, so probe (GetFsmId) until one is answered.
    pub fn new(participant: &DomainParticipant, services: &[&str]) -> Result<DdsRpc> {
        let participant = participant.clone();
        let publisher = participant
            .create_publisher(&rpc_qos(true))
            .map_err(|e| dds_err("publisher", "-", e))?;
        let subscriber = participant
            .create_subscriber(&rpc_qos(false))
            .map_err(|e| dds_err("subscriber", "-", e))?;
        let mut writers = HashMap::new();
        let mut readers = Vec::new();
        for s in services {
            let (rq, rs) = (request_topic(s), response_topic(s));
            let t = participant
                .create_topic(
                    rq.clone(),
                    REQUEST_TYPE.into(),
                    &rpc_qos(true),
                    TopicKind::NoKey,
                )
                .map_err(|e| dds_err("topic", &rq, e))?;
            let w = publisher
                .create_datawriter_no_key_cdr::<Request>(&t, Some(rpc_qos(true)))
                .map_err(|e| dds_err("writer", &rq, e))?;
            let t = participant
                .create_topic(
                    rs.clone(),
                    RESPONSE_TYPE.into(),
                    &rpc_qos(false),
                    TopicKind::NoKey,
                )
                .map_err(|e| dds_err("topic", &rs, e))?;
            let r = subscriber
                .create_datareader_no_key_cdr::<Response>(&t, Some(rpc_qos(false)))
                .map_err(|e| dds_err("reader", &rs, e))?;
            writers.insert((*s).to_string(), Mutex::new(w));
            readers.push(r);
        }
        let pending: Pending = Arc::default();
        let quit = Arc::new(AtomicBool::new(false));
        spawn_dispatch(readers, Arc::clone(&pending), Arc::clone(&quit));
        // Ids like the SDK's (monotonic nanoseconds), unique per process run.
        let seed = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as i64);
        Ok(DdsRpc {
            _participant: participant,
            writers,
            pending,
            next_id: AtomicI64::new(seed),
            quit,
        })
    }

    fn write(&self, req: &RpcRequest, id: i64) -> Result<()> {
        let topic = req.topic();
        let w = self
            .writers
            .get(&req.service)
            .ok_or_else(|| Error::Config {
                field: "services",
                message: format!("no DDS writer for service `{}`", req.service),
            })?;
        let msg = Request {
            header: RequestHeader {
                identity: RequestIdentity {
                    id,
                    api_id: req.api_id,
                },
                lease: RequestLease { id: 0 },
                policy: RequestPolicy {
                    priority: 0,
                    noreply: req.noreply,
                },
            },
            parameter: req.parameter_text(),
            binary: Vec::new(),
        };
        w.lock()
            .unwrap_or_else(PoisonError::into_inner)
            .write(msg, None)
            .map_err(|e| dds_err("write", &topic, e))
    }
}

fn spawn_dispatch(mut readers: Vec<Reader>, pending: Pending, quit: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        while !quit.load(Ordering::SeqCst) {
            let mut got = false;
            for r in &mut readers {
                while let Ok(Some(sample)) = r.take_next_sample() {
                    got = true;
                    let resp = sample.into_value();
                    let id = resp.header.identity.id;
                    let waiter = pending
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .remove(&id);
                    if let Some(tx) = waiter {
                        let _ = tx.send((
                            resp.header.identity.api_id,
                            Reply {
                                code: resp.header.status.code,
                                data: resp.data,
                            },
                        ));
                    } else {
                        tracing::trace!(id, "reply for no pending request");
                    }
                }
            }
            if !got {
                std::thread::sleep(Duration::from_millis(2));
            }
        }
    });
}

impl Drop for DdsRpc {
    fn drop(&mut self) {
        self.quit.store(true, Ordering::SeqCst);
    }
}

impl Rpc for DdsRpc {
    fn call(&self, req: &RpcRequest, timeout_s: f64) -> Result<Reply> {
        let id = self.next_id.fetch_add(1, Ordering::SeqCst);
        let (tx, rx) = mpsc::channel();
        self.pending
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(id, tx);
        if let Err(e) = self.write(req, id) {
            self.pending
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .remove(&id);
            return Err(e);
        }
        // `clamp` keeps a NaN, and `from_secs_f64` panics on one.
        let wait = if timeout_s.is_nan() {
            Duration::ZERO
        } else {
            Duration::from_secs_f64(timeout_s.clamp(0.0, 3600.0))
        };
        match rx.recv_timeout(wait) {
            // As unitree_sdk2's client does: a reply for another api is an error (3105).
            Ok((api_id, reply)) if api_id != req.api_id => Err(Error::BadReply {
                service: req.service.clone(),
                api_id: req.api_id,
                data: reply.data,
                message: format!("the reply is for api {api_id} (code 3105, api id mismatch)"),
            }),
            Ok((_, reply)) => Ok(reply),
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                self.pending
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .remove(&id);
                Err(Error::Timeout {
                    service: req.service.clone(),
                    api_id: req.api_id,
                    id,
                    timeout_s,
                })
            }
        }
    }

    fn send(&self, req: &RpcRequest) -> Result<()> {
        let id = self.next_id.fetch_add(1, Ordering::SeqCst);
        self.write(req, id)
    }
}

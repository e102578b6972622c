//! A client for NVIDIA Isaac-GR00T N1.5's inference service: ZMQ REQ/REP,
//! msgpack maps `{"endpoint", "data"}`, numpy arrays as
//! `{"__ndarray_class__": true, "as_npy": <.npy bytes>}`, errors as
//! `{"error": msg}`. A receive timeout drops the REQ socket (a REQ socket
//! that missed its reply cannot send again) and the next call makes a new one.

use std::collections::BTreeMap;
use std::time::Duration;

use image::RgbImage;
use rmpv::Value;
use zeromq::{Socket, SocketRecv, SocketSend};

use crate::error::{Error, Result};
use crate::npy::{read_npy, write_npy};

/// The `unitree_g1` data config: what is sent and what comes back.
#[derive(Debug, Clone, PartialEq)]
pub struct G1DataConfig {
    /// The camera key (`video.rs_view`).
    pub video_key: String,
    /// State keys and their widths (arms 7 joints, Dex3 hands 7 joints).
    pub state: Vec<(String, usize)>,
    /// Action keys and their widths.
    pub action: Vec<(String, usize)>,
    /// The language key.
    pub language_key: String,
    /// Rows of an action chunk (16).
    pub horizon: usize,
}

impl Default for G1DataConfig {
    fn default() -> G1DataConfig {
        let part = |prefix: &str| {
            ["left_arm", "right_arm", "left_hand", "right_hand"]
                .iter()
                .map(|p| (format!("{prefix}.{p}"), 7))
                .collect()
        };
        G1DataConfig {
            video_key: "video.rs_view".into(),
            state: part("state"),
            action: part("action"),
            language_key: "annotation.human.task_description".into(),
            horizon: 16,
        }
    }
}

/// One observation for GR00T.
#[derive(Debug, Clone)]
pub struct Observation {
    /// The head camera frame.
    pub image: RgbImage,
    /// Joint states per state key, in the config's order.
    pub state: Vec<Vec<f64>>,
    /// The task (the NLA text).
    pub task: String,
}

/// An action chunk: per action key, `horizon` rows of `width` values.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ActionChunk {
    /// Key → (rows, columns, row-major values).
    pub parts: BTreeMap<String, (usize, usize, Vec<f64>)>,
}

fn ndarray(descr: &str, shape: &[usize], data: &[u8]) -> Value {
    Value::Map(vec![
        (Value::from("__ndarray_class__"), Value::Boolean(true)),
        (
            Value::from("as_npy"),
            Value::Binary(write_npy(descr, shape, data)),
        ),
    ])
}

fn get<'a>(map: &'a [(Value, Value)], key: &str) -> Option<&'a Value> {
    map.iter()
        .find(|(k, _)| k.as_str() == Some(key))
        .map(|(_, v)| v)
}

impl G1DataConfig {
    /// The observation as GR00T's msgpack map.
    pub fn encode(&self, obs: &Observation) -> Result<Value> {
        if obs.state.len() != self.state.len() {
            return Err(Error::Gr00t {
                endpoint: "observation".into(),
                message: format!(
                    "{} state vectors for {} state keys",
                    obs.state.len(),
                    self.state.len()
                ),
            });
        }
        let (w, h) = obs.image.dimensions();
        let mut m = vec![(
            Value::from(self.video_key.as_str()),
            ndarray("|u1", &[1, h as usize, w as usize, 3], obs.image.as_raw()),
        )];
        for ((key, width), values) in self.state.iter().zip(&obs.state) {
            if values.len() != *width {
                return Err(Error::Gr00t {
                    endpoint: "observation".into(),
                    message: format!("{key} has {} values, expected {width}", values.len()),
                });
            }
            let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
            m.push((
                Value::from(key.as_str()),
                ndarray("<f8", &[1, *width], &bytes),
            ));
        }
        m.push((
            Value::from(self.language_key.as_str()),
            Value::Array(vec![Value::from(obs.task.as_str())]),
        ));
        Ok(Value::Map(m))
    }

    /// Reads and checks an action reply: every action key, shape (horizon, width).
    pub fn decode(&self, reply: &Value, endpoint: &str) -> Result<ActionChunk> {
        let bad = |message: String| Error::Gr00t {
            endpoint: endpoint.into(),
            message,
        };
        let map = reply
            .as_map()
            .ok_or_else(|| bad("the action reply is not a map".into()))?;
        let mut chunk = ActionChunk::default();
        for (key, width) in &self.action {
            let v = get(map, key).ok_or_else(|| bad(format!("no `{key}` in the action reply")))?;
            let npy = v
                .as_map()
                .and_then(|m| get(m, "as_npy"))
                .and_then(Value::as_slice)
                .ok_or_else(|| bad(format!("`{key}` is not a numpy array")))?;
            let a = read_npy(npy).map_err(|e| bad(format!("`{key}`: {e}")))?;
            if a.shape != [self.horizon, *width] {
                return Err(bad(format!(
                    "`{key}` has shape {:?}, expected [{}, {width}]",
                    a.shape, self.horizon
                )));
            }
            if a.data.iter().any(|x| !x.is_finite()) {
                return Err(bad(format!("`{key}` holds non-finite values")));
            }
            chunk
                .parts
                .insert(key.clone(), (a.shape[0], a.shape[1], a.data));
        }
        Ok(chunk)
    }
}

/// The GR00T inference client.
pub struct Gr00tClient {
    endpoint: String,
    timeout: Duration,
    rt: tokio::runtime::Runtime,
    socket: Option<zeromq::ReqSocket>,
    recreated: u32,
}

impl Gr00tClient {
    /// A client for `endpoint` (`tcp://host:5555`) waiting `timeout_s` per reply.
    pub fn new(endpoint: &str, timeout_s: f64) -> Result<Gr00tClient> {
        if !(timeout_s.is_finite() && timeout_s > 0.0) {
            return Err(Error::Config {
                field: "gr00t timeout",
                message: format!("must be finite and > 0, got {timeout_s}"),
            });
        }
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| zmq_err("runtime", endpoint, &e))?;
        Ok(Gr00tClient {
            endpoint: endpoint.into(),
            timeout: Duration::from_secs_f64(timeout_s),
            rt,
            socket: None,
            recreated: 0,
        })
    }

    /// How many times the socket was dropped after a timeout or failure.
    pub fn recreated(&self) -> u32 {
        self.recreated
    }

    /// Calls `endpoint` with optional `data`; a `{"error": msg}` reply is an error.
    pub fn call(&mut self, endpoint: &str, data: Option<Value>) -> Result<Value> {
        let mut req = vec![(Value::from("endpoint"), Value::from(endpoint))];
        if let Some(d) = data {
            req.push((Value::from("data"), d));
        }
        let mut bytes = Vec::new();
        rmpv::encode::write_value(&mut bytes, &Value::Map(req))
            .map_err(|e| zmq_err("encode", &self.endpoint, &e))?;
        let reply = match self.exchange(bytes) {
            Ok(r) => r,
            Err(e) => {
                // The REQ socket is stuck waiting for a reply: make a new one next time.
                self.socket = None;
                self.recreated += 1;
                return Err(e);
            }
        };
        let value = rmpv::decode::read_value(&mut reply.as_slice())
            .map_err(|e| zmq_err("decode msgpack", &self.endpoint, &e))?;
        if let Some(err) = value.as_map().and_then(|m| get(m, "error")) {
            return Err(Error::Gr00t {
                endpoint: self.endpoint.clone(),
                message: format!(
                    "server error on `{endpoint}`: {}",
                    err.as_str().unwrap_or("?")
                ),
            });
        }
        Ok(value)
    }

    fn exchange(&mut self, bytes: Vec<u8>) -> Result<Vec<u8>> {
        let (ep, timeout) = (self.endpoint.clone(), self.timeout);
        let mut socket = self.socket.take();
        let result = self.rt.block_on(async {
            if socket.is_none() {
                let mut s = zeromq::ReqSocket::new();
                tokio::time::timeout(timeout, s.connect(&ep))
                    .await
                    .map_err(|_| zmq_err("connect", &ep, &"timed out"))?
                    .map_err(|e| zmq_err("connect", &ep, &e))?;
                socket = Some(s);
            }
            let s = socket
                .as_mut()
                .ok_or_else(|| zmq_err("socket", &ep, &"missing"))?;
            tokio::time::timeout(timeout, s.send(bytes.into()))
                .await
                .map_err(|_| zmq_err("send", &ep, &"timed out"))?
                .map_err(|e| zmq_err("send", &ep, &e))?;
            let msg = tokio::time::timeout(timeout, s.recv())
                .await
                .map_err(|_| {
                    zmq_err(
                        "receive",
                        &ep,
                        &format!("no reply within {:.1} s", timeout.as_secs_f64()),
                    )
                })?
                .map_err(|e| zmq_err("receive", &ep, &e))?;
            Ok(msg
                .into_vec()
                .iter()
                .flat_map(|b| b.iter().copied())
                .collect())
        });
        if result.is_ok() {
            self.socket = socket;
        }
        result
    }

    /// `ping`.
    pub fn ping(&mut self) -> Result<()> {
        self.call("ping", None).map(|_| ())
    }

    /// `get_action` for one observation, checked against `config`.
    pub fn get_action(&mut self, config: &G1DataConfig, obs: &Observation) -> Result<ActionChunk> {
        let data = config.encode(obs)?;
        let reply = self.call("get_action", Some(data))?;
        config.decode(&reply, &self.endpoint)
    }
}

fn zmq_err(what: &'static str, endpoint: &str, e: &dyn std::fmt::Display) -> Error {
    Error::Zmq {
        what,
        endpoint: endpoint.into(),
        message: e.to_string(),
    }
}

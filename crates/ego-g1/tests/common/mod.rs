//! Real peers for the G1 tests: the CycloneDDS stand-in and the GR00T stand-in
//! (scripts/), started per test and ended on drop. A test whose peer is not
//! installed prints why and skips, unless `EGO_G1_REQUIRE_PEERS=1` (CI) makes
//! that a failure.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// CycloneDDS on the machine's own address, multicast off, discovering the
/// Rust participant through unicast to 127.0.0.1: nothing leaves the machine
/// from the Cyclone side. (rustdds itself does not use `lo`.)
pub const CYCLONEDDS_URI: &str = r#"<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface autodetermine="true" multicast="false"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><SPDPInterval>200ms</SPDPInterval><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"#;

pub fn scripts() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts")
}

/// Whether DDS tests may run here. rustdds announces itself by multicast on
/// every non-loopback interface, so these tests run only inside a network
/// namespace of their own (`.ci/run` and `scripts/test-in-netns.sh` make one
/// and set `EGO_G1_DDS_NETNS=1`); elsewhere they print why and skip.
pub fn dds_isolated(test: &str) -> bool {
    let ok = std::env::var_os("EGO_G1_DDS_NETNS").is_some();
    if !ok {
        let msg = format!(
            "{test}: skipped: DDS discovery multicasts on every interface; run inside a network \
             namespace with scripts/test-in-netns.sh (bash .ci/run does)"
        );
        assert!(std::env::var_os("EGO_G1_REQUIRE_PEERS").is_none(), "{msg}");
        println!("{msg}");
    }
    ok
}

/// Whether `python3 -c <import>` works; prints the skip reason if not.
pub fn have_python(modules: &str, test: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        let msg = format!(
            "{test}: skipped: python3 with `{modules}` is not installed (bash .ci/run installs it)"
        );
        assert!(std::env::var_os("EGO_G1_REQUIRE_PEERS").is_none(), "{msg}");
        println!("{msg}");
    }
    ok
}

/// A peer process, killed and reaped on drop.
pub struct Peer {
    child: Child,
    pub log: PathBuf,
    /// The peer's "ready [PORT]" line.
    pub ready: String,
    _dir: tempfile::TempDir,
}

impl Peer {
    /// Starts `scripts/<script>` with `args` and waits for its "ready" line.
    pub fn start(script: &str, args: &[&str]) -> Peer {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("requests.jsonl");
        let mut child = Command::new("python3")
            .arg(scripts().join(script))
            .args(args)
            .arg("--log")
            .arg(&log)
            .env("CYCLONEDDS_URI", CYCLONEDDS_URI)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        assert!(line.starts_with("ready"), "{script} did not start");
        Peer {
            child,
            log,
            ready: line.trim().to_string(),
            _dir: dir,
        }
    }

    /// The port after "ready", for peers that bind any free port.
    pub fn port(&self) -> u16 {
        self.ready
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse().ok())
            .unwrap()
    }

    /// The JSON lines the peer logged.
    pub fn entries(&self) -> Vec<serde_json::Value> {
        std::fs::read_to_string(&self.log)
            .unwrap_or_default()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    /// Waits until the peer logged at least `n` entries (or 5 s).
    pub fn wait_entries(&self, n: usize) -> Vec<serde_json::Value> {
        let t = Instant::now();
        loop {
            let e = self.entries();
            if e.len() >= n || t.elapsed() > Duration::from_secs(5) {
                return e;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// 16 rows going linearly from `from` to `to` for each of the four keys GR00T's G1
/// data config writes (left/right arm, left/right hand).
pub fn chunk(from: &[Vec<f64>], to: &[Vec<f64>]) -> ego_g1::ActionChunk {
    let keys = ["left_arm", "right_arm", "left_hand", "right_hand"];
    let mut parts = std::collections::BTreeMap::new();
    for (k, key) in keys.iter().enumerate() {
        let mut values = Vec::new();
        for r in 1..=16 {
            let f = f64::from(r) / 16.0;
            values.extend(from[k].iter().zip(&to[k]).map(|(a, b)| a + (b - a) * f));
        }
        parts.insert(format!("action.{key}"), (16, 7, values));
    }
    ego_g1::ActionChunk { parts }
}

/// A disarmed body on `rpc` with a reply timeout generous for a loaded 2-core CI
/// machine (the robot default is 0.25 s).
pub fn ci_body(rpc: std::sync::Arc<dyn ego_g1::Rpc>) -> ego_g1::G1Body {
    ego_g1::G1Body::new(
        rpc,
        std::sync::Arc::new(ego_runtime::SystemClock::new()),
        Box::new(ego_g1::NoHead),
        ego_g1::BodyConfig {
            rpc_timeout_s: 1.0,
            ..ego_g1::BodyConfig::default()
        },
    )
    .unwrap()
}

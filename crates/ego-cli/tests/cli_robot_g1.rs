//! CLI contract of `egoactor run --robot g1 --dry-run --actions TEXT`: one
//! JSON object per line, `{service, topic, api_id, parameter}`, no network;
//! and whole robot episodes against the stand-ins of the G1's services, arms
//! and hands, camera and GR00T server.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test
#![allow(clippy::float_cmp)] // weights of exactly 1 and 0 are the engaged and released states

use std::process::{Command, Output};

use serde_json::{Value, json};

fn egoactor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .output()
        .unwrap()
}

fn dry_run(actions: &str, extra: &[&str]) -> Vec<Value> {
    let mut args = vec!["run", "--robot", "g1", "--dry-run", "--actions", actions];
    args.extend_from_slice(extra);
    let out = egoactor(&args);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn dry_run_prints_each_request_as_one_json_object() {
    let lines = dry_run(
        "Turn left 30.0 degrees; Move forward 0.30 meters; Say hi to the boy",
        &[],
    );
    for l in &lines {
        let o = l.as_object().unwrap();
        let mut keys: Vec<_> = o.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["api_id", "parameter", "service", "topic"]);
        let service = o["service"].as_str().unwrap();
        assert_eq!(o["topic"], format!("rt/api/{service}/request"));
        assert!(o["parameter"].is_object());
    }
    assert_eq!(lines[0]["api_id"], 7001, "enable reads the FSM mode first");
    let moving: Vec<_> = lines
        .iter()
        .filter(|l| l["api_id"] == 7105 && l["parameter"]["velocity"] != json!([0.0, 0.0, 0.0]))
        .collect();
    assert!(moving.len() > 5);
    for m in &moving {
        let d = m["parameter"]["duration"].as_f64().unwrap();
        assert!(d > 0.0 && d <= 0.3 + 1e-9, "finite short slices: {d}");
        let v = &m["parameter"]["velocity"];
        assert!(v[0].as_f64().unwrap() <= 0.3 && v[2].as_f64().unwrap() <= 0.3 + 1e-9);
    }
    let stop = json!({"velocity": [0.0, 0.0, 0.0], "duration": 1.0});
    let wave = lines.iter().position(|l| l["service"] == "arm").unwrap();
    assert_eq!(
        lines[wave]["parameter"],
        json!({"action_id": 26, "data": 26})
    );
    assert_eq!(
        lines[wave - 1]["parameter"],
        stop,
        "the body is stopped before the wave"
    );
    assert_eq!(
        lines.last().unwrap()["parameter"],
        stop,
        "StopMove ends the plan"
    );
}

#[test]
fn dry_run_speech_through_the_voice_service_and_shake_hands() {
    let lines = dry_run(
        "Ask \"Where is the kitchen?\"; Shake hands with him",
        &["--speech", "voice"],
    );
    let voice = lines.iter().find(|l| l["service"] == "voice").unwrap();
    assert_eq!(voice["api_id"], 1001);
    assert_eq!(voice["parameter"]["text"], "Where is the kitchen?");
    let arm: Vec<_> = lines
        .iter()
        .filter(|l| l["service"] == "arm")
        .map(|l| l["parameter"]["action_id"].as_i64().unwrap())
        .collect();
    assert_eq!(arm, [27, 99]);
}

#[test]
fn the_sim_path_still_needs_its_suite_and_the_robot_path_its_inputs() {
    let out = egoactor(&["run", "--policy", "stop"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--suite"));
    let out = egoactor(&["run", "--robot", "g1", "--dry-run"]);
    assert!(!out.status.success(), "--dry-run needs --actions");
    let out = egoactor(&["run", "--robot", "g1", "--policy", "stop"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--instruction"));
    let out = egoactor(&[
        "run",
        "--robot",
        "h1",
        "--dry-run",
        "--actions",
        "Stop and no action",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown --robot"));
}

/// A python peer from scripts/, ended on drop.
struct Peer(std::process::Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn have_python(modules: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        let msg = format!(
            "a_robot_episode_on_loopback: skipped: python3 with `{modules}` is not installed (bash .ci/run installs it)"
        );
        assert!(std::env::var_os("EGO_G1_REQUIRE_PEERS").is_none(), "{msg}");
        println!("{msg}");
    }
    ok
}

fn start(script: &str, args: &[&str]) -> (Peer, String) {
    use std::io::BufRead;
    let scripts = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts");
    let mut child = Command::new("python3")
        .arg(scripts.join(script))
        .args(args)
        .env(
            "CYCLONEDDS_URI",
            r#"<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface autodetermine="true" multicast="false"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><SPDPInterval>200ms</SPDPInterval><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>"#,
        )
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("ready"), "{script} did not start");
    (Peer(child), line.trim().to_string())
}

/// Whether the DDS tests may run: only inside a network namespace of our own
/// (bash .ci/run, scripts/test-in-netns.sh), since DDS discovery multicasts on
/// every interface; and only with the Python peers installed.
fn peers_ready(test: &str) -> bool {
    if std::env::var_os("EGO_G1_DDS_NETNS").is_none() {
        let msg = format!(
            "{test}: skipped: needs EGO_G1_DDS_NETNS=1 inside a network namespace (scripts/test-in-netns.sh)"
        );
        assert!(std::env::var_os("EGO_G1_REQUIRE_PEERS").is_none(), "{msg}");
        println!("{msg}");
        return false;
    }
    have_python("cyclonedds, zmq, msgpack, numpy")
}

/// `egoactor run --robot g1 [--enable]` on `domain` against the sport/arm/voice
/// stand-in (log in `dir/dds.jsonl`) and an image-server stand-in, deciding by
/// replaying `replay` (unless `extra` has a `--policy`); `extra` flags are appended,
/// `standin` flags go to the stand-in.
/// `run` is what runs the command, given its arguments, while the stand-ins live
/// (`egoactor` waits for it).
fn robot_episode(
    dir: &std::path::Path,
    domain: &str,
    replay: &str,
    extra: &[&str],
    standin: &[&str],
    enable: bool,
    run: impl FnOnce(&[&str]) -> Output,
) -> Output {
    std::fs::create_dir_all(dir).unwrap();
    let (jpeg, log, replay_file) = (
        dir.join("f.jpg"),
        dir.join("dds.jsonl"),
        dir.join("replay.txt"),
    );
    image::RgbImage::new(64, 48).save(&jpeg).unwrap();
    std::fs::write(&replay_file, replay).unwrap();
    let mut standin_args = vec!["--domain", domain, "--log", log.to_str().unwrap()];
    standin_args.extend_from_slice(standin);
    let (_dds, _) = start("g1_standin.py", &standin_args);
    let (_cam, ready) = start(
        "g1_image_standin.py",
        &[
            "--jpeg",
            jpeg.to_str().unwrap(),
            "--count",
            "3000",
            "--rate",
            "30",
        ],
    );
    let port = ready.split_whitespace().nth(1).unwrap();
    let t = std::time::Instant::now();
    let camera = format!("tcp://127.0.0.1:{port}");
    let replay_spec = format!("replay:{}", replay_file.display());
    let mut args = vec![
        "run",
        "--robot",
        "g1",
        "--domain",
        domain,
        "--rpc-timeout",
        "1.0",
        "--camera",
        &camera,
        "--speech",
        "none",
        "--instruction",
        "Greet the boy",
    ];
    if enable {
        args.push("--enable");
    }
    // Decisions replayed from `replay`, unless `extra` names another policy.
    if !extra.contains(&"--policy") {
        args.extend(["--policy", replay_spec.as_str()]);
    }
    // scripts/test-in-netns.sh names the namespace's veth: DDS limited to it by name.
    let interface = std::env::var("EGO_G1_DDS_INTERFACE").ok();
    if let Some(name) = &interface {
        args.extend(["--interface", name.as_str()]);
    }
    args.extend_from_slice(extra);
    let out = run(&args);
    println!(
        "egoactor run --robot g1: {:.2} s",
        t.elapsed().as_secs_f64()
    );
    out
}

fn log_lines(path: &std::path::Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_robot_episode_on_loopback() {
    if !peers_ready("a_robot_episode_on_loopback") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("egoactor-cli-g1-{}", std::process::id()));
    let log = dir.join("dds.jsonl");
    let out = robot_episode(
        &dir,
        "31",
        "Move forward 0.10 meters; Say hi to the boy\n",
        &[],
        &[],
        true,
        egoactor,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "stdout: {stdout}\nstderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("end: terminal action"), "{stdout}");
    let requests = log_lines(&log);
    assert!(
        requests.iter().all(|r| r["error"].is_null()),
        "{requests:?}"
    );
    assert!(
        requests
            .iter()
            .any(|r| r["api_id"] == 7105 && r["parameter"]["velocity"][0].as_f64().unwrap() > 0.0)
    );
    assert!(
        requests.iter().any(
            |r| r["service"] == "arm" && r["parameter"] == json!({"action_id": 26, "data": 26})
        )
    );
    let last = requests.last().unwrap();
    assert_eq!(
        last["parameter"],
        json!({"velocity": [0.0, 0.0, 0.0], "duration": 1.0}),
        "stopped at the end"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unknown_interface_is_refused_before_anything_is_sent() {
    let out = egoactor(&[
        "run",
        "--robot",
        "g1",
        "--interface",
        "no-such-if0",
        "--camera",
        "tcp://127.0.0.1:9",
        "--policy",
        "stop",
        "--instruction",
        "Stay",
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no network interface `no-such-if0`"),
        "{stderr}"
    );
    assert!(
        stderr.contains("lo ["),
        "lists the interfaces there are: {stderr}"
    );
}

/// The arm/hand stand-in on `domain` and the GR00T stand-in, logging into `dir`:
/// (the peers, the GR00T URL, the arm log, the GR00T log).
fn arm_and_gr00t_standins(
    dir: &std::path::Path,
    domain: &str,
) -> ([Peer; 2], String, std::path::PathBuf, std::path::PathBuf) {
    std::fs::create_dir_all(dir).unwrap();
    let (arm_log, gr00t_log) = (dir.join("arms.jsonl"), dir.join("gr00t.jsonl"));
    let (arms, _) = start(
        "g1_lowlevel_standin.py",
        &["--domain", domain, "--log", arm_log.to_str().unwrap()],
    );
    let (gr00t, ready) = start("gr00t_standin.py", &["--log", gr00t_log.to_str().unwrap()]);
    let url = format!(
        "tcp://127.0.0.1:{}",
        ready.split_whitespace().nth(1).unwrap()
    );
    ([arms, gr00t], url, arm_log, gr00t_log)
}

#[test]
fn a_robot_episode_with_gr00t_on_the_arms_and_hands() {
    if !peers_ready("a_robot_episode_with_gr00t_on_the_arms_and_hands") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("egoactor-cli-g1-gr00t-{}", std::process::id()));
    let (_peers, url, arm_log, gr00t_log) = arm_and_gr00t_standins(&dir, "33");
    let out = robot_episode(
        &dir,
        "33",
        "Pick up the cup\n",
        &[
            "--gr00t",
            &url,
            "--gr00t-chunks",
            "2",
            "--gr00t-steps",
            "12",
            // Generous for a loaded 2-core CI machine; the robot default is 0.25 s.
            "--arm-state-age",
            "1.0",
            "--max-steps",
            "1",
        ],
        // The arm stand-in publishes rt/lowstate, as the robot does: one publisher.
        &["--lowstate-rate", "0"],
        true,
        egoactor,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "stdout: {stdout}\nstderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("Pick up the cup: done"), "{stdout}");
    let asks: Vec<Value> = log_lines(&gr00t_log)
        .into_iter()
        .filter(|e| e["endpoint"] == "get_action")
        .collect();
    assert_eq!(asks.len(), 2, "{asks:?}");
    for a in &asks {
        assert!(a["error"].is_null(), "{a}");
        assert_eq!(a["task"], "Pick up the cup");
    }
    let commands = log_lines(&arm_log);
    assert!(
        commands.iter().all(|e| e["error"].is_null()),
        "the stand-in refused a command"
    );
    let weights: Vec<f64> = commands
        .iter()
        .filter(|e| e["topic"] == "rt/arm_sdk")
        .map(|e| e["weight"].as_f64().unwrap())
        .collect();
    assert!(weights.contains(&1.0), "engaged");
    assert_eq!(
        weights.last(),
        Some(&0.0),
        "handed back to the walking controller"
    );
    assert!(commands.iter().any(|e| e["topic"] == "rt/dex3/left/cmd"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_native_policy_drives_the_robot_path_and_an_unusable_answer_moves_nothing() {
    if !peers_ready("a_native_policy_drives_the_robot_path_and_an_unusable_answer_moves_nothing") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("egoactor-cli-g1-native-{}", std::process::id()));
    let fixture =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../ego-qwen3vl/tests/data/tiny");
    let out = robot_episode(
        &dir,
        "34",
        "",
        &[
            "--policy",
            "native",
            "--model-dir",
            fixture.to_str().unwrap(),
            "--cpu",
            "--temperature",
            "0",
            "--max-new-tokens",
            "8",
            "--max-steps",
            "2",
        ],
        &[],
        true,
        egoactor,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "stdout: {stdout}\nstderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The random-weight model writes no action sequence: the episode ends on it.
    assert!(stdout.contains("end: "), "{stdout}");
    assert!(!stdout.contains("end: terminal action"), "{stdout}");
    let requests = log_lines(&dir.join("dds.jsonl"));
    let moved = requests.iter().any(|r| {
        r["api_id"] == 7105
            && r["parameter"]["velocity"]
                .as_array()
                .is_some_and(|v| v.iter().any(|x| x.as_f64() != Some(0.0)))
    });
    assert!(!moved, "an unparsed decision moved the robot: {requests:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_enable_gr00t_never_gets_the_arms() {
    if !peers_ready("without_enable_gr00t_never_gets_the_arms") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("egoactor-cli-g1-disarmed-{}", std::process::id()));
    let (_peers, url, arm_log, gr00t_log) = arm_and_gr00t_standins(&dir, "35");
    let out = robot_episode(
        &dir,
        "35",
        "Pick up the cup\n",
        &["--gr00t", &url, "--max-steps", "1"],
        &["--lowstate-rate", "0"],
        false,
        egoactor,
    );
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "stdout: {stdout}\nstderr: {stderr}");
    assert!(stderr.contains("the arms are disarmed too"), "{stderr}");
    assert!(stdout.contains("Pick up the cup: failed"), "{stdout}");
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(
        log_lines(&arm_log).is_empty(),
        "nothing reached the arms or hands"
    );
    assert!(
        log_lines(&gr00t_log)
            .iter()
            .all(|e| e["endpoint"] != "get_action"),
        "GR00T was not asked"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_robot_that_tips_over_mid_walk_is_stopped_and_disarmed() {
    if !peers_ready("a_robot_that_tips_over_mid_walk_is_stopped_and_disarmed") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("egoactor-cli-g1-tilt-{}", std::process::id()));
    // Its IMU leans 2° for the first 7 s of the stand-in (discovery on a loaded machine
    // takes a few), then 40°; the three walks take about 24 s.
    let out = robot_episode(
        &dir,
        "37",
        "Move forward 2.00 meters\nMove forward 2.00 meters\nMove forward 2.00 meters\n",
        &["--max-steps", "3"],
        &["--tip-over-after", "7"],
        true,
        egoactor,
    );
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        stderr.contains("the G1 leans 2.0° from upright (limit 25.0°)"),
        "{stderr}"
    );
    assert!(
        stdout.contains("  tilt 40.0°"),
        "the step line shows the tilt: {stdout}"
    );
    assert!(
        format!("{stdout}{stderr}").contains("leans 40.0° from upright (limit 25.0°, rt/lowstate)"),
        "stdout: {stdout}\nstderr: {stderr}"
    );
    let requests = log_lines(&dir.join("dds.jsonl"));
    let walking = |r: &serde_json::Value| {
        r["api_id"] == 7105
            && r["parameter"]["velocity"]
                .as_array()
                .is_some_and(|v| v.iter().any(|x| x.as_f64() != Some(0.0)))
    };
    assert!(requests.iter().any(walking), "it walked before it tipped");
    let last_walk = requests.iter().rposition(walking).unwrap();
    assert!(
        requests[last_walk + 1..]
            .iter()
            .any(|r| r["api_id"] == 7105 && !walking(r)),
        "StopMove after the last walking slice: {:?}",
        &requests[last_walk..]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_stops_a_walking_robot_and_ends_the_episode() {
    if !peers_ready("ctrl_c_stops_a_walking_robot_and_ends_the_episode") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("egoactor-cli-g1-sigint-{}", std::process::id()));
    let log = dir.join("dds.jsonl");
    let walking = |log: &std::path::Path| {
        log_lines(log).iter().any(|r| {
            r["api_id"] == 7105
                && r["parameter"]["velocity"][0]
                    .as_f64()
                    .is_some_and(|v| v > 0.0)
        })
    };
    let t = std::time::Instant::now();
    let out = robot_episode(
        &dir,
        "35",
        // About 10 s of walking at the G1's speeds, then more.
        "Move forward 5 meters\nMove forward 5 meters\n",
        &["--max-steps", "2"],
        &[],
        true,
        |args| {
            let child = Command::new(env!("CARGO_BIN_EXE_egoactor"))
                .args(args)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            while !walking(&log) && t.elapsed() < std::time::Duration::from_secs(30) {
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            let kill = Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status()
                .unwrap();
            assert!(kill.success());
            child.wait_with_output().unwrap()
        },
    );
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(walking(&log), "it never walked: {stdout}\n{stderr}");
    assert!(out.status.success(), "stdout: {stdout}\nstderr: {stderr}");
    assert!(
        stderr.contains("interrupted: stopping the robot"),
        "{stderr}"
    );
    assert!(
        stdout.contains("stop requested by Ctrl-C or SIGTERM"),
        "{stdout}"
    );
    assert!(
        t.elapsed() < std::time::Duration::from_secs(25),
        "the walk was cut short: {:?}",
        t.elapsed()
    );
    let requests = log_lines(&log);
    let last = requests.last().unwrap();
    assert_eq!(
        last["parameter"]["velocity"],
        json!([0.0, 0.0, 0.0]),
        "StopMove last: {last}"
    );
}

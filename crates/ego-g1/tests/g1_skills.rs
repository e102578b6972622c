//! The G1 skills: presets and the voice service as requests (a recorder),
//! and espeak-ng writing real speech audio.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::sync::Arc;

use ego_g1::{Espeak, G1Skills, PresetTable, Recorder, VoiceService};
use ego_runtime::{ManualClock, Skills};
use serde_json::json;

fn skills(rec: &Recorder, clock: &ManualClock, voice: bool) -> G1Skills {
    let speaker: Box<dyn ego_g1::Speaker> = if voice {
        Box::new(VoiceService::new(Arc::new(rec.clone()), 0, 0.5))
    } else {
        Box::new(ego_g1::Mute)
    };
    G1Skills::new(
        Arc::new(rec.clone()),
        Arc::new(clock.clone()),
        speaker,
        PresetTable::default(),
        0.5,
        ego_g1::Arming::always(),
        ego_runtime::StopHandle::new(),
    )
}

#[test]
fn presets_become_arm_actions_with_their_holds() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut s = skills(&rec, &clock, false);
    assert!(
        s.interact(&interaction("Say hi to the boy"))
            .unwrap()
            .success
    );
    assert!(
        s.interact(&interaction("Shake hands with her"))
            .unwrap()
            .success
    );
    let sent: Vec<_> = rec
        .sent()
        .iter()
        .map(|r| (r.service.clone(), r.api_id, r.parameter.clone()))
        .collect();
    assert_eq!(
        sent,
        [
            ("arm".into(), 7106, json!({"action_id": 26, "data": 26})),
            ("arm".into(), 7106, json!({"action_id": 27, "data": 27})),
            ("arm".into(), 7106, json!({"action_id": 99, "data": 99})),
        ]
    );
    assert!(
        (ego_runtime::Clock::now(&clock) - 3.0).abs() < 1e-9,
        "the hand is held 3 s"
    );
    let o = s.interact(&interaction("Nod to him")).unwrap();
    assert!(!o.success && o.reason.contains("no G1 preset"), "{o:?}");
    assert!(
        !s.manipulate(&manipulation("Pick up the cup"))
            .unwrap()
            .success
    );
}

#[test]
fn speech_through_the_voice_service_is_tts_maker() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut s = skills(&rec, &clock, true);
    assert!(
        s.speak(&ego_action::Speech::new("ask", "Where is the kitchen?").unwrap())
            .unwrap()
            .success
    );
    let r = &rec.sent()[0];
    assert_eq!((r.service.as_str(), r.api_id), ("voice", 1001));
    assert_eq!(
        r.parameter,
        json!({"index": 1, "speaker_id": 0, "text": "Where is the kitchen?"})
    );
    assert_eq!(r.topic(), "rt/api/voice/request");
}

/// (sample rate, channels, bits, data bytes, peak |sample|) of a PCM WAV.
fn wav_stats(bytes: &[u8]) -> (u32, u16, u16, usize, i32) {
    assert_eq!(&bytes[0..4], b"RIFF");
    assert_eq!(&bytes[8..12], b"WAVE");
    let (mut pos, mut fmt, mut data) = (12, None, None);
    while pos + 8 <= bytes.len() {
        let id = &bytes[pos..pos + 4];
        let mut len = u32::from_le_bytes(bytes[pos + 4..pos + 8].try_into().unwrap()) as usize;
        let body = pos + 8;
        if id == b"data" {
            // espeak-ng streams: the size field may be a placeholder.
            len = len.min(bytes.len() - body);
            data = Some(&bytes[body..body + len]);
        } else if id == b"fmt " {
            fmt = Some(&bytes[body..body + len]);
        }
        pos = body + len + (len & 1);
    }
    let (fmt, data) = (fmt.unwrap(), data.unwrap());
    let channels = u16::from_le_bytes([fmt[2], fmt[3]]);
    let rate = u32::from_le_bytes(fmt[4..8].try_into().unwrap());
    let bits = u16::from_le_bytes([fmt[14], fmt[15]]);
    assert_eq!(bits, 16);
    let peak = data
        .chunks_exact(2)
        .map(|c| i32::from(i16::from_le_bytes([c[0], c[1]])).abs())
        .max()
        .unwrap_or(0);
    (rate, channels, bits, data.len(), peak)
}

#[test]
fn espeak_ng_writes_speech_length_audio() {
    if std::process::Command::new("espeak-ng")
        .arg("--version")
        .output()
        .is_err()
    {
        let msg = "espeak_ng_writes_speech_length_audio: skipped: espeak-ng is not installed (apt-get install espeak-ng; bash .ci/run does)";
        assert!(std::env::var_os("EGO_G1_REQUIRE_PEERS").is_none(), "{msg}");
        println!("{msg}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut s = G1Skills::new(
        Arc::new(rec),
        Arc::new(clock),
        Box::new(Espeak::new().to_wav_dir(dir.path().to_path_buf())),
        PresetTable::default(),
        0.5,
        ego_g1::Arming::always(),
        ego_runtime::StopHandle::new(),
    );
    let o = s
        .speak(&ego_action::Speech::new("ask", "Excuse me, where is the bathroom?").unwrap())
        .unwrap();
    assert!(o.success, "{o:?}");
    let wav = std::fs::read(dir.path().join("utterance-0001.wav")).unwrap();
    let (rate, channels, bits, n, peak) = wav_stats(&wav);
    let seconds = n as f64 / f64::from(rate * u32::from(channels) * u32::from(bits / 8));
    assert!(
        (1.0..10.0).contains(&seconds),
        "speech-length audio: {seconds:.2} s"
    );
    assert!(peak > 1000, "not silence: peak {peak}");
    println!("espeak-ng: {seconds:.2} s at {rate} Hz, peak {peak}");
}

fn interaction(text: &str) -> ego_action::Interaction {
    match ego_action::parse(text).unwrap().remove(0) {
        ego_action::Action::Interaction(i) => i,
        other => panic!("{text:?} is {other:?}"),
    }
}

fn manipulation(text: &str) -> ego_action::Manipulation {
    match ego_action::parse(text).unwrap().remove(0) {
        ego_action::Action::Manipulation(m) => m,
        other => panic!("{text:?} is {other:?}"),
    }
}

#[test]
fn regression_speech_is_bounded_in_length_and_time() {
    // An utterance went to the speaker whatever its length (the parser allows 64 KiB,
    // an hour of speech), and espeak-ng ran without a timeout while the watchdog was
    // disarmed for the skill.
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut s = skills(&rec, &clock, true);
    let long = "la ".repeat(ego_g1::MAX_UTTERANCE_CHARS);
    let o = s
        .speak(&ego_action::Speech::new("speak", &long).unwrap())
        .unwrap();
    assert!(
        !o.success && o.reason.contains("characters is over the 600"),
        "{o:?}"
    );
    assert!(rec.sent().is_empty(), "nothing reached the voice service");

    let dir = tempfile::tempdir().unwrap();
    let slow = dir.path().join("slow-tts");
    // `exec`: the killed process is the sleeper itself, no child outlives it
    std::fs::write(&slow, "#!/bin/sh\nexec sleep 30\n").unwrap();
    let mut perms = std::fs::metadata(&slow).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(&slow, perms).unwrap();
    let mut espeak = Espeak::new();
    espeak.program = slow.display().to_string();
    espeak.timeout_s = 0.3;
    // A fork in another test thread can hold the new script open for writing a
    // moment (ETXTBSY, "Text file busy"): try again then.
    let e = (0..5)
        .map(|_| {
            ego_g1::Speaker::say(&mut espeak, "hello")
                .unwrap_err()
                .to_string()
        })
        .find(|e| !e.contains("Text file busy"))
        .unwrap();
    assert!(e.contains("still speaking after 0.3 s"), "{e}");
    espeak.timeout_s = f64::NAN;
    let e = ego_g1::Speaker::say(&mut espeak, "hello")
        .unwrap_err()
        .to_string();
    assert!(e.contains("timeout_s must be a positive number"), "{e}");
}

#[test]
fn a_disarmed_body_moves_no_arm_but_still_speaks() {
    let (rec, clock) = (Recorder::new(), ManualClock::new());
    let mut body = ego_g1::G1Body::new(
        Arc::new(rec.clone()),
        Arc::new(clock.clone()),
        Box::new(ego_g1::NoHead),
        ego_g1::BodyConfig::default(),
    )
    .unwrap();
    let mut s = G1Skills::new(
        Arc::new(rec.clone()),
        Arc::new(clock.clone()),
        Box::new(VoiceService::new(Arc::new(rec.clone()), 0, 0.5)),
        PresetTable::default(),
        0.5,
        body.arming(),
        ego_runtime::Body::stop_handle(&body),
    );
    let o = s.interact(&interaction("Shake hands with her")).unwrap();
    assert!(!o.success && o.reason.contains("disarmed"), "{o:?}");
    let o = s.manipulate(&manipulation("Pick up the cup")).unwrap();
    assert!(!o.success && o.reason.contains("disarmed"), "{o:?}");
    assert!(rec.sent().is_empty(), "no request: {:?}", rec.sent());
    let o = s
        .speak(&ego_action::Speech::new("ask", "Where is the door?").unwrap())
        .unwrap();
    assert!(o.success, "{o:?}");
    assert!(rec.sent().iter().all(|r| r.service == "voice"));
    // Enabled, the same preset runs; disarmed again (a fault, the end), it is refused.
    body.enable().unwrap();
    let before = rec.sent().len();
    assert!(
        s.interact(&interaction("Say hi to the boy"))
            .unwrap()
            .success
    );
    assert!(rec.sent()[before..].iter().any(|r| r.service == "arm"));
    body.disarm().unwrap();
    let before = rec.sent().len();
    let o = s.interact(&interaction("Say hi to the boy")).unwrap();
    assert!(!o.success, "{o:?}");
    assert!(rec.sent()[before..].iter().all(|r| r.service != "arm"));
}

/// A clock that raises `stop` once it reaches `at` seconds (an operator's stop while
/// the robot holds a gesture).
#[derive(Clone)]
struct StopAt {
    clock: ManualClock,
    stop: ego_runtime::StopHandle,
    at: f64,
}

impl ego_runtime::Clock for StopAt {
    fn now(&self) -> f64 {
        self.clock.now()
    }
    fn sleep(&self, seconds: f64) {
        self.clock.sleep(seconds);
        if self.clock.now() >= self.at {
            self.stop
                .raise(ego_runtime::StopCause::Requested("operator".into()));
        }
    }
}

#[test]
fn a_stop_during_a_presets_hold_releases_the_arm_at_once() {
    // The 3 s hold of `shake_hands` ran to its end whatever the stop said.
    let rec = Recorder::new();
    let stop = ego_runtime::StopHandle::new();
    let clock = StopAt {
        clock: ManualClock::new(),
        stop: stop.clone(),
        at: 1.0,
    };
    let mut s = G1Skills::new(
        Arc::new(rec.clone()),
        Arc::new(clock.clone()),
        Box::new(ego_g1::Mute),
        PresetTable::default(),
        0.5,
        ego_g1::Arming::always(),
        stop.clone(),
    );
    let o = s.interact(&interaction("Shake hands with her")).unwrap();
    assert!(!o.success, "{o:?}");
    assert!(
        o.reason.contains("stopped after 1 requests") && o.reason.contains("the arm released"),
        "{o:?}"
    );
    let ids: Vec<_> = rec
        .sent()
        .iter()
        .map(|r| r.parameter["action_id"].clone())
        .collect();
    assert_eq!(ids, [json!(27), json!(99)]);
    let held = ego_runtime::Clock::now(&clock);
    assert!((1.0..1.02).contains(&held), "held {held} s of 3");
    // Still raised: the next preset sends nothing (nothing moved, nothing to release).
    let o = s.interact(&interaction("Say hi to the boy")).unwrap();
    assert!(
        !o.success && o.reason.contains("stopped after 0 requests"),
        "{o:?}"
    );
    assert_eq!(rec.sent().len(), 2);
}

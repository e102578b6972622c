//! Attacks on the data builders and the scene reader through the `egoactor` binary, each
//! under a hard time bound: a run that outlives its bound is killed and the test fails.
//! Every attack ends with a refusal that names what is wrong (exit 1, or 2 for an option
//! out of range) or with a bounded, correct result — never a loop, a hang or an
//! allocation the input dictates.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long any one attack may run (they all end in well under a second when fixed; the
/// bound leaves room for a loaded CI machine).
const BOUND: Duration = Duration::from_mins(1);

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../ego-data/tests/data")
        .join(rel)
}

struct Ran {
    code: i32,
    stderr: String,
    took: Duration,
}

/// Runs `egoactor args…`, killing it past [`BOUND`].
fn run(args: &[&std::ffi::OsStr]) -> Ran {
    let mut child = Command::new(env!("CARGO_BIN_EXE_egoactor"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
            return Ran {
                code: status.code().unwrap_or(-1),
                stderr,
                took: t0.elapsed(),
            };
        }
        if t0.elapsed() > BOUND {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`egoactor {args:?}` outlived its bound of {BOUND:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn os<'a>(items: &'a [&'a str]) -> Vec<&'a std::ffi::OsStr> {
    items.iter().map(std::ffi::OsStr::new).collect()
}

fn refused(r: &Ran, code: i32, named: &[&str]) {
    assert_eq!(r.code, code, "{}", r.stderr);
    for n in named {
        assert!(r.stderr.contains(n), "expected {n:?} in: {}", r.stderr);
    }
}

fn poses(dir: &Path, trajectory: &Path, extra: &[&str]) -> Ran {
    let traj = trajectory.display().to_string();
    let frames = fixture("poses/frames").display().to_string();
    let annotations = fixture("poses/annotations.json").display().to_string();
    let out = dir.join("out").display().to_string();
    let mut args = vec![
        "data",
        "poses",
        "--trajectory",
        &traj,
        "--frames",
        &frames,
        "--annotations",
        &annotations,
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    run(&os(&args))
}

#[test]
fn poses_inputs_that_used_to_loop_end_within_the_bound() {
    let dir = tempfile::tempdir().unwrap();
    // A float key counter stopped advancing at 2^53 on `-1e300, 1, 2…`.
    let far = dir.path().join("far.tum");
    std::fs::write(
        &far,
        "-1e300 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n",
    )
    .unwrap();
    let r = poses(dir.path(), &far, &[]);
    assert!(r.took < BOUND, "{}", r.stderr);
    let good = fixture("poses/turn_then_forward.tum");
    refused(
        &poses(dir.path(), &good, &["--interval", "1e-300"]),
        2,
        &["--interval"],
    );
    refused(
        &poses(dir.path(), &good, &["--kitti-fps", "1e-300"]),
        2,
        &["--kitti-fps"],
    );
    refused(
        &poses(dir.path(), &good, &["--kitti-fps", "0"]),
        2,
        &["--kitti-fps"],
    );
}

#[test]
fn egotaskqa_actions_far_past_the_video_are_skipped_not_walked() {
    let dir = tempfile::tempdir().unwrap();
    let intervals = dir.path().join("far.json");
    std::fs::write(
        &intervals,
        r#"{"v1": {"P1": [["Open [tank] using [hand]", 0, 10000000000000, "t"],
                          ["Get [tank] from [table] using [hand]", 10000000000, 10000000010, "t"]]}}"#,
    )
    .unwrap();
    let frames = fixture("egotaskqa");
    let out = dir.path().join("out");
    let r = run(&[
        "data".as_ref(),
        "egotaskqa".as_ref(),
        "--intervals".as_ref(),
        intervals.as_os_str(),
        "--frames".as_ref(),
        frames.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(r.took < BOUND, "{}", r.stderr);
    assert!(r.code == 0 || r.code == 1, "{}", r.stderr);
}

#[test]
fn a_gzip_bomb_is_refused_at_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let bomb = dir.path().join("bomb.json.gz");
    let mut gz = flate2::write::GzEncoder::new(
        std::fs::File::create(&bomb).unwrap(),
        flate2::Compression::fast(),
    );
    // 1.1 gibibytes of spaces (about 1 megabyte compressed): past the 1 GiB limit.
    let block = vec![b' '; 1 << 20];
    for _ in 0..1100 {
        gz.write_all(&block).unwrap();
    }
    gz.finish().unwrap();
    let gt = fixture("vlnce/R2R_gt.json.gz");
    let frames = fixture("vlnce/frames");
    let out = dir.path().join("out");
    let r = run(&[
        "data".as_ref(),
        "vlnce".as_ref(),
        "--episodes".as_ref(),
        bomb.as_os_str(),
        "--gt".as_ref(),
        gt.as_os_str(),
        "--frames".as_ref(),
        frames.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    refused(&r, 1, &["bomb.json.gz"]);
    assert!(!out.join("manifest.json").exists());
}

#[test]
fn scene_files_that_never_end_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.png").display().to_string();
    let r = run(&os(&[
        "sim",
        "render",
        "--scene",
        "/dev/zero",
        "--pose",
        "1,1,0",
        "--out",
        &out,
    ]));
    refused(&r, 1, &["/dev/zero", &ego_sim::MAX_SCENE_BYTES.to_string()]);
}

#[test]
fn an_export_over_its_own_dataset_is_refused_and_the_manifest_kept() {
    let dir = tempfile::tempdir().unwrap();
    let good = fixture("poses/turn_then_forward.tum");
    let built = poses(dir.path(), &good, &[]);
    assert_eq!(built.code, 0, "{}", built.stderr);
    let ds = dir.path().join("out");
    let manifest = ds.join("manifest.json");
    let before = std::fs::read(&manifest).unwrap();
    let r = run(&[
        "data".as_ref(),
        "export".as_ref(),
        "--format".as_ref(),
        "ms-swift".as_ref(),
        "--in".as_ref(),
        ds.as_os_str(),
        "--out".as_ref(),
        manifest.as_os_str(),
    ]);
    assert_ne!(r.code, 0, "{}", r.stderr);
    assert_eq!(std::fs::read(&manifest).unwrap(), before);
}

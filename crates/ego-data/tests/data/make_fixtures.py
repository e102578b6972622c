#!/usr/bin/env python3
"""Writes the small fixtures of ego-data's tests, to the documented formats.

Rerun from the repository root (needs Pillow):

    python3 crates/ego-data/tests/data/make_fixtures.py

Everything under poses/, egotaskqa/ and vlnce/ is rewritten. export/ is not
written here: it holds the expected bytes of the exports of the poses fixture,
rewritten by `EGO_BLESS=1 cargo test -p ego-data --test export export_bytes`.
Frames are 32x24 JPEGs whose colour encodes the frame number, so a test can
tell frames apart after resizing.

- poses/: a TUM trajectory at 10 Hz, OpenCV camera-to-world, y down: 1.5 s
  turning left 30 degrees in place, then 1.5 s walking 1 m straight ahead;
  31 frames; the annotation; a trajectory with a 7-number line; a KITTI copy.
- egotaskqa/: per_act_intervals.json with one video (`v1`, P1) of three
  actions, frames 10..114 at videos/v1/fpv1/img_{f+1:05}.jpg, a TUM
  trajectory at 24 fps (poses/v1/fpv1.tum), and intervals with end < start.
- vlnce/: a 10-action R2R episode (9 moves and the stop), .json.gz episodes
  and ground truth, 10 frames at frames/7/0000.jpg...
"""

import gzip
import json
import math
import shutil
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parent


def frame(path: Path, i: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    img = Image.new("RGB", (32, 24), ((i * 37) % 256, (i * 11) % 256, 255 - (i * 5) % 256))
    img.save(path, quality=90)


def quat_yaw_left(deg: float):
    """Rotation about the camera's -y (up) by deg: (qx, qy, qz, qw)."""
    h = math.radians(deg) / 2
    return (0.0, -math.sin(h), 0.0, math.cos(h))


def fmt(v: float) -> str:
    s = f"{v:.9f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def poses() -> None:
    d = ROOT / "poses"
    lines = ["# timestamp tx ty tz qx qy qz qw (camera-to-world, OpenCV axes)"]
    kitti = []
    for i in range(31):
        t = i / 10
        if i <= 15:
            yaw, pos = 30.0 * i / 15, (0.0, 0.0, 0.0)
        else:
            yaw = 30.0
            s = (i - 15) / 15  # metres walked
            # forward after a 30-degree left turn: z' = (-sin 30, 0, cos 30)
            pos = (-0.5 * s, 0.0, math.cos(math.radians(30)) * s)
        q = quat_yaw_left(yaw)
        lines.append(" ".join(fmt(v) for v in (t, *pos, *q)))
        a = math.radians(yaw)
        c, sn = math.cos(a), math.sin(a)
        # columns x=(c,0,s), y=(0,1,0), z=(-s,0,c)
        r = [[c, 0.0, -sn], [0.0, 1.0, 0.0], [sn, 0.0, c]]
        kitti.append(" ".join(fmt(v) for v in (*r[0], pos[0], *r[1], pos[1], *r[2], pos[2])))
        frame(d / "frames" / f"{i:04}.jpg", i)
    (d / "turn_then_forward.tum").write_text("\n".join(lines) + "\n")
    (d / "turn_then_forward.kitti").write_text("\n".join(kitti) + "\n")
    bad = lines[:5] + ["0.4 0 0 0 0 0 0"] + lines[6:]
    (d / "seven_numbers.tum").write_text("\n".join(bad) + "\n")
    (d / "annotations.json").write_text(
        json.dumps({"instruction": "Turn left and walk to the red chair, then pick up the cup",
                    "final_action": "Pick up the cup"}, indent=2) + "\n")


def egotaskqa() -> None:
    d = ROOT / "egotaskqa"
    d.mkdir(parents=True, exist_ok=True)
    intervals = {
        "v1": {
            "P1": [
                ["Get [tank] from [table] using [hand]", 70, 80, "water the plant"],
                ["Open [tank] using [hand]", 85, 95, "water the plant"],
                ["Put [tank] to [shelf] using [hand]", 100, 110, "water the plant"],
            ]
        }
    }
    (d / "per_act_intervals.json").write_text(json.dumps(intervals, indent=1) + "\n")
    bad = {"v1": {"P1": [["Open [tank] using [hand]", 85, 95, "t"], ["Close [tank]", 120, 100, "t"]]}}
    (d / "end_before_start.json").write_text(json.dumps(bad, indent=1) + "\n")
    for f in range(10, 115):
        frame(d / "videos" / "v1" / "fpv1" / f"img_{f + 1:05}.jpg", f)
    # poses: 0.05 m/frame forward before frame 70, 2 deg/frame left turn in
    # [80, 85), 0.03 m/frame forward in [95, 100), still otherwise.
    lines = []
    yaw, x, z = 0.0, 0.0, 0.0
    for f in range(0, 115):
        q = quat_yaw_left(yaw)
        lines.append(" ".join(fmt(v) for v in (f / 24, x, 0.0, z, *q)))
        step = 0.05 if f < 70 else 0.03 if 95 <= f < 100 else 0.0
        a = math.radians(yaw)
        x, z = x - math.sin(a) * step, z + math.cos(a) * step
        if 80 <= f < 85:
            yaw += 2.0
    p = d / "poses" / "v1"
    p.mkdir(parents=True, exist_ok=True)
    (p / "fpv1.tum").write_text("\n".join(lines) + "\n")


def vlnce() -> None:
    d = ROOT / "vlnce"
    episode = {
        "episode_id": 7,
        "trajectory_id": 70,
        "scene_id": "mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb",
        "start_position": [1.0, 0.0, 2.0],
        "start_rotation": [0.0, 0.0, 0.0, 1.0],
        "info": {"geodesic_distance": 2.0},
        "goals": [{"position": [2.0, 0.0, 0.5], "radius": 3.0}],
        "reference_path": [[1.0, 0.0, 2.0], [2.0, 0.0, 0.5]],
        "instruction": {"instruction_text": "Walk past the sofa and stop at the door. ",
                        "instruction_tokens": [1, 2, 3]},
    }
    actions = [1, 1, 2, 1, 3, 2, 1, 1, 3, 0]  # 9 moves and the stop
    gt = {"7": {"locations": [[1.0, 0.0, 2.0]] * len(actions), "forward_steps": 5, "actions": actions}}
    d.mkdir(parents=True, exist_ok=True)
    with gzip.GzipFile(d / "R2R.json.gz", "wb", mtime=0) as f:
        f.write(json.dumps({"episodes": [episode]}).encode())
    with gzip.GzipFile(d / "R2R_gt.json.gz", "wb", mtime=0) as f:
        f.write(json.dumps(gt).encode())
    for i in range(len(actions)):
        frame(d / "frames" / "7" / f"{i:04}.jpg", i)


if __name__ == "__main__":
    for sub in ("poses", "egotaskqa", "vlnce"):
        shutil.rmtree(ROOT / sub, ignore_errors=True)
    poses()
    egotaskqa()
    vlnce()

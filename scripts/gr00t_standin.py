#!/usr/bin/env python3
"""A stand-in for Isaac-GR00T N1.5's inference server (ZMQ REP + msgpack +
numpy arrays as {"__ndarray_class__": True, "as_npy": <np.save bytes>}),
serving the `unitree_g1` data config.

Endpoints: ping, get_modality_config, get_action. get_action checks the
observation's keys, shapes and dtypes (video.rs_view (1,H,W,3) uint8,
state.{left,right}_{arm,hand} (1,7) float, annotation.human.task_description
[str]) and answers action.* chunks of shape (16, 7) float32, or
{"error": msg}. --delay-first S sleeps S seconds before the first reply (the
client's timeout and socket recreation). Each request is a JSON line in --log.

Used by crates/ego-g1/tests/g1_gr00t.rs; prints "ready" once bound.
"""

import argparse
import io
import json
import sys
import time

import msgpack
import numpy as np
import zmq

PARTS = ["left_arm", "right_arm", "left_hand", "right_hand"]


def decode(obj):
    if isinstance(obj, dict) and obj.get("__ndarray_class__"):
        return np.load(io.BytesIO(obj["as_npy"]), allow_pickle=False)
    return obj


def encode(obj):
    if isinstance(obj, np.ndarray):
        buf = io.BytesIO()
        np.save(buf, obj, allow_pickle=False)
        return {"__ndarray_class__": True, "as_npy": buf.getvalue()}
    return obj


def check(obs):
    if not isinstance(obs, dict):
        return "observation is not a map"
    want = {"video.rs_view", "annotation.human.task_description"} | {f"state.{p}" for p in PARTS}
    if set(obs) != want:
        return f"keys {sorted(obs)} != {sorted(want)}"
    v = obs["video.rs_view"]
    if not (isinstance(v, np.ndarray) and v.dtype == np.uint8 and v.ndim == 4
            and v.shape[0] == 1 and v.shape[3] == 3):
        return f"video.rs_view must be (1,H,W,3) uint8, got {getattr(v, 'shape', type(v))}"
    for p in PARTS:
        s = obs[f"state.{p}"]
        if not (isinstance(s, np.ndarray) and s.shape == (1, 7) and s.dtype.kind == "f"):
            return f"state.{p} must be (1,7) float, got {getattr(s, 'shape', type(s))}"
    t = obs["annotation.human.task_description"]
    if not (isinstance(t, list) and len(t) == 1 and isinstance(t[0], str) and t[0]):
        return "annotation.human.task_description must be [text]"
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=0, help="0: any free port, printed after ready")
    ap.add_argument("--log", required=True)
    ap.add_argument("--delay-first", type=float, default=0.0)
    args = ap.parse_args()
    sock = zmq.Context().socket(zmq.REP)
    if args.port == 0:
        port = sock.bind_to_random_port("tcp://127.0.0.1")
    else:
        port = args.port
        sock.bind(f"tcp://127.0.0.1:{port}")
    log = open(args.log, "a", buffering=1)
    print(f"ready {port}", flush=True)
    n = 0
    while True:
        req = msgpack.unpackb(sock.recv(), object_hook=decode)
        n += 1
        ep = req.get("endpoint")
        entry = {"n": n, "endpoint": ep}
        if ep == "ping":
            reply = {"status": "ok", "message": "Server is running"}
        elif ep == "get_modality_config":
            reply = {"video": ["video.rs_view"], "state": [f"state.{p}" for p in PARTS],
                     "action": [f"action.{p}" for p in PARTS]}
        elif ep == "get_action":
            obs = req.get("data")
            err = check(obs)
            entry["error"] = err
            if err is None:
                entry["task"] = obs["annotation.human.task_description"][0]
                entry["video_shape"] = list(obs["video.rs_view"].shape)
                base = float(n)
                reply = {f"action.{p}": (np.arange(16 * 7, dtype=np.float32).reshape(16, 7) / 100.0
                                         + base).astype(np.float32) for p in PARTS}
            else:
                reply = {"error": err}
        else:
            reply = {"error": f"unknown endpoint {ep}"}
        log.write(json.dumps(entry) + "\n")
        if n == 1 and args.delay_first > 0:
            time.sleep(args.delay_first)
        sock.send(msgpack.packb(reply, default=encode))
    return 0


if __name__ == "__main__":
    sys.exit(main())

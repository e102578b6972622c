#!/usr/bin/env python3
"""A stand-in for the G1 image server: a pyzmq PUB socket sending one JPEG per
message, optionally prefixed by struct.pack('<dI', timestamp, frame_id).

Used by crates/ego-g1/tests/g1_camera.rs:
    python3 scripts/g1_image_standin.py --jpeg frame.jpg --port 5599 --prefix --count 100
Prints "ready" once bound, sends --count frames at --rate Hz, then exits.
"""

import argparse
import struct
import sys
import time

import zmq


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--jpeg", required=True)
    ap.add_argument("--port", type=int, default=0, help="0: any free port, printed after ready")
    ap.add_argument("--prefix", action="store_true")
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--rate", type=float, default=30.0)
    ap.add_argument("--log", help="unused; accepted for the test harness")
    args = ap.parse_args()
    jpeg = open(args.jpeg, "rb").read()
    sock = zmq.Context().socket(zmq.PUB)
    if args.port == 0:
        port = sock.bind_to_random_port("tcp://127.0.0.1")
    else:
        port = args.port
        sock.bind(f"tcp://127.0.0.1:{port}")
    print(f"ready {port}", flush=True)
    for i in range(args.count):
        msg = struct.pack("<dI", time.time(), 1000 + i) + jpeg if args.prefix else jpeg
        sock.send(msg)
        time.sleep(1.0 / args.rate)
    return 0


if __name__ == "__main__":
    sys.exit(main())

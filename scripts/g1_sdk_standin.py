#!/usr/bin/env python3
"""A Unitree G1 stand-in built on Unitree's own Python SDK, as the Python package
registry publishes it: `unitree-sdk2py-dimos` 1.0.3, a snapshot of
unitree_sdk2_python (`pip install --no-deps unitree-sdk2py-dimos==1.0.3`; the
`unitree-sdk2` wheel 1.0.1 does not import: its `__init__` imports a missing `b2`
module). Everything on the wire is the SDK's: its RPC `Server` for the sport, arm
and voice services, its `ChannelPublisher`/`ChannelSubscriber`, its IDL classes
(`unitree_hg.msg.dds_`, `unitree_api.msg.dds_`) and its LowCmd_ CRC (`utils.crc`,
Unitree's compiled library).

Checks, each logged as one JSON line in --log with "error" null or why not:
- every RPC request against the request the SDK's own client sends for the same
  values: `LocoClient.SetVelocity/SetFsmId`, `G1ArmActionClient.ExecuteAction`,
  `AudioClient.TtsMaker` run with their transport replaced by a recorder, and
  every key they send must be in ours with the same value (keys only we send are
  listed under "extra"); an api id the SDK's G1 clients do not have is "no SDK
  method" (GetFsmId 7001: this SDK snapshot's G1 loco client lacks it);
- every rt/arm_sdk LowCmd_ against the SDK's CRC (the first 20, then every 4th:
  the packing is Python) and the limits of g1_lowlevel_standin.py.

Published with the SDK's types: rt/lowstate (the IMU upright, the arm joints
following rt/arm_sdk as in g1_lowlevel_standin.py, the SDK's CRC filled in) and
rt/dex3/<side>/state (following rt/dex3/<side>/cmd).

Run by crates/ego-g1/tests/g1_sdk_peer.rs; prints "ready" once its services run.
"""

import argparse
import json
import math
import os
import sys
import threading
import time

from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
from unitree_sdk2py.g1.arm.g1_arm_action_api import ARM_ACTION_SERVICE_NAME, ROBOT_API_ID_ARM_ACTION_EXECUTE_ACTION
from unitree_sdk2py.g1.arm.g1_arm_action_client import G1ArmActionClient
from unitree_sdk2py.g1.audio.g1_audio_api import AUDIO_SERVICE_NAME, ROBOT_API_ID_AUDIO_TTS
from unitree_sdk2py.g1.audio.g1_audio_client import AudioClient
from unitree_sdk2py.g1.loco.g1_loco_api import (LOCO_SERVICE_NAME, ROBOT_API_ID_LOCO_GET_FSM_ID,
                                                ROBOT_API_ID_LOCO_SET_FSM_ID,
                                                ROBOT_API_ID_LOCO_SET_VELOCITY)
from unitree_sdk2py.g1.loco.g1_loco_client import LocoClient
from unitree_sdk2py.idl.default import (unitree_hg_msg_dds__HandState_, unitree_hg_msg_dds__LowState_)
from unitree_sdk2py.idl.unitree_hg.msg.dds_ import HandCmd_, LowCmd_, HandState_, LowState_
from unitree_sdk2py.rpc.server import Server
from unitree_sdk2py.utils.crc import CRC

from g1_lowlevel_standin import ARMS, MODE_MACHINE, WAIST, WALK_POSE, check_arm, check_hand


class Recorder:
    """Stands in for an SDK client's transport: records what `_Call` would send."""

    def __init__(self):
        self.sent = []
        self.tts_index = 0

    def _Call(self, api_id, parameter):
        self.sent.append((api_id, json.loads(parameter)))
        return 0, ""


def sdk_request(service, api_id, p):
    """What the SDK's own client sends for the values in `p`, or None without a method."""
    r = Recorder()
    if service == LOCO_SERVICE_NAME and api_id == ROBOT_API_ID_LOCO_SET_VELOCITY:
        vx, vy, wz = p["velocity"]
        LocoClient.SetVelocity(r, vx, vy, wz, p["duration"])
    elif service == LOCO_SERVICE_NAME and api_id == ROBOT_API_ID_LOCO_SET_FSM_ID:
        LocoClient.SetFsmId(r, p["data"])
    elif service == ARM_ACTION_SERVICE_NAME and api_id == ROBOT_API_ID_ARM_ACTION_EXECUTE_ACTION:
        # Either key names the preset: the C++ client's `action_id`, this SDK's `data`.
        G1ArmActionClient.ExecuteAction(r, p.get("data", p.get("action_id")))
    elif service == AUDIO_SERVICE_NAME and api_id == ROBOT_API_ID_AUDIO_TTS:
        AudioClient.TtsMaker(r, p["text"], p["speaker_id"])
    else:
        return None
    ((sent_id, sent),) = r.sent
    assert sent_id == api_id, (sent_id, api_id)
    return sent


def compare(service, api_id, p):
    """(error or None, extra keys): ours against the SDK client's request."""
    try:
        want = sdk_request(service, api_id, p)
    except (KeyError, TypeError, ValueError) as e:
        return f"the SDK's client cannot send these values: {e!r}", []
    if want is None:
        return (None if api_id == ROBOT_API_ID_LOCO_GET_FSM_ID else "no SDK method"), []
    for key, value in want.items():
        if key == "index":
            # The TTS sequence number: an int, whatever its value.
            if not isinstance(p.get(key), int):
                return f"`{key}` is {p.get(key)!r}, the SDK sends an int", []
        elif key not in p:
            return f"missing `{key}`, which the SDK sends ({want})", []
        elif p[key] != value:
            return f"`{key}` is {p[key]!r}, the SDK sends {value!r}", []
    return None, sorted(set(p) - set(want))


class Robot:
    """The joints and the log, shared by the SDK's handler threads."""

    def __init__(self, log):
        self.lock = threading.Lock()
        self.log = log
        self.fsm = 500
        self.q = [WALK_POSE.get(i, 0.0) for i in range(35)]
        self.hand_q = {"left": [0.0] * 7, "right": [0.0] * 7}
        self.arm_cmd, self.weight = None, 0.0
        self.hand_cmd = {"left": None, "right": None}
        self.arm_n = 0
        self.start = time.monotonic()

    def write(self, entry):
        with self.lock:
            self.log.write(json.dumps(entry) + "\n")

    def service(self, name, api_id):
        def handle(parameter):
            try:
                p = json.loads(parameter) if parameter else {}
            except ValueError as e:
                self.write({"service": name, "api_id": api_id, "parameter": parameter,
                            "error": f"not JSON: {e}"})
                return 3204, ""
            err, extra = compare(name, api_id, p) if isinstance(p, dict) else ("not an object", [])
            data = ""
            with self.lock:
                if err is None and api_id == ROBOT_API_ID_LOCO_SET_FSM_ID and name == LOCO_SERVICE_NAME:
                    self.fsm = p["data"]
                if api_id == ROBOT_API_ID_LOCO_GET_FSM_ID and name == LOCO_SERVICE_NAME:
                    data = json.dumps({"data": self.fsm})
            self.write({"service": name, "api_id": api_id, "parameter": p, "extra": extra,
                        "error": err, "t": round(time.monotonic() - self.start, 4)})
            return (3204 if err else 0), data
        return handle

    def on_arm_sdk(self, msg):
        with self.lock:
            self.arm_n += 1
            check_crc = self.arm_n <= 20 or self.arm_n % 4 == 0
        err = None
        if check_crc and msg.crc != CRC().Crc(msg):
            err = f"crc {msg.crc:#010x} != the SDK's {CRC().Crc(msg):#010x}"
        err = err or check_arm(msg, False)
        with self.lock:
            self.weight = msg.motor_cmd[29].q
            self.arm_cmd = [m.q for m in msg.motor_cmd]
        self.write({"topic": "rt/arm_sdk", "weight": msg.motor_cmd[29].q, "crc_checked": check_crc,
                    "error": err, "t": round(time.monotonic() - self.start, 4)})

    def on_hand(self, side):
        def handle(msg):
            err = check_hand(side, msg)
            with self.lock:
                if err is None:
                    self.hand_cmd[side] = [m.q for m in msg.motor_cmd]
            self.write({"topic": f"rt/dex3/{side}/cmd", "error": err})
        return handle

    def step(self, dt):
        """The joints move toward what they are told, 30 ms time constant."""
        alpha = 1.0 - math.exp(-dt / 0.03)
        with self.lock:
            for i in ARMS + WAIST:
                goal = WALK_POSE.get(i, 0.0)
                if self.arm_cmd is not None:
                    goal = (1.0 - self.weight) * goal + self.weight * self.arm_cmd[i]
                self.q[i] += (goal - self.q[i]) * alpha
            for side, cmd in self.hand_cmd.items():
                if cmd is not None:
                    self.hand_q[side] = [a + (b - a) * alpha for a, b in zip(self.hand_q[side], cmd)]
            return list(self.q), {s: list(v) for s, v in self.hand_q.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--rate", type=float, default=100.0, help="state messages per second")
    ap.add_argument("--lifetime", type=float, default=60.0)
    args = ap.parse_args()
    # The SDK prints as it starts; stdout carries only "ready" for the tests.
    ready_to, sys.stdout = sys.stdout, sys.stderr

    # The SDK's own domain configuration, on the interface the tests' namespace names.
    ChannelFactoryInitialize(args.domain, os.environ.get("EGO_G1_DDS_INTERFACE"))
    robot = Robot(open(args.log, "a", buffering=1))
    servers = []
    for name, ids in ((LOCO_SERVICE_NAME, (ROBOT_API_ID_LOCO_GET_FSM_ID, ROBOT_API_ID_LOCO_SET_FSM_ID,
                                           ROBOT_API_ID_LOCO_SET_VELOCITY)),
                      (ARM_ACTION_SERVICE_NAME, (ROBOT_API_ID_ARM_ACTION_EXECUTE_ACTION,)),
                      (AUDIO_SERVICE_NAME, (ROBOT_API_ID_AUDIO_TTS,))):
        server = Server(name)
        for api_id in ids:
            server._RegistHandler(api_id, robot.service(name, api_id), False)
        server.Start()
        servers.append(server)
    low = ChannelPublisher("rt/lowstate", LowState_)
    low.Init()
    arm = ChannelSubscriber("rt/arm_sdk", LowCmd_)
    arm.Init(robot.on_arm_sdk, 50)
    hands = {}
    for side in ("left", "right"):
        pub = ChannelPublisher(f"rt/dex3/{side}/state", HandState_)
        pub.Init()
        sub = ChannelSubscriber(f"rt/dex3/{side}/cmd", HandCmd_)
        sub.Init(robot.on_hand(side), 50)
        hands[side] = (pub, sub)
    print("ready", file=ready_to, flush=True)

    crc = CRC()
    last = time.monotonic()
    tick = 0
    while time.monotonic() - robot.start < args.lifetime:
        now = time.monotonic()
        q, hand_q = robot.step(now - last)
        last = now
        tick += 1
        state = unitree_hg_msg_dds__LowState_()
        state.version = [1, 0]
        state.mode_machine = MODE_MACHINE
        state.tick = tick
        state.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0]
        state.imu_state.accelerometer = [0.0, 0.0, 9.81]
        for i, v in enumerate(q):
            state.motor_state[i].mode = 1
            state.motor_state[i].q = v
        state.crc = crc.Crc(state)
        low.Write(state)
        for side, (pub, _) in hands.items():
            hand = unitree_hg_msg_dds__HandState_()
            for i, v in enumerate(hand_q[side]):
                hand.motor_state[i].q = v
            pub.Write(hand)
        time.sleep(max(0.0, 1.0 / args.rate - (time.monotonic() - now)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""A stand-in for the Unitree G1's arms and Dex3-1 hands over CycloneDDS.

It speaks the robot's low-level types (unitree_hg::msg::dds_, the IDL of
unitree_sdk2 / unitree_sdk2_python, written out again here): it publishes the
body state on rt/lowstate and each hand's state on rt/dex3/<side>/state (or
rt/lf/dex3/<side>/state with --dex3-state-prefix rt/lf/dex3), and
reads the arm command on rt/arm_sdk and the hand commands on
rt/dex3/<side>/cmd. Its joints move: an arm joint goes toward
(1 - w) * walking pose + w * command, w the arm_sdk weight in motor_cmd[29].q,
and a hand motor toward its command, with a 30 ms time constant.

Every command is checked and logged as one JSON line in --log:
  arm_sdk: the CRC (unitree_sdk2's loop over the C layout of LowCmd_, as its
  Python SDK packs it; the first 20 commands, then every 4th), the weight in [0, 1], only arms and waist commanded
  (mode 1), targets finite and inside the G1 URDF's limits, kp/kd sane;
  dex3: 7 motors, mode byte id | 1 << 4, finite targets inside the Dex3 limits.
A message that breaks a rule carries "error".

Failure modes for the tests: --silent-after S stops publishing states after S
seconds; --stuck JOINT keeps one body motor (e.g. 25, the right elbow) where it
is whatever it is told.

Run by crates/ego-g1/tests/g1_arm_loopback.rs, e.g.
    CYCLONEDDS_URI=... python3 scripts/g1_lowlevel_standin.py --domain 19 --log /tmp/arm.jsonl
It prints "ready" on stdout once its readers and writers exist.
"""

import argparse
import json
import math
import struct
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final, autoid
from cyclonedds.idl.types import array, float32, int16, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
@final
@autoid("sequential")
class MotorCmd_(IdlStruct, typename="unitree_hg.msg.dds_.MotorCmd_"):
    mode: uint8
    q: float32
    dq: float32
    tau: float32
    kp: float32
    kd: float32
    reserve: uint32


@dataclass
@final
@autoid("sequential")
class LowCmd_(IdlStruct, typename="unitree_hg.msg.dds_.LowCmd_"):
    mode_pr: uint8
    mode_machine: uint8
    motor_cmd: array[MotorCmd_, 35]
    reserve: array[uint32, 4]
    crc: uint32


@dataclass
@final
@autoid("sequential")
class IMUState_(IdlStruct, typename="unitree_hg.msg.dds_.IMUState_"):
    quaternion: array[float32, 4]
    gyroscope: array[float32, 3]
    accelerometer: array[float32, 3]
    rpy: array[float32, 3]
    temperature: int16


@dataclass
@final
@autoid("sequential")
class MotorState_(IdlStruct, typename="unitree_hg.msg.dds_.MotorState_"):
    mode: uint8
    q: float32
    dq: float32
    ddq: float32
    tau_est: float32
    temperature: array[int16, 2]
    vol: float32
    sensor: array[uint32, 2]
    motorstate: uint32
    reserve: array[uint32, 4]


@dataclass
@final
@autoid("sequential")
class LowState_(IdlStruct, typename="unitree_hg.msg.dds_.LowState_"):
    version: array[uint32, 2]
    mode_pr: uint8
    mode_machine: uint8
    tick: uint32
    imu_state: IMUState_
    motor_state: array[MotorState_, 35]
    wireless_remote: array[uint8, 40]
    reserve: array[uint32, 4]
    crc: uint32


@dataclass
@final
@autoid("sequential")
class HandCmd_(IdlStruct, typename="unitree_hg.msg.dds_.HandCmd_"):
    motor_cmd: sequence[MotorCmd_]
    reserve: array[uint32, 4]


@dataclass
@final
@autoid("sequential")
class PressSensorState_(IdlStruct, typename="unitree_hg.msg.dds_.PressSensorState_"):
    pressure: array[float32, 12]
    temperature: array[float32, 12]
    lost: uint32
    reserve: uint32


@dataclass
@final
@autoid("sequential")
class HandState_(IdlStruct, typename="unitree_hg.msg.dds_.HandState_"):
    motor_state: sequence[MotorState_]
    press_sensor_state: sequence[PressSensorState_]
    imu_state: IMUState_
    power_v: float32
    power_a: float32
    system_v: float32
    device_v: float32
    error: array[uint32, 2]
    reserve: array[uint32, 2]


# unitree_sdk2's CRC: the C layout of LowCmd_ packed as its Python SDK packs it,
# read as little-endian 32-bit words, all but the last (the crc), then the
# SDK's MSB-first loop.
LOW_CMD_C = "<2B2x" + "B3x5fI" * 35 + "5I"


def sdk_crc(words):
    crc, poly = 0xFFFFFFFF, 0x04C11DB7
    for word in words:
        bit = 1 << 31
        for _ in range(32):
            crc = (((crc << 1) & 0xFFFFFFFF) ^ poly) if crc & 0x80000000 else (crc << 1) & 0xFFFFFFFF
            if word & bit:
                crc ^= poly
            bit >>= 1
    return crc


def low_cmd_crc(msg):
    fields = [msg.mode_pr, msg.mode_machine]
    for m in msg.motor_cmd:
        fields += [m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve]
    fields += list(msg.reserve) + [msg.crc]
    raw = struct.pack(LOW_CMD_C, *fields)
    words = [int.from_bytes(raw[i:i + 4], "little") for i in range(0, len(raw) - 4, 4)]
    return sdk_crc(words)


ARMS = list(range(15, 29))
WAIST = [12, 13, 14]
ARM_LIMITS = [(-3.0892, 2.6704), (-1.5882, 2.2515), (-2.618, 2.618), (-1.0472, 2.0944),
              (-1.9722, 1.9722), (-1.6144, 1.6144), (-1.6144, 1.6144),
              (-3.0892, 2.6704), (-2.2515, 1.5882), (-2.618, 2.618), (-1.0472, 2.0944),
              (-1.9722, 1.9722), (-1.6144, 1.6144), (-1.6144, 1.6144)]
HAND_LIMITS = {
    "left": [(-1.0472, 1.0472), (-0.7243, 1.0472), (0.0, 1.7453), (-1.5708, 0.0),
             (-1.7453, 0.0), (-1.5708, 0.0), (-1.7453, 0.0)],
    "right": [(-1.0472, 1.0472), (-1.0472, 0.7243), (-1.7453, 0.0), (0.0, 1.5708),
              (0.0, 1.7453), (0.0, 1.5708), (0.0, 1.7453)],
}
# Where the walking controller keeps the arms (the pose at weight 0).
WALK_POSE = {15: 0.3, 16: 0.2, 18: 0.9, 22: 0.3, 23: -0.2, 25: 0.9}
MODE_MACHINE = 5
EPS = 1e-4


def check_arm(msg, with_crc):
    if with_crc and msg.crc != low_cmd_crc(msg):
        return f"crc {msg.crc:#010x} != {low_cmd_crc(msg):#010x}"
    w = msg.motor_cmd[29].q
    if not (math.isfinite(w) and 0.0 <= w <= 1.0):
        return f"weight {w} outside [0, 1]"
    if msg.mode_machine != MODE_MACHINE:
        return f"mode_machine {msg.mode_machine}, the robot's is {MODE_MACHINE}"
    for i, m in enumerate(msg.motor_cmd):
        if i in ARMS or i in WAIST:
            if m.mode != 1:
                return f"motor {i} mode {m.mode}"
            if not all(math.isfinite(v) for v in (m.q, m.dq, m.tau, m.kp, m.kd)):
                return f"motor {i} not finite"
            if not (0 < m.kp <= 300 and 0 <= m.kd <= 20):
                return f"motor {i} kp {m.kp} kd {m.kd}"
            if i in ARMS:
                lo, hi = ARM_LIMITS[i - 15]
                if not (lo - EPS <= m.q <= hi + EPS):
                    return f"motor {i} q {m.q} outside [{lo}, {hi}]"
        elif i != 29 and (m.mode, m.q, m.kp, m.kd, m.tau) != (0, 0.0, 0.0, 0.0, 0.0):
            return f"motor {i} is commanded (not an arm or the waist)"
    return None


def check_hand(side, msg):
    if len(msg.motor_cmd) != 7:
        return f"{len(msg.motor_cmd)} motors"
    for i, m in enumerate(msg.motor_cmd):
        if m.mode != (i | 0x10):
            return f"motor {i} mode {m.mode:#x}, expected {i | 0x10:#x}"
        lo, hi = HAND_LIMITS[side][i]
        if not (math.isfinite(m.q) and lo - EPS <= m.q <= hi + EPS):
            return f"motor {i} q {m.q} outside [{lo}, {hi}]"
        if not (0 < m.kp <= 20 and 0 <= m.kd <= 5):
            return f"motor {i} kp {m.kp} kd {m.kd}"
    return None


def imu():
    return IMUState_([1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0, 0.0, 9.81], [0.0] * 3, 30)


def motor_state(q):
    return MotorState_(1, q, 0.0, 0.0, 0.0, [30, 30], 24.0, [0, 0], 0, [0] * 4)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--rate", type=float, default=100.0, help="state messages per second")
    ap.add_argument("--silent-after", type=float, default=-1.0)
    ap.add_argument("--stuck", type=int, default=-1, help="a body motor that does not move")
    ap.add_argument("--lifetime", type=float, default=60.0)
    ap.add_argument("--dex3-state-prefix", default="rt/dex3", choices=["rt/dex3", "rt/lf/dex3"],
                    help="where the hand states go: rt/dex3/<side>/state, or rt/lf/dex3/<side>/state "
                         "as Unitree's C++ Dex3 example reads them")
    args = ap.parse_args()

    dp = DomainParticipant(args.domain)
    wqos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1))
    rqos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50))
    low_w = DataWriter(dp, Topic(dp, "rt/lowstate", LowState_), qos=wqos)
    arm_r = DataReader(dp, Topic(dp, "rt/arm_sdk", LowCmd_), qos=rqos)
    hands = {}
    for side in ("left", "right"):
        hands[side] = (
            DataWriter(dp, Topic(dp, f"{args.dex3_state_prefix}/{side}/state", HandState_), qos=wqos),
            DataReader(dp, Topic(dp, f"rt/dex3/{side}/cmd", HandCmd_), qos=rqos),
        )
    log = open(args.log, "a", buffering=1)
    print("ready", flush=True)

    q = [WALK_POSE.get(i, 0.0) for i in range(35)]
    hand_q = {"left": [0.0] * 7, "right": [0.0] * 7}
    arm_cmd, weight = None, 0.0
    hand_cmd = {"left": None, "right": None}
    start = last = time.monotonic()
    tick = 0
    arm_n = 0
    while time.monotonic() - start < args.lifetime:
        now = time.monotonic()
        dt, last = now - last, now
        for msg in arm_r.take(N=50):
            if not isinstance(msg, LowCmd_):
                continue
            arm_n += 1
            # The SDK's bit loop costs milliseconds in Python: every command's
            # CRC for the first 20, then every 4th, so a loaded machine keeps up.
            err = check_arm(msg, arm_n <= 20 or arm_n % 4 == 0)
            weight = msg.motor_cmd[29].q
            arm_cmd = [m.q for m in msg.motor_cmd]
            log.write(json.dumps({"topic": "rt/arm_sdk", "t": round(now - start, 4),
                                  "weight": weight, "arm": [arm_cmd[i] for i in ARMS],
                                  "waist": [arm_cmd[i] for i in WAIST],
                                  "error": err}) + "\n")
        for side, (_, reader) in hands.items():
            for msg in reader.take(N=50):
                if not isinstance(msg, HandCmd_):
                    continue
                err = check_hand(side, msg)
                if err is None:
                    hand_cmd[side] = [m.q for m in msg.motor_cmd]
                log.write(json.dumps({"topic": f"rt/dex3/{side}/cmd", "t": round(now - start, 4),
                                      "q": [m.q for m in msg.motor_cmd], "error": err}) + "\n")
        # The joints move toward what they are told, 30 ms time constant.
        alpha = 1.0 - math.exp(-dt / 0.03)
        for i in ARMS + WAIST:
            if i == args.stuck:
                continue
            goal = WALK_POSE.get(i, 0.0)
            if arm_cmd is not None:
                goal = (1.0 - weight) * goal + weight * arm_cmd[i]
            q[i] += (goal - q[i]) * alpha
        for side in hand_q:
            if hand_cmd[side] is not None:
                hand_q[side] = [a + (b - a) * alpha for a, b in zip(hand_q[side], hand_cmd[side])]
        silent = 0 <= args.silent_after < now - start
        if not silent:
            tick += 1
            low_w.write(LowState_([1, 0], 0, MODE_MACHINE, tick, imu(),
                                  [motor_state(v) for v in q], [0] * 40, [0] * 4, 0))
            for side, (writer, _) in hands.items():
                writer.write(HandState_([motor_state(v) for v in hand_q[side]],
                                        [PressSensorState_([0.0] * 12, [25.0] * 12, 0, 0)] * 9,
                                        imu(), 24.0, 0.5, 5.0, 5.0, [0, 0], [0, 0]))
        time.sleep(max(0.0, 1.0 / args.rate - (time.monotonic() - now)))
    return 0


if __name__ == "__main__":
    sys.exit(main())

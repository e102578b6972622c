#!/usr/bin/env python3
"""A stand-in for the Unitree G1's RPC services (sport, arm, voice) over CycloneDDS.

It speaks the same wire types as the robot (unitree_api::msg::dds_::Request_ and
Response_, the IDL of unitree_sdk2), listens on rt/api/<service>/request and
answers on rt/api/<service>/response with the request's identity. Every
request is checked (known api id for the service, parameter JSON with the
right keys and types, finite velocities, a finite SetVelocity duration) and
written as one JSON line to --log. A bad request is answered with 3204 (bad
parameter).

It also publishes the body state on rt/lowstate (LowState_, the types of
g1_lowlevel_standin.py) at --lowstate-rate, its IMU quaternion leaning
--tilt-deg from upright (pitch), and --tip-over-after S seconds later 40°.

Failure modes for the tests: --silent-after N answers the first N requests and
then nothing; --fail-after N answers later requests with --fail-code;
--tip-over-after S tips the IMU over.

Run by the ego-g1 tests (crates/ego-g1/tests/g1_dds_loopback.rs), e.g.
    CYCLONEDDS_URI=... python3 scripts/g1_standin.py --domain 17 --log /tmp/log.jsonl
It prints "ready" on stdout once its readers and writers exist.
"""

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass

from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final, autoid
from cyclonedds.idl.types import int32, int64, uint8, sequence
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from g1_lowlevel_standin import LowState_, MODE_MACHINE, IMUState_, motor_state


@dataclass
@final
@autoid("sequential")
class RequestIdentity_(IdlStruct, typename="unitree_api.msg.dds_.RequestIdentity_"):
    id: int64
    api_id: int64


@dataclass
@final
@autoid("sequential")
class RequestLease_(IdlStruct, typename="unitree_api.msg.dds_.RequestLease_"):
    id: int64


@dataclass
@final
@autoid("sequential")
class RequestPolicy_(IdlStruct, typename="unitree_api.msg.dds_.RequestPolicy_"):
    priority: int32
    noreply: bool


@dataclass
@final
@autoid("sequential")
class RequestHeader_(IdlStruct, typename="unitree_api.msg.dds_.RequestHeader_"):
    identity: RequestIdentity_
    lease: RequestLease_
    policy: RequestPolicy_


@dataclass
@final
@autoid("sequential")
class Request_(IdlStruct, typename="unitree_api.msg.dds_.Request_"):
    header: RequestHeader_
    parameter: str
    binary: sequence[uint8]


@dataclass
@final
@autoid("sequential")
class ResponseStatus_(IdlStruct, typename="unitree_api.msg.dds_.ResponseStatus_"):
    code: int32


@dataclass
@final
@autoid("sequential")
class ResponseHeader_(IdlStruct, typename="unitree_api.msg.dds_.ResponseHeader_"):
    identity: RequestIdentity_
    status: ResponseStatus_


@dataclass
@final
@autoid("sequential")
class Response_(IdlStruct, typename="unitree_api.msg.dds_.Response_"):
    header: ResponseHeader_
    data: str
    binary: sequence[uint8]


BAD_PARAMETER = 3204


def is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def check(service, api_id, p, arm_key="action_id"):
    """Returns None when the request is well formed, else what is wrong. The arm service
    reads its preset id from `arm_key` alone, as a firmware does: `action_id` (Unitree's
    C++ G1ArmActionClient) or `data` (the Python SDK's); other keys are ignored."""
    if service == "sport":
        if api_id == 7001:
            return None if p == {} else "GetFsmId takes {}"
        if api_id == 7101:
            return None if set(p) == {"data"} and is_int(p["data"]) else "SetFsmId takes {data:int}"
        if api_id == 7104:
            return None if set(p) == {"data"} and is_num(p["data"]) else "SetStandHeight takes {data:num}"
        if api_id == 7105:
            v, d = p.get("velocity"), p.get("duration")
            if set(p) != {"velocity", "duration"}:
                return "SetVelocity takes {velocity, duration}"
            if not (isinstance(v, list) and len(v) == 3 and all(is_num(x) for x in v)):
                return "velocity must be 3 finite numbers"
            if not (is_num(d) and 0 <= d <= 5.0):
                return "duration must be finite, 0..5 s (no continuous mode)"
            return None
        if api_id == 7106:
            return None if set(p) == {"data"} and is_int(p["data"]) else "SetTaskId takes {data:int}"
        return f"unknown sport api {api_id}"
    if service == "arm":
        if api_id == 7106:
            ok = is_int(p.get(arm_key))
            return None if ok else f"ExecuteAction reads {{{arm_key}:int}}"
        return f"unknown arm api {api_id}"
    if service == "voice":
        if api_id == 1001:
            ok = set(p) == {"index", "speaker_id", "text"} and is_int(p["index"]) \
                and is_int(p["speaker_id"]) and isinstance(p["text"], str) and p["text"]
            return None if ok else "TtsMaker takes {index:int, speaker_id:int, text:str}"
        return f"unknown voice api {api_id}"
    return f"unknown service {service}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--services", default="sport,arm,voice")
    ap.add_argument("--arm-reads", choices=["action_id", "data"], default="action_id",
                    help="the key the arm service reads its preset id from")
    ap.add_argument("--log", required=True)
    ap.add_argument("--silent-after", type=int, default=-1)
    ap.add_argument("--fail-after", type=int, default=-1)
    ap.add_argument("--fail-code", type=int, default=7302)
    ap.add_argument("--fsm", type=int, default=500, help="FSM id reported before any SetFsmId")
    ap.add_argument("--lifetime", type=float, default=60.0, help="exit after this many seconds")
    ap.add_argument("--lowstate-rate", type=float, default=100.0,
                    help="rt/lowstate messages per second (0: none)")
    ap.add_argument("--tilt-deg", type=float, default=2.0, help="the IMU's lean from upright")
    ap.add_argument("--tip-over-after", type=float, default=-1.0,
                    help="seconds after start at which the IMU leans 40 degrees")
    args = ap.parse_args()

    dp = DomainParticipant(args.domain)
    wqos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
    rqos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50))
    ends = []
    for s in args.services.split(","):
        rt = Topic(dp, f"rt/api/{s}/request", Request_)
        wt = Topic(dp, f"rt/api/{s}/response", Response_)
        ends.append((s, DataReader(dp, rt, qos=rqos), DataWriter(dp, wt, qos=wqos)))
    low_w = DataWriter(dp, Topic(dp, "rt/lowstate", LowState_),
                       qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1)))
    log = open(args.log, "a", buffering=1)
    print("ready", flush=True)
    start = time.monotonic()
    next_low, tick = start, 0

    fsm = args.fsm
    n = 0
    end = time.monotonic() + args.lifetime
    while time.monotonic() < end:
        got = False
        for service, reader, writer in ends:
            for req in reader.take(N=20):
                if not isinstance(req, Request_):
                    continue
                got = True
                n += 1
                h = req.header
                try:
                    p = json.loads(req.parameter) if req.parameter else {}
                    err = check(service, h.identity.api_id, p, args.arm_reads) if isinstance(p, dict) \
                        else "parameter is not a JSON object"
                except ValueError as e:
                    p, err = req.parameter, f"parameter is not JSON: {e}"
                silent = 0 <= args.silent_after < n
                failing = 0 <= args.fail_after < n
                code = BAD_PARAMETER if err else (args.fail_code if failing else 0)
                data = ""
                if not err and service == "sport" and h.identity.api_id == 7101:
                    fsm = p["data"]
                if not err and service == "sport" and h.identity.api_id == 7001:
                    data = json.dumps({"data": fsm})
                log.write(json.dumps({
                    "service": service, "topic": f"rt/api/{service}/request",
                    "type": type(req).__name__, "id": h.identity.id,
                    "api_id": h.identity.api_id, "noreply": h.policy.noreply,
                    "parameter": p, "error": err, "code": code, "answered": not silent,
                    "t": time.monotonic(),
                }) + "\n")
                if silent or h.policy.noreply:
                    continue
                writer.write(Response_(
                    header=ResponseHeader_(
                        identity=RequestIdentity_(id=h.identity.id, api_id=h.identity.api_id),
                        status=ResponseStatus_(code=code)),
                    data=data, binary=[]))
        now = time.monotonic()
        if args.lowstate_rate > 0 and now >= next_low:
            tipped = 0 <= args.tip_over_after < now - start
            half = math.radians(40.0 if tipped else args.tilt_deg) / 2
            tick += 1
            low_w.write(LowState_([1, 0], 0, MODE_MACHINE, tick,
                                  IMUState_([math.cos(half), 0.0, math.sin(half), 0.0], [0.0] * 3,
                                            [0.0, 0.0, 9.81], [0.0] * 3, 30),
                                  [motor_state(0.0)] * 35, [0] * 40, [0] * 4, 0))
            next_low = max(next_low + 1.0 / args.lowstate_rate, now - 0.1)
        if not got:
            time.sleep(0.002)
    return 0


if __name__ == "__main__":
    sys.exit(main())

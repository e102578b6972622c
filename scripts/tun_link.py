#!/usr/bin/env python3
"""A shaped packet link between two network namespaces, in user space: what `tc netem`
does (rate, one-way delay, random loss, a packet-count limit) for kernels built without
`sch_netem`, such as the development machine's.

Two TUN devices, one per namespace, with 10.77.0.1 (namespace A) and 10.77.0.2 (B); this
process forwards every IP packet between them. Per direction a packet waits for the link
to be free, takes its serialisation time at `--mbit`, then `--delay-ms`, and is lost with
probability `--loss`; more than `--limit` packets in flight are dropped at the tail, as
netem's `limit`. TCP runs end to end between the two kernels, so loss costs real
retransmissions and congestion-window cuts, unlike a proxy that terminates TCP.

Needs root (namespaces, /dev/net/tun). Prints `ready` once both ends are up; stops on
SIGTERM or Ctrl-C and removes the namespaces.

    sudo python3 scripts/tun_link.py --mbit 20 --delay-ms 20 --loss 0.001 &
    sudo ip netns exec egolink-b egoactor serve --addr 10.77.0.2:18700 ... &
    sudo ip netns exec egolink-a curl http://10.77.0.2:18700/v1/models
"""
import argparse
import fcntl
import heapq
import os
import random
import select
import signal
import struct
import subprocess
import sys
import time

TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000


def sh(*args):
    subprocess.run(args, check=True)


def open_tun(name):
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    return fd


def end(ns, dev, addr):
    """Moves the TUN device `dev` (still open here) into namespace `ns` with `addr`/30."""
    subprocess.run(["ip", "netns", "del", ns], stderr=subprocess.DEVNULL)
    sh("ip", "netns", "add", ns)
    sh("ip", "link", "set", dev, "netns", ns)
    sh("ip", "-n", ns, "link", "set", "lo", "up")
    sh("ip", "-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
    sh("ip", "-n", ns, "link", "set", dev, "mtu", "1500", "up")


class Direction:
    """One way of the link: its queue state and counters."""

    def __init__(self, name):
        self.name, self.free_at, self.in_flight = name, 0.0, 0
        self.sent = self.lost = self.dropped = 0


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--mbit", type=float, default=20.0, help="rate each way (Mbit/s)")
    p.add_argument("--delay-ms", type=float, default=20.0, help="one-way delay")
    p.add_argument("--loss", type=float, default=0.001, help="loss probability per packet")
    p.add_argument("--limit", type=int, default=1000, help="packets in flight per direction")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ns-a", default="egolink-a")
    p.add_argument("--ns-b", default="egolink-b")
    a = p.parse_args()
    if os.geteuid() != 0:
        sys.exit("tun_link.py needs root (network namespaces and /dev/net/tun)")
    rng = random.Random(a.seed)
    fd_a, fd_b = open_tun("egotun-a"), open_tun("egotun-b")
    end(a.ns_a, "egotun-a", "10.77.0.1")
    end(a.ns_b, "egotun-b", "10.77.0.2")
    rate, delay = a.mbit * 1e6, a.delay_ms / 1e3
    ways = {fd_a: (Direction("a->b"), fd_b), fd_b: (Direction("b->a"), fd_a)}
    pending = []  # (deliver_at, seq, out_fd, packet, direction)
    seq = 0
    running = True

    def stop(*_):
        nonlocal running
        running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    print("ready", flush=True)
    while running:
        timeout = max(0.0, pending[0][0] - time.monotonic()) if pending else 0.5
        try:
            readable, _, _ = select.select([fd_a, fd_b], [], [], timeout)
        except InterruptedError:
            continue
        now = time.monotonic()
        for fd in readable:
            way, out = ways[fd]
            while True:
                try:
                    packet = os.read(fd, 65535)
                except BlockingIOError:
                    break
                if way.in_flight >= a.limit:
                    way.dropped += 1
                    continue
                if rng.random() < a.loss:
                    way.lost += 1
                    continue
                start = max(now, way.free_at)
                way.free_at = start + len(packet) * 8 / rate
                way.in_flight += 1
                seq += 1
                heapq.heappush(pending, (way.free_at + delay, seq, out, packet, way))
        now = time.monotonic()
        while pending and pending[0][0] <= now:
            _, _, out, packet, way = heapq.heappop(pending)
            way.in_flight -= 1
            way.sent += 1
            try:
                os.write(out, packet)
            except OSError:
                way.dropped += 1
    for way, _ in ways.values():
        print(f"{way.name}: {way.sent} delivered, {way.lost} lost, {way.dropped} dropped", flush=True)
    for ns in (a.ns_a, a.ns_b):
        subprocess.run(["ip", "netns", "del", ns], stderr=subprocess.DEVNULL)


if __name__ == "__main__":
    main()

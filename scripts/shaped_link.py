#!/usr/bin/env python3
"""A TCP proxy that shapes the link between a client and a server: each direction
gets a rate limit (serialisation delay) and a one-way propagation delay. It stands in for
`tc netem` where the kernel has no `sch_netem` (as on the development machine); it does
not drop packets.

    python3 scripts/shaped_link.py --listen 127.0.0.1:9000 --upstream 127.0.0.1:8000 \
        --mbit 20 --delay-ms 20
"""
import argparse
import asyncio
import time


async def pipe(reader, writer, rate_bps, delay_s):
    queue = asyncio.Queue()
    state = {"free_at": 0.0}

    async def read():
        while True:
            chunk = await reader.read(16384)
            now = time.monotonic()
            start = max(now, state["free_at"])
            done = start + len(chunk) * 8 / rate_bps
            state["free_at"] = done
            await queue.put((done + delay_s, chunk))
            if not chunk:
                return

    async def write():
        while True:
            at, chunk = await queue.get()
            wait = at - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            if not chunk:
                try:
                    writer.write_eof()
                except OSError:
                    pass
                return
            writer.write(chunk)
            await writer.drain()

    try:
        await asyncio.gather(read(), write())
    except (ConnectionError, OSError):
        pass
    finally:
        writer.close()


async def main():
    p = argparse.ArgumentParser()
    p.add_argument("--listen", default="127.0.0.1:9000")
    p.add_argument("--upstream", default="127.0.0.1:8000")
    p.add_argument("--mbit", type=float, default=20.0)
    p.add_argument("--delay-ms", type=float, default=20.0)
    a = p.parse_args()
    rate, delay = a.mbit * 1e6, a.delay_ms / 1e3
    up_host, up_port = a.upstream.rsplit(":", 1)

    async def handle(cr, cw):
        try:
            sr, sw = await asyncio.open_connection(up_host, int(up_port))
        except OSError:
            cw.close()
            return
        await asyncio.gather(pipe(cr, sw, rate, delay), pipe(sr, cw, rate, delay))

    host, port = a.listen.rsplit(":", 1)
    server = await asyncio.start_server(handle, host, int(port))
    print(f"shaping {a.listen} -> {a.upstream}: {a.mbit} Mbit/s, {a.delay_ms} ms each way", flush=True)
    async with server:
        await server.serve_forever()


asyncio.run(main())

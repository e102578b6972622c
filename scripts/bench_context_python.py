#!/usr/bin/env python3
"""Python reference for one EgoActing decision step's agent-side work.

Does in Python (PIL resize, PIL JPEG, base64, json) what the criterion bench
`crates/ego-context/benches/step.rs` does in Rust, on the same frames, so the
two can be compared side by side:

  select frames -> resize (bicubic, height 480 recent / 240 history, even width)
  -> JPEG (quality 90, 4:2:0) -> base64 data: URLs -> OpenAI chat body -> json.dumps

Two measurements, like the Rust bench:
  cold  every selected frame is resized and encoded (13 frames at step 100)
  warm  a per-episode cache keyed by (frame, height), filled by steps 1..99;
        step 100 encodes only what is new

Run by hand (not in CI):
  pip install pillow numpy
  python3 scripts/bench_context_python.py --write /tmp/ego-frames   # also writes the PNGs
  EGO_BENCH_FRAMES=/tmp/ego-frames cargo bench -p ego-context --bench step -- \
      --warm-up-time 1 --measurement-time 5
"""

import argparse
import base64
import io
import json
import os
import statistics
import time

import numpy as np
from PIL import Image

N_FRAMES = 100
INSTRUCTION = "Approach the person with a grey sweater and ask him the location of the kitchen"
ACTIONS = "Turn left 12.5 degrees; Move forward 0.30 meters"
QUALITY = 90

HEAD = (
    "You are a Vision Language Model specialized in processing the first person view images of embodied robots.\n"
    "Your task is to analyze the provided image and respond to queries with answers. Focus on the spatial relations"
    " in the image and make the right decisions.\n\n"
    "Given the following instruction, a series of sampled historical observation and recent observation image frames,"
    " predict a usable action sequence that you should perform next. Output format: 'Turn [direction] [degrees] degrees;"
    " Look [direction] [degrees] degrees; Move [direction] [distance] meters; [direction] sidewalk [distance] meters;"
    " [manipulation action text]; [interaction action text]; Stop and no action'.\n\n"
    "Your task is:\n"
)


def synthetic(i):
    """The same formula as the Rust bench's `synthetic`."""
    x = np.arange(640, dtype=np.uint32)[None, :]
    y = np.arange(480, dtype=np.uint32)[:, None]
    r = (x + 3 * i) % 256 + 0 * y
    g = (2 * y + i) % 256 + 0 * x
    b = ((x // 16 + y // 16 + i) % 2) * 128 + 64
    return Image.fromarray(np.stack([r, g, b], axis=-1).astype(np.uint8), "RGB")


def select(n):
    recent_len = min(3, n)
    m = n - recent_len
    history = list(range(m)) if m <= 10 else [(2 * k * (m - 1) + 9) // 18 for k in range(10)]
    return history, list(range(m, n))


def target_size(w, h, th):
    return max(2, 2 * ((w * th + h) // (2 * h))), th


def encode(img, height):
    size = target_size(img.width, img.height, height)
    if size != img.size:
        img = img.resize(size, Image.Resampling.BICUBIC)
    buf = io.BytesIO()
    img.save(buf, "JPEG", quality=QUALITY, subsampling=2)
    return "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def step(frames, n, cache):
    """Builds and serializes the OpenAI body for the newest of n frames."""
    history, recent = select(n)

    def url(i, height):
        key = (i, height)
        if cache is None:
            return encode(frames[i], height)
        if key not in cache:
            cache[key] = encode(frames[i], height)
        return cache[key]

    parts = []
    text = HEAD + INSTRUCTION + "\n\nSampled Historical Observations:\n"
    for i in history:
        parts.append({"type": "text", "text": text})
        parts.append({"type": "image_url", "image_url": {"url": url(i, 240)}})
        text = "\n"
    text += "\nRecent Observations:\n"
    for k, i in enumerate(recent):
        parts.append({"type": "text", "text": text})
        parts.append({"type": "image_url", "image_url": {"url": url(i, 480)}})
        text = "\nNext action:" + ("" if k == len(recent) - 1 else "\n" + ACTIONS + "\n\n")
    parts.append({"type": "text", "text": text})
    body = {"model": "egoactor-8b", "messages": [{"role": "user", "content": parts}], "temperature": 0.2, "max_tokens": 128}
    return json.dumps(body).encode()


def timed(fn, iters):
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), statistics.mean(times), min(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", help="folder of 000000.png… to read instead of synthesizing")
    ap.add_argument("--write", help="write the synthetic frames as PNGs into this folder (for EGO_BENCH_FRAMES)")
    ap.add_argument("--iters", type=int, default=30)
    ap.add_argument("--dump-body", help="write the step-100 body here (to diff against `egoactor prompt --format openai`)")
    a = ap.parse_args()

    if a.frames:
        frames = [Image.open(os.path.join(a.frames, f"{i:06}.png")).convert("RGB") for i in range(N_FRAMES)]
    else:
        frames = [synthetic(i) for i in range(N_FRAMES)]
    if a.write:
        os.makedirs(a.write, exist_ok=True)
        for i, f in enumerate(frames):
            f.save(os.path.join(a.write, f"{i:06}.png"))
    for f in frames:
        f.load()

    base_cache = {}
    for n in range(1, N_FRAMES):
        step(frames, n, base_cache)

    body_len = len(step(frames, N_FRAMES, None))
    cold = timed(lambda: step(frames, N_FRAMES, None), a.iters)
    warm = timed(lambda: step(frames, N_FRAMES, dict(base_cache)), a.iters * 3)
    if a.dump_body:
        with open(a.dump_body, "wb") as f:
            f.write(step(frames, N_FRAMES, None))
    import PIL

    print(f"python {'.'.join(map(str, os.sys.version_info[:3]))}, Pillow {PIL.__version__}; 100 frames 640x480; body {body_len} bytes")
    for name, (med, mean, best) in (("step_cold", cold), ("step_warm", warm)):
        print(f"{name}: median {med:.3f} ms  mean {mean:.3f} ms  min {best:.3f} ms")


if __name__ == "__main__":
    main()

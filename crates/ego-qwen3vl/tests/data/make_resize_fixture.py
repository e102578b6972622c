#!/usr/bin/env python3
"""Pillow's own bicubic resize of one image to sizes that take each pass order: Pillow
(13.0) runs the vertical pass first when the height shrinks by more than twice what the
width shrinks (`h_in - h_out > 0 and h_in - h_out > 2 * (w_in - w_out)`), the horizontal
pass first otherwise, and the two orders round differently. Writes `resize/input.png`
and `resize/WxH.png` for each size.

    pip install pillow==13.0.0 && python3 make_resize_fixture.py
"""
import random

from PIL import Image

# (width, height) outputs from a 101x72 input: width grows / height shrinks, a shrink
# mostly in height, both orders' edge cases, the ordinary horizontal-first ones.
SIZES = [(103, 70), (104, 64), (96, 40), (99, 69), (91, 67), (50, 36), (120, 90), (101, 48)]

rng = random.Random(7)
w, h = 101, 72
pixels = bytes(
    min(255, max(0, (x * 5 + y * 3) % 256 + rng.randint(-40, 40)))
    for y in range(h)
    for x in range(w)
    for _ in range(3)
)
src = Image.frombytes("RGB", (w, h), pixels)
src.save("resize/input.png")
for W, H in SIZES:
    src.resize((W, H), Image.BICUBIC).save(f"resize/{W}x{H}.png")
print("Pillow", Image.__version__ if hasattr(Image, "__version__") else "", "wrote", len(SIZES), "sizes")

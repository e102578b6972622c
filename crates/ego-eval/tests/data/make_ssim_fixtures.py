#!/usr/bin/env python3
"""Make the SSIM fixtures and their reference values with scikit-image.

Rerun (by hand, not in CI) from the repository root:
    pip install scikit-image numpy pillow
    python3 crates/ego-eval/tests/data/make_ssim_fixtures.py

Writes ssim_*.png pairs and ssim_reference.json beside this script. The gray
image is Rec. 601 luma in float64, computed here exactly as ego-eval does, so
the comparison checks the SSIM itself: Gaussian window sigma 1.5 (11x11),
population covariance, data range 255.
"""
import json
import pathlib

import numpy as np
from PIL import Image
from skimage.metrics import structural_similarity

HERE = pathlib.Path(__file__).parent


def luma(rgb):
    rgb = rgb.astype(np.float64)
    return 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]


def main():
    rng = np.random.default_rng(20261212)
    h, w = 48, 64
    yy, xx = np.mgrid[0:h, 0:w]
    base = np.stack([(xx * 4) % 256, (yy * 5) % 256, ((xx + yy) * 3) % 256], axis=-1).astype(np.uint8)
    pairs = {
        "noise": (base, np.clip(base.astype(int) + rng.integers(-30, 31, base.shape), 0, 255).astype(np.uint8)),
        "shift": (base, np.roll(base, 3, axis=1)),
        "random": (rng.integers(0, 256, base.shape).astype(np.uint8), rng.integers(0, 256, base.shape).astype(np.uint8)),
        "dark": (base, (base // 3).astype(np.uint8)),
    }
    ref = {}
    for name, (a, b) in pairs.items():
        Image.fromarray(a).save(HERE / f"ssim_{name}_a.png")
        Image.fromarray(b).save(HERE / f"ssim_{name}_b.png")
        ref[name] = structural_similarity(
            luma(a), luma(b), gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=255.0
        )
    (HERE / "ssim_reference.json").write_text(json.dumps(ref, indent=2, sort_keys=True) + "\n")
    print(json.dumps(ref, indent=2))


if __name__ == "__main__":
    main()

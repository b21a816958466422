"""Benchmark of bilinear enlarging in relief.core.resample.resize_image: OpenCV against Pillow.

``resize_image(..., method="bilinear")`` now enlarges through OpenCV (on its threads), and
shrinks through Pillow's float mode as before (Pillow smooths when shrinking, OpenCV does
not). The reference is Pillow's float mode, per channel, in the same process: a refined
person mask from 1024 px to 12 MP (the outline refinement's last step on a 12 MP photo), a
structure-size height to 1024 px and a 3-channel image from 384 px to 1024 px; random
values; median of 7 alternating runs after a warm-up, the ratio and the largest difference.

    python benchmarks/resample.py
"""

from __future__ import annotations

import numpy as np
from alternating import alternating
from PIL import Image

from relief.core.resample import resize_image


def pillow(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Pillow's float-mode bilinear, per channel: ``resize_image`` as it was."""
    if image.ndim == 3:
        return np.stack([pillow(image[..., c], size) for c in range(image.shape[2])], axis=-1)
    return np.asarray(Image.fromarray(image.astype(np.float32), mode="F").resize(size, Image.Resampling.BILINEAR),
                      dtype=np.float32)


def main() -> None:
    rng = np.random.default_rng(0)
    cases = (("mask 768x1024 to 3000x4000", (1024, 768), (3000, 4000)),
             ("height 327x384 to 873x1024", (384, 327), (873, 1024)),
             ("RGB 327x384 to 873x1024", (384, 327, 3), (873, 1024)))
    for name, shape, size in cases:
        image = rng.random(shape).astype(np.float32)
        medians, results = alternating({"Pillow": lambda: pillow(image, size),
                                        "OpenCV": lambda: resize_image(image, size, method="bilinear")}, repeats=7)
        a, b = medians["Pillow"], medians["OpenCV"]
        difference = float(np.abs(results["Pillow"] - results["OpenCV"]).max())
        print(f"{name}: Pillow {a:.4f} s, OpenCV {b:.4f} s, ratio {b / a:.2f}; largest difference {difference:.1e}",
              flush=True)


if __name__ == "__main__":
    main()

"""Benchmark of relief.core.resample.shrink_area: OpenCV's area average against Pillow's box.

``shrink_area`` (a very large photo's working copy, the canvases at SNet's size, a height
map coarsened for a mesh) shrank through Pillow's box filter, per channel, which takes
whole input pixels by their centres (ten pixels to four: three, two, three, two); it now
shrinks through OpenCV's ``INTER_AREA``, which weighs each input pixel by the share of it an
output pixel covers (2.5 each), so that every input pixel counts equally. The reference is
Pillow's box, per channel, in the same process: a 12 MP photo (3000x4000, RGB) to the
detail work size (relief.predict.MAX_DETAIL_PIXELS) and its mask, the same photo to half
its size (an integer factor, where both agree), a 400x300 body canvas's four channels to
384x288 (SNet's size for the test photo); random values; median of 7 alternating runs after
a warm-up, the ratio, the largest difference, and how far each keeps the mean.

    python benchmarks/shrink_area.py
"""

from __future__ import annotations

import numpy as np
from alternating import alternating
from PIL import Image

from relief.core.resample import shrink_area
from relief.predict import MAX_DETAIL_PIXELS


def pillow_box(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Pillow's float-mode box filter, per channel: ``shrink_area`` as it was."""
    if image.ndim == 3:
        return np.stack([pillow_box(image[..., c], size) for c in range(image.shape[2])], axis=-1)
    return np.asarray(Image.fromarray(image.astype(np.float32), mode="F").resize(size, Image.Resampling.BOX),
                      dtype=np.float32)


def main() -> None:
    rng = np.random.default_rng(0)
    shrink = np.sqrt(MAX_DETAIL_PIXELS / (3000 * 4000))
    work = (int(3000 * shrink), int(4000 * shrink))
    cases = ((f"12 MP RGB to {work[0]}x{work[1]}", (4000, 3000, 3), work),
             (f"12 MP mask to {work[0]}x{work[1]}", (4000, 3000), work),
             ("12 MP RGB to 1500x2000 (half)", (4000, 3000, 3), (1500, 2000)),
             ("canvas 4x300x400 to 384x288", (300, 400, 4), (384, 288)))
    for name, shape, size in cases:
        image = rng.random(shape).astype(np.float32)
        medians, results = alternating({"Pillow box": lambda: pillow_box(image, size),
                                        "OpenCV area": lambda: shrink_area(image, size)}, repeats=7)
        a, b = medians["Pillow box"], medians["OpenCV area"]
        difference = float(np.abs(results["Pillow box"] - results["OpenCV area"]).max())
        means = {key: abs(float(value.mean()) - float(image.mean())) for key, value in results.items()}
        print(f"{name}: Pillow box {a:.4f} s, OpenCV area {b:.4f} s, ratio {b / a:.2f}; largest difference "
              f"{difference:.2e}; mean kept to {means['Pillow box']:.1e} (Pillow) and {means['OpenCV area']:.1e} "
              "(OpenCV)", flush=True)


if __name__ == "__main__":
    main()

"""Benchmark of the canvases' square crops (relief.canvas._crop) where they leave the photo.

The body canvas crops each person's box grown by a margin (``BODY_MARGINS``) and the face
canvas each face's box grown by ``CROP_SCALE``, squares that leave the photo for a bust or a
face at the edge; the edge pixels are repeated there. That was numpy indexing with clipped
row and column indices; a square that overlaps the photo is now its part padded by OpenCV
(``BORDER_REPLICATE``). The reference is the indexing, in the same process: the example
portrait resized to 873x1024, its body crop at the first margin (the mask's box grown by 15%
on each side: past the photo's left, right and bottom edges) on the photo (8-bit RGB) and on
the person's mask, and a face-sized crop over a corner; median of 7 alternating runs after a
warm-up, the ratio, and whether the crops are identical.

    python benchmarks/canvas_crop.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from alternating import alternating
from PIL import Image

from relief.canvas import _crop

ROOT = Path(__file__).resolve().parents[1]


def indexed(rgb: np.ndarray, left: int, top: int, size: int) -> np.ndarray:
    """``_crop`` as it was off the photo: clipped indices."""
    rows, cols = rgb.shape[:2]
    r = np.clip(np.arange(top, top + size), 0, rows - 1)
    c = np.clip(np.arange(left, left + size), 0, cols - 1)
    return np.ascontiguousarray(rgb[r[:, None], c[None, :]])


def main() -> None:
    photo = np.asarray(Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
                       .resize((873, 1024), Image.Resampling.LANCZOS))
    mask = np.zeros((1024, 873, 1), np.uint8)
    mask[80:, 40:840] = 1  # a bust: the frame cuts it at the bottom
    side = 1024 - 80
    half = side / 2 + int(0.15 * side)
    top, left, size = int(round((80 + 1024) / 2 - half)), int(round((40 + 840) / 2 - half)), int(round(2 * half))
    cases = (("body crop of the photo", photo, left, top, size), ("body crop of the mask", mask, left, top, size),
             ("face crop over the corner", photo, -60, -40, 300))
    for name, image, x, y, s in cases:
        medians, results = alternating({"indexing": lambda: indexed(image, x, y, s),
                                        "padding": lambda: _crop(image, x, y, s)}, repeats=7)
        same = np.array_equal(results["indexing"], results["padding"])
        print(f"{name} ({s}x{s} from {image.shape[1]}x{image.shape[0]}): indexing {1000 * medians['indexing']:.2f} ms, "
              f"padding {1000 * medians['padding']:.2f} ms, ratio {medians['padding'] / medians['indexing']:.3f}; "
              f"identical: {same}")


if __name__ == "__main__":
    main()

"""Benchmark of the face depth (``relief.core.compose.add_face_depth``) against its work grid.

The example portrait's face canvas (mediapipe's face mesh on the face detector's box), added
to a flat relief on grids of at most 256, 128 and 96 pixels across
(``relief.core.compose.FACE_WORK_SIDE``; 128 is the default): seconds per call (median of 5
after a warm-up) and the result's difference from the 256 px one (rms over the face, as a
share of the features' height, and the largest).

    python benchmarks/face_depth.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import relief.core.compose as compose
from relief.canvas import FaceMesher
from relief.persons import PersonSegmenter
from relief.photos import read_photo

ROOT = Path(__file__).resolve().parents[1]
SIDES = (256, 128, 96)


def main() -> None:
    rgb = read_photo(ROOT / "examples" / "photos" / "grace_hopper.jpg").rgb
    boxes = PersonSegmenter().faces(rgb)
    canvas = FaceMesher().canvas(rgb, boxes)
    height = np.ones(canvas.depth.shape)
    mask = height > 0
    side = float(max(boxes[0][2] - boxes[0][0], boxes[0][3] - boxes[0][1]))
    default, results, seconds = compose.FACE_WORK_SIDE, {}, {}
    try:
        for work in SIDES:
            compose.FACE_WORK_SIDE = work
            compose.add_face_depth(height, mask, canvas.depth, canvas.covered, amount=1.0, face_px=side)
            times = []
            for _ in range(5):
                started = time.perf_counter()
                results[work] = compose.add_face_depth(height, mask, canvas.depth, canvas.covered,
                                                       amount=1.0, face_px=side) - height
                times.append(time.perf_counter() - started)
            seconds[work] = float(np.median(times))
    finally:
        compose.FACE_WORK_SIDE = default
    reference = results[SIDES[0]]
    top = float(reference.max())
    for work in SIDES:
        difference = (results[work] - reference)[canvas.covered]
        print(f"face depth on a grid of at most {work} px (default {default}): {seconds[work]:.3f} s "
              f"(ratio to {SIDES[0]} px {seconds[work] / seconds[SIDES[0]]:.2f}); against {SIDES[0]} px: "
              f"rms {np.sqrt((difference ** 2).mean()) / top:.4f}, largest {np.abs(difference).max() / top:.4f} "
              f"of the features' height")


if __name__ == "__main__":
    main()

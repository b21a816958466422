"""Benchmark of the detectors' 8-bit working copy (relief.core.resample.detector_copy).

Each detector call on a photo (the person masks, the faces, the body and face canvases)
starts from an 8-bit copy of the float photo; at 12 MP the conversion alone cost more than
the resize. ``to_8bit`` now converts float32 with OpenCV (negatives to zero, then scale,
round and saturate); the reference is numpy's multiply, rint, clip and cast, as before, in
the same process. The example portrait resized to 3000x4000 and to 873x1024, copied to the
768 px long side the person masks use; median of 7 alternating runs after a warm-up, the
ratio and the number of differing bytes.

    python benchmarks/detector_copy.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from alternating import alternating
from PIL import Image

import relief.core.resample as resample

ROOT = Path(__file__).resolve().parents[1]


def numpy_8bit(rgb: np.ndarray) -> np.ndarray:
    """``to_8bit`` as it was: numpy's four passes."""
    scaled = np.multiply(rgb, 255, dtype=np.result_type(rgb.dtype, np.float32))
    np.rint(scaled, out=scaled)
    np.clip(scaled, 0, 255, out=scaled)
    return scaled.astype(np.uint8)


def main() -> None:
    photo = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    for size in ((3000, 4000), (873, 1024)):
        rgb = np.asarray(photo.resize(size, Image.Resampling.LANCZOS), np.float32) / 255
        opencv = resample.to_8bit

        def earlier():
            resample.to_8bit = numpy_8bit
            try:
                return resample.detector_copy(rgb, 768)[0]
            finally:
                resample.to_8bit = opencv

        def new():
            return resample.detector_copy(rgb, 768)[0]

        medians, results = alternating({"numpy": earlier, "OpenCV": new}, repeats=7)
        a, b = medians["numpy"], medians["OpenCV"]
        reference, result = results["numpy"], results["OpenCV"]
        print(f"{size[0]}x{size[1]} to 768 px: numpy {a:.4f} s, OpenCV {b:.4f} s, ratio {b / a:.2f}; "
              f"{int((result != reference).sum())} bytes differ", flush=True)


if __name__ == "__main__":
    main()

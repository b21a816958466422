"""Benchmark of ``relief.core.enlarge_relief``: a relief composed at DNet's 4 MP working size
enlarged to the photo's 12 MP, against the way before stop 44 (float64 copies of the
enlarged relief for the clip and the cut), in the same process.

The relief is the example portrait's at 3000x4000 (``relief-predict``'s defaults, composed
at its working size, ``PhotoRunner.relief``); median of 7 alternating
(``benchmarks/alternating.py``); whether the two are identical.

    python benchmarks/enlarge_relief.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
from alternating import alternating
from PIL import Image

import relief.pipeline as pipeline
from relief.core import enlarge_relief
from relief.core.resample import resize_image
from relief.export import ExportOptions
from relief.predict import PredictConfig

ROOT = Path(__file__).resolve().parents[1]


def enlarge_before(relief: np.ndarray, mask: np.ndarray, full_mask: np.ndarray) -> np.ndarray:
    """``enlarge_relief`` before stop 44."""
    rows, cols = full_mask.shape
    grown = cv2.dilate(np.asarray(relief, np.float32), np.ones((3, 3), np.uint8), iterations=2)
    spread = np.where(mask, relief, grown)
    enlarged = resize_image(spread, (cols, rows), method="bicubic").astype(np.float64)
    return np.where(full_mask, np.maximum(enlarged, 0.0), 0.0)


def main() -> None:
    kept = {}
    real = pipeline.enlarge_relief

    def keeping(relief, small, mask):
        kept.update(relief=relief, small=small, mask=mask)
        return real(relief, small, mask)

    pipeline.enlarge_relief = keeping
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "photo.png"
        Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB").resize(
            (3000, 4000), Image.Resampling.LANCZOS).save(path)
        pipeline.PhotoRunner(PredictConfig(export=ExportOptions(formats=("png",)))).relief(path, Path(tmp))
    pipeline.enlarge_relief = real
    args = (kept["relief"], kept["small"], kept["mask"])
    medians, results = alternating({"before": lambda: enlarge_before(*args), "now": lambda: enlarge_relief(*args)},
                                   repeats=7)
    same = np.array_equal(results["before"], results["now"]) and results["now"].dtype == np.float64
    print(f"{args[0].shape[1]}x{args[0].shape[0]} -> {args[2].shape[1]}x{args[2].shape[0]}: before "
          f"{medians['before']:.3f} s, now {medians['now']:.3f} s, ratio {medians['now'] / medians['before']:.2f}; "
          f"identical: {same}")


if __name__ == "__main__":
    main()

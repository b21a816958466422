"""Benchmark of DNet on a thread beside the canvases (``relief.pipeline.PhotoRunner.relief``).

DNet reads neither canvas, so it now runs while the canvases' pose and face models (mostly
on one core) work; before, it ran after them, inside ``predict_relief``. The reference is
the same runner with DNet run in line (its thread pool replaced by one that runs each task
at once), in the same process. Photos: the example portrait at 1024 px, 2048 px and 12 MP
(3000x4000), ``relief-predict``'s defaults. Per size: the seconds from the canvases to the
end of the composition (``PhotoRunner.relief``'s wall time less its reading and mask steps;
median of 5 alternating runs after a warm-up, 3 at 12 MP), the ratio, and whether the two
reliefs are identical.

    python benchmarks/detail_thread.py
"""

from __future__ import annotations

import tempfile
import time
from concurrent.futures import Future
from pathlib import Path

import numpy as np
from PIL import Image

from relief.export import ExportOptions
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig

ROOT = Path(__file__).resolve().parents[1]


class InLine:
    """A thread pool that runs each task at once, in the caller's thread."""

    def submit(self, function, *args, **kwargs) -> Future:
        future = Future()
        future.set_result(function(*args, **kwargs))
        return future


def main() -> None:
    beside = PhotoRunner(PredictConfig(export=ExportOptions(formats=("png",))))
    in_line = PhotoRunner(PredictConfig(export=ExportOptions(formats=("png",))))
    in_line._threads = InLine()
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, size, repeats in (("1024 px", (873, 1024), 5), ("2048 px", (1747, 2048), 5),
                                     ("12 MP", (3000, 4000), 3)):
            path = tmp / f"photo-{size[0]}x{size[1]}.png"
            image.resize(size, Image.Resampling.LANCZOS).save(path)
            times, reliefs = {"in line": [], "beside": []}, {}
            for run in range(repeats + 1):
                for key, runner in (("in line", in_line), ("beside", beside)):
                    started = time.perf_counter()
                    result, reliefs[key] = runner.relief(path, tmp)
                    if run:
                        elapsed = time.perf_counter() - started
                        times[key].append(elapsed - result.seconds["read"] - result.seconds["mask"])
            a, b = (float(np.median(times[key])) for key in times)
            same = np.array_equal(reliefs["in line"], reliefs["beside"])
            print(f"{label}: canvases to composition, DNet in line {a:.3f} s, beside the canvases {b:.3f} s, "
                  f"ratio {b / a:.2f}; reliefs identical: {same}", flush=True)


if __name__ == "__main__":
    main()

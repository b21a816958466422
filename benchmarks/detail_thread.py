"""Benchmark of DNet on a thread beside the canvases and SNet (``relief.pipeline.PhotoRunner.relief``).

DNet reads neither canvas, so it runs while the canvases' pose and face models (mostly on
one core) work, and then beside SNet and the structure's stand on the background, which do
not read it either (``predict_relief`` waits for it after them). Three ways, in the same
process, alternating:

- in line: DNet after the canvases, inside ``predict_relief`` (the runner's thread pool
  replaced by one that runs each task at once; before stop 43);
- waited for: DNet beside the canvases, waited for before SNet (stop 43);
- beside SNet: as ``relief-predict`` runs it now.

Photos: the example portrait at 1024 px, 2048 px and 12 MP (3000x4000), ``relief-predict``'s
defaults. Per size: the seconds from the canvases to the end of the composition
(``PhotoRunner.relief``'s wall time less its reading and mask steps; median of 5
alternating runs after a warm-up, 3 at 12 MP), the ratios against in line and against
waited for, and whether the reliefs are identical.

    python benchmarks/detail_thread.py
"""

from __future__ import annotations

import tempfile
import time
from concurrent.futures import Future
from pathlib import Path

import numpy as np
from PIL import Image

import relief.pipeline as pipeline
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


class WaitedFor(PhotoRunner):
    """The runner of stop 43: DNet's thread waited for before ``predict_relief`` (SNet)."""

    def relief(self, *args, **kwargs):
        real = pipeline.predict_relief

        def waiting_first(*inner, detail=..., **named):
            return real(*inner, detail=detail.result() if isinstance(detail, Future) else detail, **named)

        pipeline.predict_relief = waiting_first
        try:
            return super().relief(*args, **kwargs)
        finally:
            pipeline.predict_relief = real


def main() -> None:
    config = PredictConfig(export=ExportOptions(formats=("png",)))
    in_line, waited, beside = PhotoRunner(config), WaitedFor(config), PhotoRunner(config)
    in_line._threads = InLine()
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, size, repeats in (("1024 px", (873, 1024), 5), ("2048 px", (1747, 2048), 5),
                                     ("12 MP", (3000, 4000), 3)):
            path = tmp / f"photo-{size[0]}x{size[1]}.png"
            image.resize(size, Image.Resampling.LANCZOS).save(path)
            times, reliefs = {"in line": [], "waited for": [], "beside SNet": []}, {}
            for run in range(repeats + 1):
                for key, runner in (("in line", in_line), ("waited for", waited), ("beside SNet", beside)):
                    started = time.perf_counter()
                    result, reliefs[key] = runner.relief(path, tmp)
                    if run:
                        elapsed = time.perf_counter() - started
                        times[key].append(elapsed - result.seconds["read"] - result.seconds["mask"])
            a, b, c = (float(np.median(times[key])) for key in times)
            same = all(np.array_equal(reliefs["in line"], reliefs[key]) for key in ("waited for", "beside SNet"))
            print(f"{label}: canvases to composition, DNet in line {a:.3f} s, waited for before SNet {b:.3f} s, "
                  f"beside SNet {c:.3f} s; ratio {c / a:.2f} against in line, {c / b:.2f} against waited for; "
                  f"reliefs identical: {same}", flush=True)


if __name__ == "__main__":
    main()

"""Timing ways of running the photo job against each other, alternating in one process.

    for label, medians, same in runner_ways({"before": old, "now": new}):
        ...

Each way is a ``relief.pipeline.PhotoRunner``. Per size of the example portrait (1024 px,
2048 px and 12 MP, 3000x4000), every way runs ``relief`` once to warm up, then ``repeats``
rounds run each way once in the order given. The seconds counted are those from the
canvases to the end of the composition: ``relief``'s wall time less its reading and mask
steps. Yields the size's label, each way's median seconds and whether all the reliefs are
identical.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
SIZES = (("1024 px", (873, 1024), 5), ("2048 px", (1747, 2048), 5), ("12 MP", (3000, 4000), 3))


def runner_ways(ways: dict, sizes=SIZES):
    """``{name: PhotoRunner}`` -> per size ``(label, {name: median seconds}, reliefs identical)``."""
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, size, repeats in sizes:
            path = tmp / f"photo-{size[0]}x{size[1]}.png"
            image.resize(size, Image.Resampling.LANCZOS).save(path)
            times, reliefs = {name: [] for name in ways}, {}
            for run in range(repeats + 1):
                for name, runner in ways.items():
                    started = time.perf_counter()
                    result, reliefs[name] = runner.relief(path, tmp)
                    if run:
                        elapsed = time.perf_counter() - started
                        times[name].append(elapsed - result.seconds["read"] - result.seconds["mask"])
            first = next(iter(reliefs.values()))
            yield (label, {name: float(np.median(values)) for name, values in times.items()},
                   all(np.array_equal(first, relief) for relief in reliefs.values()))

"""Benchmark of SNet's mirrored pass (``relief-predict --mirror``, the default) against one pass.

``--mirror`` runs SNet on the photo and on its mirror image in one batch of two and averages
the two structures (``relief.predict.run_network``); ``--no-mirror`` runs it once. Both ways
in the same process, alternating (``photo_ways.runner_ways``: the example portrait at 1024
px, 2048 px and 12 MP, ``relief-predict``'s defaults otherwise, the seconds from the
canvases to the end of the composition, median of 5 runs after a warm-up, 3 at 12 MP).
Printed: each way's seconds and the ratio mirror / once. What it buys is in
docs/predict.md (the held-out scenes' angular error, 13.11 -> 12.93 degrees).

    python benchmarks/mirror.py
"""

from __future__ import annotations

from dataclasses import replace

from photo_ways import runner_ways

from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig


def main() -> None:
    mirrored = PhotoRunner(PredictConfig())
    once = PhotoRunner(replace(PredictConfig(), mirror=False))
    once.networks = mirrored.networks  # the same networks, loaded once
    for label, medians, _ in runner_ways({"once": once, "mirror": mirrored}):
        print(f"{label}: once {medians['once']:.3f} s, mirror {medians['mirror']:.3f} s, "
              f"ratio {medians['mirror'] / medians['once']:.2f}", flush=True)


if __name__ == "__main__":
    main()

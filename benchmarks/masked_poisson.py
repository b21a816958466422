"""Benchmark: the masked Poisson solve (relief.core.integrate_poisson_masked) part by part
against the same CG on the whole grid, on the masks the photo job integrates.

The relief's structure stands on the background (``stand_on_background``) and every
person's own structure pass is pasted back (``paste_person``) by this solve. It used to run
its preconditioner (a DCT solve) over the whole grid at every iteration however small the
persons; now each 4-connected part of the mask is solved on its own box, its preconditioner
on that box widened where it lies inside the photo, to sizes the FFT is fast at. The
reference, measured in the same run, is the whole-grid CG (the previous method). Masks:

1. a bust: an ellipse over 45% of a 1024x873 frame, cut by its bottom edge (the example
   portrait's framing);
2. a street: three pedestrians, each a tenth of a 768x576 frame tall (OpenCV's video);
3. one small person: a 200x70 px figure in a 1024x1024 frame (a person's own pass pasted
   back into a large photo).

Gradients: a random smooth-plus-noise height's. Prints the median seconds of each method,
their ratio and the largest difference between the two solutions relative to the height
range (both at rtol 1e-4, the photo job's); then the parts solved in float32 (the structure's
stand on the background since stop 45) against float64.

    python benchmarks/masked_poisson.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from poisson import best_of
from scipy.ndimage import gaussian_filter

from relief.core.gradients import gradient
from relief.core.poisson import _integrate_part, integrate_poisson_masked


def figure(mask: np.ndarray, top: int, left: int, height: int) -> None:
    """A standing person's silhouette (head, torso, two legs) drawn into ``mask``."""
    yy, xx = np.mgrid[0:mask.shape[0], 0:mask.shape[1]]
    width = height // 3
    cx = left + width // 2
    head = ((yy - (top + height * 0.07)) / (height * 0.07)) ** 2 + ((xx - cx) / (height * 0.05)) ** 2 < 1
    torso = (yy > top + height * 0.13) & (yy < top + height * 0.55) & (np.abs(xx - cx) < width * 0.45)
    legs = (yy >= top + height * 0.55) & (yy < top + height) & (np.abs(np.abs(xx - cx) - width * 0.2) < width * 0.14)
    mask |= head | torso | legs


def masks() -> dict[str, np.ndarray]:
    bust = np.zeros((1024, 873), bool)
    yy, xx = np.mgrid[0:1024, 0:873]
    bust |= ((yy - 760) / 560) ** 2 + ((xx - 436) / 380) ** 2 < 1
    street = np.zeros((576, 768), bool)
    for top, left in ((200, 120), (260, 400), (300, 650)):
        figure(street, top, left, 58)
    small = np.zeros((1024, 1024), bool)
    figure(small, 600, 100, 200)
    return {"bust 1024x873": bust, "street 768x576, 3 persons": street, "one small person in 1024x1024": small}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; median of {args.repeats}")
    rng = np.random.default_rng(0)
    for name, mask in masks().items():
        height = gaussian_filter(rng.normal(size=mask.shape), 3) * 40 + np.linspace(0, 5, mask.shape[1])[None]
        gx, gy = gradient(height)
        integrate_poisson_masked(gx, gy, mask, rtol=1e-4)  # warm the FFT plans
        whole, reference = best_of(lambda: _integrate_part(gx, gy, mask, rtol=1e-4, max_iter=500),
                                          args.repeats)
        parts, result = best_of(lambda: integrate_poisson_masked(gx, gy, mask, rtol=1e-4), args.repeats)
        single, result32 = best_of(lambda: integrate_poisson_masked(gx, gy, mask, rtol=1e-4, dtype=np.float32),
                                   args.repeats)
        span = float(np.ptp(reference[mask]))
        difference = float(np.abs(result - reference).max()) / span
        difference32 = float(np.abs(result32 - reference).max()) / span
        print(f"{name:32s} whole grid {whole * 1e3:7.1f} ms   by parts {parts * 1e3:7.1f} ms   "
              f"ratio {parts / whole:.2f}   largest difference {difference:.1e} of the range")
        print(f"{'':32s} by parts in float32 {single * 1e3:7.1f} ms   ratio {single / parts:.2f} against float64 "
              f"by parts   largest difference {difference32:.1e} of the range")


if __name__ == "__main__":
    main()

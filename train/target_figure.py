"""Reconstructions from modified gradients (the paper's figure), to choose alpha, alpha1, alpha2.

    python -m train.target_figure DATA OUT.png [--samples 3]

For a few samples of a shard folder, shows the photo, the raw height target, and reliefs
integrated from Phi1(grad h, alpha) for several alpha, plus the detail layer integrated from
Phi2(grad h, alpha1, alpha2) for several bands; everything shaded with the same light.
"""

from __future__ import annotations

import argparse

import numpy as np
from PIL import Image

from relief.core import divergence, gradient, integrate_poisson_masked, phi1, phi2, shade, solve_neumann_poisson
from relief.shards import iter_dataset
from relief.sheets import contact_sheet

ALPHAS = (1.0, 2.0, 4.0, 8.0)
BANDS = ((1.0, 4.0), (2.0, 12.0), (4.0, 24.0))


def panels(sample) -> tuple[list[np.ndarray], list[str]]:
    mask = sample.mask > 0
    height = sample.height_target().astype(np.float64)
    images = [sample.photos[0].astype(np.float32) / 255, _shaded(height, mask)]
    labels = ["photo", "height target"]
    for alpha in ALPHAS:
        relief = integrate_poisson_masked(*phi1(*gradient(height), alpha), mask)
        images.append(_shaded(relief, mask))
        labels.append(f"Phi1 a={alpha:g}")
    for a1, a2 in BANDS:
        detail = solve_neumann_poisson(divergence(*phi2(*gradient(height), a1, a2)))
        images.append(_shaded(np.where(mask, detail, 0), mask))
        labels.append(f"Phi2 {a1:g}-{a2:g}")
    return images, labels


def _shaded(height: np.ndarray, mask: np.ndarray) -> np.ndarray:
    brightness = shade(height, elevation_deg=35.0)
    return np.repeat(np.where(mask, brightness, 0.1)[..., None], 3, axis=-1)


def _zoom(image: np.ndarray, mask: np.ndarray, size=(180, 240)) -> np.ndarray:
    """The persons' bounding box (with a margin), resized to ``size`` (width, height)."""
    rows, cols = np.nonzero(mask)
    margin = 4
    top, bottom = max(rows.min() - margin, 0), min(rows.max() + margin + 1, mask.shape[0])
    left, right = max(cols.min() - margin, 0), min(cols.max() + margin + 1, mask.shape[1])
    crop = Image.fromarray((image[top:bottom, left:right] * 255).clip(0, 255).astype(np.uint8))
    crop.thumbnail(size, Image.Resampling.LANCZOS)
    canvas = Image.new("RGB", size, (26, 26, 26))
    canvas.paste(crop, ((size[0] - crop.width) // 2, (size[1] - crop.height) // 2))
    return np.asarray(canvas).astype(np.float32) / 255


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("out")
    parser.add_argument("--samples", type=int, default=3)
    parser.add_argument("--every", type=int, default=7)
    args = parser.parse_args()
    rows, keys, labels = [], [], []
    for index, sample in enumerate(iter_dataset(args.data)):
        if index % args.every:
            continue
        images, labels = panels(sample)
        rows.append([_zoom(image, sample.mask > 0) for image in images])
        keys.append(sample.key)
        if len(rows) == args.samples:
            break
    print(contact_sheet(rows, keys, args.out, columns=labels))


if __name__ == "__main__":
    main()

"""Crowded photos with exact instance masks, composited from rendered persons.

Persons are cut out of rendered photos with their instance masks, scaled, and pasted side
by side and in front of one another onto a rendered photo's background (the persons it
already shows stay; later ones hide earlier ones) until 4-8 persons remain visible. Used by
``benchmarks/masks.py`` (its crowded set) and by the person network's training data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from relief.labels import renumber
from relief.shards import iter_samples

MIN_SHARE = 0.0005  # a person counts when this share of the photo shows it (40x13 px at 1024 px)


def cutouts_and_backgrounds(shards: list[Path], every: int = 5) -> tuple[list, list]:
    """From every ``every``-th view of ``shards``: backgrounds ``(photo (S, S, 3) uint8, ids
    (S, S) uint8)`` and person cutouts ``(pixels (h, w, 3) uint8, outline (h, w) bool)``."""
    cutouts, backgrounds = [], []
    for shard in shards:
        for sample in iter_samples(shard):
            if int(sample.meta.get("view", 0)) % every:
                continue
            photo = sample.photos[0]
            backgrounds.append((photo, sample.mask))
            for k in np.unique(sample.mask)[1:]:
                person = sample.mask == k
                if person.sum() < 150:
                    continue
                rows, cols = np.nonzero(person)
                box = (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1)
                cutouts.append((photo[box[0]:box[1], box[2]:box[3]], person[box[0]:box[1], box[2]:box[3]]))
    return cutouts, backgrounds


def composite(backgrounds: list, cutouts: list, rng: np.random.Generator, side: int) -> tuple[np.ndarray, np.ndarray]:
    """One crowded photo: ``rgb (side, side, 3)`` float32 in [0, 1] and instance ids
    ``(side, side)`` uint8 numbered 1..n over the persons still visible."""
    photo, mask = backgrounds[rng.integers(len(backgrounds))]
    rgb = np.array(Image.fromarray(photo).resize((side, side), Image.Resampling.BICUBIC), np.float32) / 255
    ids = np.array(Image.fromarray(mask).resize((side, side), Image.Resampling.NEAREST))
    while len(set(np.unique(ids)) - {0}) < rng.integers(4, 9):
        pixels, person = cutouts[rng.integers(len(cutouts))]
        height = int(side * rng.uniform(0.25, 0.7))
        width = max(8, int(person.shape[1] * height / person.shape[0]))
        if width >= side:  # a person lying across the photo: too wide to place; draw another
            continue
        pixels = (
            np.asarray(Image.fromarray(pixels).resize((width, height), Image.Resampling.BILINEAR), np.float32) / 255
        )
        person = np.asarray(Image.fromarray(person.astype(np.uint8) * 255).resize((width, height))) > 127
        top = int(rng.integers(max(1, side - height - int(0.1 * side)), side - height + 1))
        left = int(rng.integers(-width // 4, side - 3 * width // 4))
        _paste(rgb, ids, pixels, person, top, left, int(ids.max()) + 1)
        ids = renumber(ids, min_share=MIN_SHARE)
    return rgb, ids


def _paste(rgb, ids, pixels, person, top, left, new_id) -> None:
    side = ids.shape[0]
    rows, cols = person.shape
    r0, c0 = max(0, top), max(0, left)
    r1, c1 = min(side, top + rows), min(side, left + cols)
    if r1 <= r0 or c1 <= c0:
        return
    region = person[r0 - top:r1 - top, c0 - left:c1 - left]
    rgb[r0:r1, c0:c1][region] = pixels[r0 - top:r1 - top, c0 - left:c1 - left][region]
    ids[r0:r1, c0:c1][region] = new_id

"""Which persons get a structure pass of their own, and where.

SNet runs on the whole photo at one size (:func:`relief.predict.structure_side`), set by
the persons together. A person far smaller than the others, or every person of a wide group
or a street, then reaches SNet a few dozen pixels tall, where it makes mannequin blobs: its
training persons were 51-88% of a 256 px view (the model records it). Such a person gets a
second pass in a square crop around it, framed as the median training view (the person
filling that share of the crop's side) and sized so that the person is :data:`CROP_FACTOR`
times as tall as a median training person, never more than :data:`MAX_CROP_ZOOM` times the
photo's own pixels; :func:`relief.core.paste.paste_person` puts its relief back in the
gradient domain, where the whole pass keeps how it stands against its neighbours. Plain
numpy: the networks run in :mod:`relief.predict`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# A person shorter than the training persons' 10th percentile in the whole pass gets a crop,
# where it is CROP_FACTOR times as tall as the median training person, but at most
# MAX_CROP_ZOOM times its size in the photo (an enlarged photo adds no detail, only the
# scale SNet knows). Measured on rendered strips (benchmarks/person_crops.py,
# docs/predict.md): doubling 128 px views beat running them at their own size (14.91 against
# 15.03 degrees) and zoom 1 did nothing there; factor 1.25 was as good as the best of 1 and
# 1.5 on 128 px views and between them on 256 px ones, for fewer pixels than 1.5.
MAX_CROP_ZOOM = 2.0
CROP_FACTOR = 1.25
# ... and only when the crop shows it at least this many times larger than the whole pass.
MIN_CROP_GAIN = 1.5
MAX_CROPS = 12  # the photo's smallest persons first
DEFAULT_FRACTIONS = {"p10": 0.51, "p50": 0.74}  # for models that do not record their persons' sizes


@dataclass(frozen=True)
class PersonCrop:
    """One person's own structure pass: ``box`` ``(x0, y0, x1, y1)`` in the photo's pixels
    (inside it) and ``size`` ``(width, height)``, SNet's input, of the same aspect."""

    label: int
    box: tuple[int, int, int, int]
    size: tuple[int, int]

    @property
    def zoom(self) -> float:
        """SNet's pixels per photo pixel in the crop."""
        return self.size[0] / (self.box[2] - self.box[0])


def plan_crops(labels: np.ndarray, structure_scale: float, info: dict) -> list[PersonCrop]:
    """The persons of ``labels`` worth a pass of their own.

    Args:
        labels: ``(H, W)`` instance ids of the photo SNet's input is made from (0 = background).
        structure_scale: the whole pass's pixels per photo pixel (1 or less).
        info: SNet's model description (``trained_resolution``, ``person_height_fraction``).
    Returns:
        The crops, smallest persons first, at most :data:`MAX_CROPS`.

    A person 60 px tall in a 1024 px street photo the whole pass sees at 0.375x:

    >>> labels = np.zeros((768, 1024), np.uint8); labels[300:360, 500:520] = 1
    >>> [crop] = plan_crops(labels, 0.375, {"trained_resolution": 256})
    >>> crop.box, crop.size, round(crop.zoom, 2)
    ((470, 290, 551, 371), (162, 162), 2.0)
    """
    from scipy.ndimage import find_objects

    resolution = float(info["trained_resolution"])
    fractions = {**DEFAULT_FRACTIONS, **(info.get("person_height_fraction") or {})}
    smallest, share = resolution * fractions["p10"], fractions["p50"]
    target = CROP_FACTOR * resolution * share
    rows, cols = labels.shape
    found = []
    # Every person's bounding box in one pass over the ids.
    for label, extent in enumerate(find_objects(np.asarray(labels, dtype=np.int32)), start=1):
        if extent is None:
            continue
        (y0, y1), (x0, x1) = (extent[0].start, extent[0].stop), (extent[1].start, extent[1].stop)
        tall, wide = y1 - y0, x1 - x0
        if tall * structure_scale >= smallest:
            continue
        zoom = min(target / tall, MAX_CROP_ZOOM)
        if zoom < MIN_CROP_GAIN * structure_scale:
            continue
        side = max(tall, wide) / share
        box = _square_box((x0 + x1) / 2, (y0 + y1) / 2, side, cols, rows)
        size = (max(16, round((box[2] - box[0]) * zoom)), max(16, round((box[3] - box[1]) * zoom)))
        found.append((tall, PersonCrop(label, box, size)))
    return [crop for _, crop in sorted(found, key=lambda item: item[0])[:MAX_CROPS]]


def _square_box(cx: float, cy: float, side: float, cols: int, rows: int) -> tuple[int, int, int, int]:
    """A ``side`` square centred on ``(cx, cy)``, moved inside the photo and cut to it where larger."""
    box = []
    for centre, extent in ((cx, cols), (cy, rows)):
        length = min(int(round(side)), extent)
        start = int(round(centre - length / 2))
        start = min(max(0, start), extent - length)
        box.append((start, start + length))
    (x0, x1), (y0, y1) = box
    return x0, y0, x1, y1

"""Instance labels: ``(H, W)`` integer arrays with 0 for the background and k for person k.

The one place where persons are numbered. Every id the project shows a user (the
``<stem>.instances.png`` files, ``--persons``, the web page's ticks) counts persons left to
right by the column of their centre (the mean column of their pixels), so that person 1 is
the leftmost whatever found it. At most :data:`MAX_INSTANCES` persons fit an 8-bit mask.

Each function runs in one pass over the pixels (``numpy.bincount``), whatever the number of
regions: a speckled mask with tens of thousands of regions costs what a clean one does.
"""

from __future__ import annotations

import numpy as np

MAX_INSTANCES = 255


def renumber(labels: np.ndarray, *, min_share: float = 0.0) -> np.ndarray:
    """Ids 1..n left to right by the centre column; regions below ``min_share`` dropped.

    Args:
        labels: ``(H, W)`` non-negative integers, 0 the background; ids need not be
            consecutive.
        min_share: a region covering less than this share of the frame becomes background.

    Returns:
        ``(H, W)`` uint8; ties in the centre keep the order of the old ids; the persons
        beyond the 255th (left to right) share id 255.

    >>> renumber(np.array([[0, 7, 0, 3], [0, 7, 0, 3]]))
    array([[0, 1, 0, 2],
           [0, 1, 0, 2]], dtype=uint8)
    >>> renumber(np.array([[5, 5, 5, 2]]), min_share=0.5)
    array([[1, 1, 1, 0]], dtype=uint8)
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"expected (H, W) labels, got shape {labels.shape}")
    if labels.size == 0 or labels.max(initial=0) == 0:
        return np.zeros(labels.shape, np.uint8)
    if labels.min() < 0:
        raise ValueError("labels must be non-negative (0 is the background)")
    if labels.dtype == np.uint8:
        present = ids_present(labels)
        if len(present) <= FEW_IDS:
            return _renumber_few(np.ascontiguousarray(labels), present, min_share)
    flat = labels.ravel().astype(np.int64)
    columns = np.broadcast_to(np.arange(labels.shape[1], dtype=np.float64), labels.shape).ravel()
    counts = np.bincount(flat)
    sums = np.bincount(flat, weights=columns)
    present = np.flatnonzero(counts)
    present = present[(present > 0) & (counts[present] / labels.size >= min_share)]
    centres = sums[present] / counts[present]
    order = present[np.argsort(centres, kind="stable")]
    lookup = np.zeros(len(counts), np.uint8)
    lookup[order] = np.minimum(np.arange(1, len(order) + 1), MAX_INSTANCES)
    return lookup[labels]


# uint8 ids with at most this many persons are numbered by one comparison per person
# (OpenCV's column sums of it) instead of two weighted counts of every pixel in 64-bit: three
# persons at 12 MP 0.35x the time (benchmarks/renumber.py). More ids (a speckled sidecar) take
# the one-pass way.
FEW_IDS = 16


def _renumber_few(labels: np.ndarray, present: list[int], min_share: float) -> np.ndarray:
    """:func:`renumber` of contiguous uint8 ``labels`` holding the few ids ``present``
    (:func:`ids_present` of them): the same ids."""
    import cv2

    columns = np.arange(labels.shape[1], dtype=np.int64)
    centres, kept = [], []
    for k in present:
        per_column = cv2.reduce((labels == k).view(np.uint8), 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[0]
        count = int(per_column.sum())
        if count / labels.size >= min_share:
            # The same float64 quotient as the one-pass way's: both sums are exact integers.
            kept.append(k)
            centres.append(float(per_column.astype(np.int64) @ columns) / count)
    order = np.asarray(kept, np.int64)[np.argsort(np.asarray(centres), kind="stable")]
    lookup = np.zeros(256, np.uint8)
    lookup[order] = np.minimum(np.arange(1, len(order) + 1), MAX_INSTANCES)
    return cv2.LUT(labels, lookup)


def ids_present(labels: np.ndarray) -> list[int]:
    """The ids (above 0) that occur in ``labels`` (non-negative integers), ascending: a count
    per id, not a sort of every pixel (``np.unique`` took 0.24 s on a 12 MP photo's uint8 ids,
    OpenCV's histogram of them 5-10 ms).

    >>> ids_present(np.array([[0, 7, 0, 3], [0, 7, 0, 3]], dtype=np.uint8))
    [3, 7]
    """
    labels = np.asarray(labels)
    if labels.size == 0:
        return []
    if labels.dtype == np.uint8 and labels.ndim == 2:
        import cv2

        counts = cv2.calcHist([np.ascontiguousarray(labels)], [0], None, [256], [0, 256])[:, 0]
    else:
        counts = np.bincount(labels.ravel().astype(np.int64))
    return [int(k) + 1 for k in np.flatnonzero(counts[1:])]  # ids above 0, a photo without background too


def regions(mask: np.ndarray) -> np.ndarray:
    """A binary ``(H, W)`` mask's connected regions (4-connected) as ids, left to right.

    >>> regions(np.array([[1, 0, 1, 1]], dtype=bool))
    array([[1, 0, 2, 2]], dtype=uint8)
    """
    from scipy.ndimage import label

    found, _ = label(np.asarray(mask, dtype=bool))
    return renumber(found)

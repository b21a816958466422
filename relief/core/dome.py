"""The silhouette dome: the person mask inflated into a smooth height (numpy).

Used twice: as the ``dome`` baseline of ``relief-eval`` (the silhouette alone, what a relief
without any knowledge of bodies gives), and as the prior that SNet variants with
``prior="dome"`` start from and correct (see :mod:`relief.networks`).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt


def dome_height(mask: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool mask -> ``(H, W)`` float64 ``sqrt(distance to the outline)`` inside, 0 outside.

    Heights in pixel units of the mask (distances in pixels, before the square root): a
    dome of a mask resampled by a factor r is about sqrt(r) times as high.

    >>> dome_height(np.array([[0, 1, 1, 1, 0]], dtype=bool)).round(4).tolist()
    [[0.0, 1.0, 1.4142, 1.0, 0.0]]
    """
    return np.sqrt(distance_transform_edt(np.asarray(mask, dtype=bool)))

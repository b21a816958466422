"""Outlines that follow the photo: edge-aware refinement of a soft mask.

A detector's person probability comes from a coarse grid (mediapipe's 256 px masks), so its
outline, upsampled, is a staircase that ignores the photo's edges. :func:`guided_filter`
(He, Sun and Tang, "Guided Image Filtering", ECCV 2010, the colour-guide form) rebuilds the
soft mask as a local linear function of the photo's colours: where the photo has an edge
the mask gets one, where the photo is smooth the mask stays smooth. Thresholding the result
at 0.5 gives an outline on the photo's edges, smooth between them.
"""

from __future__ import annotations

import numpy as np


def box_mean(values: np.ndarray, radius: int) -> np.ndarray:
    """The mean over the ``(2 radius + 1)`` square around each pixel, ``(H, W[, C])`` float32;
    at the borders, over the part of the square inside the image (OpenCV's normalised box
    filter with reflected borders would bias the border pixels towards their inner ones)."""
    import cv2

    values = np.asarray(values, np.float32)
    size = (2 * radius + 1, 2 * radius + 1)
    total = cv2.boxFilter(values, -1, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
    count = cv2.boxFilter(np.ones(values.shape[:2], np.float32), -1, size, normalize=False,
                          borderType=cv2.BORDER_CONSTANT)
    return total / (count[..., None] if values.ndim == 3 else count)


def guided_filter(guide: np.ndarray, source: np.ndarray, radius: int, eps: float = 1e-3, *,
                  subsample: int = 1) -> np.ndarray:
    """He et al.'s guided filter with a colour guide.

    Args:
        guide: ``(H, W, 3)`` the photo, float in [0, 1].
        source: ``(H, W)`` the soft mask to refine, float in [0, 1].
        radius: the window's half side, pixels (edges the mask should snap to lie within it).
        eps: regularisation, in squared guide units: larger keeps more of the source's
            smoothness, smaller follows weaker photo edges.
        subsample: He and Sun's fast guided filter: the coefficients computed at this much
            lower a resolution.
    Returns:
        ``(H, W)`` float32, the refined mask (not clipped; values leave [0, 1] by a little).

    One pass moves an outline part of the way to the photo's edge (see :func:`snap_mask`):

    >>> import numpy as np
    >>> photo = np.zeros((40, 40, 3), np.float32); photo[:, 20:] = 1.0   # an edge at column 20
    >>> coarse = np.zeros((40, 40), np.float32); coarse[:, 16:] = 1.0    # a mask 4 px off it
    >>> refined = guided_filter(photo, coarse, radius=8, eps=1e-3)
    >>> int((refined[20] > 0.5).argmax())
    18
    """
    return GuidedFilter(guide, radius, eps, subsample=subsample)(source)


class GuidedFilter:
    """:func:`guided_filter` with one guide for several sources: the guide's window means
    and its regularised covariances' inverses (nine of the thirteen box-filtered channels,
    and the 3x3 inversions) are computed once, not at every pass of :func:`snap_mask`.

    Every channel is kept as its own contiguous ``(h, w)`` plane, and each window's pixel
    count (the borders' partial windows) is box-filtered once: arithmetic on the slices of
    an ``(h, w, C)`` array strides across its channels (the refinement 0.46x the time,
    ``benchmarks/outline_refine.py --against interleaved-guide``)."""

    _PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))

    def __init__(self, guide: np.ndarray, radius: int, eps: float = 1e-3, *, subsample: int = 1):
        import cv2

        full = np.asarray(guide, np.float32)
        rows, cols = full.shape[:2]
        self.subsample = subsample
        small = full
        if subsample > 1:
            self.small_size = (max(1, cols // subsample), max(1, rows // subsample))
            small = cv2.resize(full, self.small_size, interpolation=cv2.INTER_AREA)
            radius = max(1, round(radius / subsample))
        self.radius = radius
        self.full = [np.ascontiguousarray(full[..., i]) for i in range(3)]
        self.guide = [np.ascontiguousarray(small[..., i]) for i in range(3)]
        size = (2 * radius + 1, 2 * radius + 1)
        count = cv2.boxFilter(np.ones(small.shape[:2], np.float32), -1, size, normalize=False,
                              borderType=cv2.BORDER_CONSTANT)
        self._per_window = np.float32(1.0) / count
        self.mean_i = [self._mean(channel) for channel in self.guide]
        mean_i = self.mean_i
        c = {(i, j): self._mean(self.guide[i] * self.guide[j]) - mean_i[i] * mean_i[j] for i, j in self._PAIRS}
        for i in range(3):
            c[i, i] += np.float32(eps)
        # The inverse of each window's regularised 3x3 covariance, in closed form.
        adjugate = {(0, 0): c[1, 1] * c[2, 2] - c[1, 2] ** 2, (0, 1): c[0, 2] * c[1, 2] - c[0, 1] * c[2, 2],
                    (0, 2): c[0, 1] * c[1, 2] - c[0, 2] * c[1, 1], (1, 1): c[0, 0] * c[2, 2] - c[0, 2] ** 2,
                    (1, 2): c[0, 1] * c[0, 2] - c[0, 0] * c[1, 2], (2, 2): c[0, 0] * c[1, 1] - c[0, 1] ** 2}
        determinant = c[0, 0] * adjugate[0, 0] + c[0, 1] * adjugate[0, 1] + c[0, 2] * adjugate[0, 2]
        self.inverse = {pair: value / determinant for pair, value in adjugate.items()}

    def _mean(self, plane: np.ndarray) -> np.ndarray:
        """The mean over each pixel's window of an ``(h, w)`` plane, as :func:`box_mean`."""
        import cv2

        size = (2 * self.radius + 1, 2 * self.radius + 1)
        total = cv2.boxFilter(plane, -1, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
        return total * self._per_window

    def __call__(self, source: np.ndarray) -> np.ndarray:
        """``(H, W)`` source -> ``(H, W)`` float32 refined, as :func:`guided_filter`."""
        import cv2

        source = np.asarray(source, np.float32)
        rows, cols = source.shape
        if self.subsample > 1:
            source = cv2.resize(source, self.small_size, interpolation=cv2.INTER_AREA)
        mean_p = self._mean(source)
        cov_ip = [self._mean(channel * source) - mean_i * mean_p for channel, mean_i in zip(self.guide, self.mean_i)]
        inverse = self.inverse
        a = [inverse[min(i, 0), max(i, 0)] * cov_ip[0] + inverse[min(i, 1), max(i, 1)] * cov_ip[1]
             + inverse[min(i, 2), max(i, 2)] * cov_ip[2] for i in range(3)]
        b = mean_p - a[0] * self.mean_i[0] - a[1] * self.mean_i[1] - a[2] * self.mean_i[2]
        mean_a, mean_b = [self._mean(plane) for plane in a], self._mean(b)
        if self.subsample > 1:
            mean_a = [cv2.resize(plane, (cols, rows), interpolation=cv2.INTER_LINEAR) for plane in mean_a]
            mean_b = cv2.resize(mean_b, (cols, rows), interpolation=cv2.INTER_LINEAR)
        out = mean_a[0] * self.full[0]
        out += mean_a[1] * self.full[1]
        out += mean_a[2] * self.full[2]
        out += mean_b
        return out


def snap_mask(guide: np.ndarray, soft: np.ndarray, radius: int, eps: float = 1e-3, *,
              passes: int = 3, subsample: int = 1) -> np.ndarray:
    """A soft mask moved onto the photo's edges: :func:`guided_filter` ``passes`` times, the
    outline re-drawn (thresholded at 0.5) between passes, so that an outline up to about
    ``radius`` / 2 pixels off an edge reaches it; the last pass is left soft.

    Args and shapes as :func:`guided_filter`. Returns ``(H, W)`` float32 in [0, 1].

    >>> import numpy as np
    >>> photo = np.zeros((40, 40, 3), np.float32); photo[:, 20:] = 1.0
    >>> coarse = np.zeros((40, 40), np.float32); coarse[:, 16:] = 1.0
    >>> int((snap_mask(photo, coarse, radius=8)[20] > 0.5).argmax())
    20
    >>> coarse = np.zeros((40, 40), np.float32); coarse[:, 23:] = 1.0    # or 3 px inside it
    >>> int((snap_mask(photo, coarse, radius=8)[20] > 0.5).argmax())
    20
    """
    soft = np.asarray(soft, np.float32)
    refine = GuidedFilter(guide, radius, eps, subsample=subsample)
    for _ in range(passes - 1):
        soft = (refine(soft) > 0.5).astype(np.float32)
    return np.clip(refine(soft), 0.0, 1.0)


# The outline refinement's working long side (pixels) and window (a share of that side).
REFINE_SIDE = 1024
REFINE_RADIUS_SHARE = 0.008


def refine_instances(photo: np.ndarray, labels: np.ndarray, probability: np.ndarray, *, side: int = REFINE_SIDE,
                     radius_share: float = REFINE_RADIUS_SHARE, eps: float = 1e-3) -> np.ndarray:
    """Instance ids whose outlines follow the photo's edges, at the photo's full size.

    The persons' soft mask is refined by :func:`snap_mask` at ``side`` pixels on the long
    side at most (its cost grows with the pixels; the refined soft mask, upsampled bilinearly
    and thresholded at 0.5, stays smooth at any size), with a window of ``radius_share`` of
    the long side. Each pixel inside takes the id of the nearest pixel the detectors gave to
    a person, within three windows of it (farther ones, which only the refinement put
    inside, stay background).

    Args:
        photo: ``(H, W, 3)`` float RGB in [0, 1].
        labels: ``(h, w)`` uint8 instance ids (0 = background), any size.
        probability: ``(h, w)`` the soft person mask the ids rest on, in [0, 1].
    Returns:
        ``(H, W)`` uint8 instance ids.
    """
    from relief.core.resample import resize_image, shrink_area

    rows, cols = photo.shape[:2]
    if not labels.any():
        return np.zeros((rows, cols), np.uint8)
    scale = min(1.0, side / max(rows, cols))
    size = (max(1, round(cols * scale)), max(1, round(rows * scale)))
    # A larger photo's guide is its area average (OpenCV's, 0.2x Pillow's box at 12 MP).
    guide = np.clip(shrink_area(photo, size) if scale < 1 else resize_image(photo, size, method="bilinear"), 0.0, 1.0)
    # Only the kept persons' probability: fragments the ids dropped are not brought back.
    near = _nearest(labels, size)
    soft = np.clip(resize_image(probability, size, method="bilinear"), 0.0, 1.0)
    soft = np.where(near > 0, soft, np.minimum(soft, 0.3))
    radius = max(2, round(radius_share * max(size)))
    refined = snap_mask(guide, soft, radius, eps, subsample=2 if radius >= 4 else 1)
    ids = _nearest_ids(near, 3 * radius)
    if (size[1], size[0]) != (rows, cols):
        refined = resize_image(refined, (cols, rows), method="bilinear")
        ids = _nearest(ids, (cols, rows))
    return np.where(refined > 0.5, ids, 0).astype(np.uint8)


def _nearest_ids(labels: np.ndarray, reach: float) -> np.ndarray:
    """Each pixel within ``reach`` pixels (Euclidean) of a labelled one takes the id of the
    nearest labelled pixel; farther ones 0. ``(H, W)`` uint8 ids -> ``(H, W)`` uint8.

    OpenCV's distance transforms (the exact one for the reach; the nearest pixel from its
    5x5 approximation, which may pick another of two nearly equidistant persons): several
    times faster than scipy's exact transform with indices at 1024 px (the whole refinement
    0.82-0.86x, ``benchmarks/outline_refine.py --against exact-nearest``).

    >>> ids = np.zeros((1, 9), np.uint8); ids[0, 0], ids[0, 8] = 1, 2
    >>> _nearest_ids(ids, 3).tolist()
    [[1, 1, 1, 1, 0, 2, 2, 2, 2]]
    """
    import cv2

    background = (labels == 0).astype(np.uint8)
    within = cv2.distanceTransform(background, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) <= reach
    present = np.unique(labels[labels > 0])
    if len(present) <= 1:
        return np.where(within, present[0] if len(present) else 0, 0).astype(np.uint8)
    # Each labelled pixel is its own label, numbered from 1 in raster order.
    _, nearest = cv2.distanceTransformWithLabels(background, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    ids = np.concatenate([[0], labels[labels > 0]]).astype(np.uint8)
    return np.where(within, ids[nearest], 0).astype(np.uint8)


def _nearest(labels: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``labels`` resized to ``size`` = (width, height) by nearest neighbour."""
    import cv2

    if labels.shape == (size[1], size[0]):
        return labels
    return cv2.resize(labels, size, interpolation=cv2.INTER_NEAREST)

"""Composing a relief as a carver would: where the depth goes (plain functions on arrays).

A predicted relief has no opinion on three things a carver decides: a person cut by the
photo's border has no background there to stand on, so its height ramps up to the frame;
one stray point (a spike, a wrongly masked blob) sets the scale when the maximum is mapped
to the relief's depth; and the silhouette is a vertical wall no tool or print makes well.

- :func:`sink_frame_edges`: a person cut by the frame sinks into the base there: its
  heights weighted by the smoothest surface from 0 on the cut edge to 1 on its outline, as
  carvers taper a bust.
- :func:`robust_level`: heights measured against a high percentile of the persons'
  heights, the few above it compressed by the paper's sigmoid S, so that the maximum is no
  longer decided by one point.
- :func:`emphasise_faces`: heads given a larger share of the depth, around the face
  detector's boxes.
- :func:`add_face_depth`: the face mesh's nose, eye sockets and mouth on the heads, without
  the face's own dome, walls and tilt (the head has those).
- :func:`draft_edges`: the silhouette's wall replaced by a rounded edge that never rises
  steeper than a draft angle from the outline; a figure too narrow for its height under
  that draft is lowered as a whole first, so that it keeps its shape instead of becoming a
  tent.
"""

from __future__ import annotations

import numpy as np

from relief.core.gradients import gradient, sigmoid_variant

# The share of a figure's pixels that :func:`draft_edges` keeps below its cone by lowering
# the figure: with the rest cut, a rim of about a quarter of a small figure's width, its top
# keeps the network's shape (looked at on OpenCV's pedestrian video, 6-12 mm figures).
DRAFT_UNDER_CONE = 0.75
# ... and of its part of the relief's highest tenth (its face) when the cone cuts that part
# more than the figure: a head a few millimetres wide on a wide body (the astronaut on a
# 37.5 mm plaque: 14% of the top cut against 2% of the figure) had its face cut to planes.
DRAFT_TOP_UNDER_CONE = 0.95


def frame_cut(mask: np.ndarray, inside: np.ndarray | None = None) -> np.ndarray:
    """``(H, W)`` bool: the mask's pixels on the frame (where a person is cut): the photo's
    border, or with ``inside`` (``(H, W)`` bool, the plaque's picture area, a curved
    outline) the pixels of ``inside`` next to one outside it or on the border."""
    mask = np.asarray(mask, bool)
    border = np.zeros(mask.shape, bool)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    if inside is not None:
        from scipy.ndimage import binary_erosion

        inside = np.asarray(inside, bool)
        border = (border & inside) | (inside & ~binary_erosion(inside))
        mask = mask & inside
    return mask & border


# The frame weight's CG stops at this relative residual, solved in float32: a weight in
# [0, 1] within 3e-5 of the exact one, a tenth of a micron on a 5 mm relief.
FRAME_WEIGHT_RTOL = 1e-5


def frame_weight(mask: np.ndarray, *, side: int = 256, inside: np.ndarray | None = None,
                 rtol: float = FRAME_WEIGHT_RTOL, dtype=np.float32) -> np.ndarray:
    """How much of a person's height to keep when the frame cuts it: the harmonic function
    (the smoothest surface) that is 0 on the cut edge and 1 on the person's outline, solved
    at ``side`` pixels on the long side at most and resampled.

    Returns ``(H, W)`` float64 in [0, 1]; 1 everywhere if nobody is cut, 0 outside the mask.
    ``inside``: the frame is that region's outline (:func:`frame_cut`). ``rtol`` and
    ``dtype``: the solve's (:func:`relief.core.poisson.integrate_poisson_masked`).
    """
    import cv2

    from relief.core.poisson import integrate_poisson_masked

    mask = np.asarray(mask, bool)
    rows, cols = mask.shape
    if not frame_cut(mask, inside).any():
        return mask.astype(np.float64)
    scale = min(1.0, side / max(rows, cols))
    small = (max(2, round(cols * scale)), max(2, round(rows * scale)))
    if inside is not None:
        inside_small = cv2.resize(np.asarray(inside, np.float32), small, interpolation=cv2.INTER_AREA) > 0.5
        mask = mask & np.asarray(inside, bool)
    else:
        inside_small = None
    m = cv2.resize(mask.astype(np.float32), small, interpolation=cv2.INTER_AREA) > 0.5
    cut = frame_cut(m, inside_small)
    free = m & ~cut
    # 0 on the cut edge, 1 on the background beyond the outline, harmonic in between: the
    # difference from that step is 0 on both, so it is the masked Poisson solve (held at 0
    # outside the free pixels, every edge touching them) of the step's negated gradient. Its
    # preconditioned CG (float64 at rtol 1e-6) was within 3e-6 of the direct sparse solve it
    # replaced, at 0.5x the time (docs/benchmarks.md, the frame weight); in float32 at
    # FRAME_WEIGHT_RTOL, 3e-5 and 0.7x again.
    weight = np.where(m, 0.0, 1.0)
    if free.any():
        gx, gy = gradient(weight)
        weight = weight + integrate_poisson_masked(-gx, -gy, free, rtol=rtol, dtype=dtype)
    full = cv2.resize(weight, (cols, rows), interpolation=cv2.INTER_LINEAR)
    return np.where(mask, np.clip(full, 0.0, 1.0), 0.0)


def sink_frame_edges(height: np.ndarray, mask: np.ndarray, *, fade_px: float, inside: np.ndarray | None = None,
                     factor=...) -> np.ndarray:
    """A relief whose persons cut by the frame sink into the base at the frame.

    The heights are multiplied by :func:`frame_weight` (0 on the cut edge, rising smoothly to
    1 at the person's outline): the ramp up to the border is gone, a bust's chest slopes
    into the base, the parts far from the cut (a face) keep their height, and no detail
    changes sign. Then a smooth step from 0 at the cut edge to 1 at ``fade_px`` from it
    rounds the contact with the base.

    Args:
        height: ``(H, W)`` relief, 0 outside the mask.
        mask: ``(H, W)`` bool, True on the persons.
        fade_px: the final step's length in pixels (0: none).
        inside: a plaque's picture area: the frame is its outline (:func:`frame_cut`), and
            the relief is 0 outside it.
        factor: :func:`frame_factor` of these arguments, worked out beforehand (it reads no
            height: the photo job computes it on another thread); ``...`` computes it here.
    Returns:
        ``(H, W)`` float64, >= 0, 0 outside the mask; ``height`` itself (as float64) if no
        person touches the frame.

    >>> ramp = np.tile(np.linspace(0.0, 10.0, 40), (20, 1))   # rising to the right-hand edge
    >>> mask = np.zeros((20, 40), bool); mask[4:16, 10:] = True
    >>> sunk = sink_frame_edges(np.where(mask, ramp, 0.0), mask, fade_px=3)
    >>> float(sunk[:, -1].max()), int(sunk.max(axis=0).argmax()) < 36   # the top is no longer at the frame
    (0.0, True)
    """
    height = np.asarray(height, np.float64)
    if factor is ...:
        factor = frame_factor(mask, fade_px=fade_px, inside=inside)
    mask = np.asarray(mask, bool) if inside is None else np.asarray(mask, bool) & np.asarray(inside, bool)
    if factor is None:
        return height if inside is None else np.where(mask, height, 0.0)
    return np.where(mask, np.maximum(height, 0.0) * factor, 0.0)


def frame_factor(mask: np.ndarray, *, fade_px: float, inside: np.ndarray | None = None) -> np.ndarray | None:
    """What :func:`sink_frame_edges` multiplies the heights by (same arguments): the
    :func:`frame_weight` times the smooth step over ``fade_px`` from the cut edge, ``(H, W)``
    float64 in [0, 1], 0 outside the mask (and ``inside``); None if no person touches the frame."""
    mask = np.asarray(mask, bool) if inside is None else np.asarray(mask, bool) & np.asarray(inside, bool)
    cut = frame_cut(mask, inside)
    if not cut.any():
        return None
    factor = frame_weight(mask, inside=inside)
    if fade_px > 0:
        factor *= _smooth_step_from(cut, fade_px)
    return factor


def _smooth_step_from(cut: np.ndarray, length_px: float) -> np.ndarray:
    """A smooth step from 0 on ``cut`` to 1 at ``length_px`` from it, ``(H, W)`` float64.

    Only the box around the cut pixels widened by ``length_px`` can be below 1, and every
    cut pixel is in it, so the distances there are the whole photo's (a bust cut by the
    bottom edge: a strip, not 12 MP)."""
    step = np.ones(cut.shape)
    rows, cols = np.nonzero(cut)
    if not len(rows):
        return step
    reach = int(np.ceil(length_px)) + 1
    box = np.s_[max(rows.min() - reach, 0):rows.max() + reach + 1, max(cols.min() - reach, 0):cols.max() + reach + 1]
    t = np.clip(_distance_inside(~cut[box]) / length_px, 0.0, 1.0)
    step[box] = t * t * (3.0 - 2.0 * t)
    return step


# A head raised to its floor (:func:`emphasise_faces`) gets this emphasis at most at its
# face's centre: a head far below its body (a face in shadow the network read as a hollow)
# is lifted, not stretched into a spike.
MAX_FACE_EMPHASIS = 1.5


def emphasise_faces(height: np.ndarray, mask: np.ndarray, faces, *, emphasis: float, head_share: float = 0.0,
                    persons: np.ndarray | None = None) -> np.ndarray:
    """Heads given a larger share of the depth: the heights multiplied by ``1 + emphasis``
    at each face's centre, falling smoothly (a Gaussian over the head, 1.1 face widths and
    1.3 face heights across its radii) to 1 away from it; the face's own relief (nose, eye
    sockets, mouth) grows with it.

    With ``head_share``, a head that would still stand lower than that share of its own
    person's height (the median over its face box against the person's 95th percentile) gets
    the emphasis that lifts it there, up to ``MAX_FACE_EMPHASIS``: a carver's head stands
    out from the body below it, where the network may have left it below a puffed suit or a
    raised shoulder. Against the person's own height, not the relief's, so that a person
    standing behind another stays behind.

    Args:
        height: ``(H, W)`` relief >= 0, 0 outside the mask.
        mask: ``(H, W)`` bool.
        faces: boxes ``(x0, y0, x1, y1)`` in pixels (the face detector's).
        emphasis: 0 = none.
        head_share: the heads' floor, in [0, 1); 0 = none.
        persons: ``(H, W)`` instance ids (0 = background), for each head's own person; None:
            the whole mask is one person.
    Returns:
        ``(H, W)`` float64.

    >>> h = np.ones((40, 40)); m = h > 0
    >>> out = emphasise_faces(h, m, [(15, 10, 25, 20)], emphasis=0.5)
    >>> round(float(out[15, 20]), 2), round(float(out[39, 0]), 2)
    (1.5, 1.0)
    >>> sunk = np.where((np.arange(40) >= 10)[:, None] & (np.arange(40) < 20)[:, None], 0.4, 1.0) * h
    >>> lifted = emphasise_faces(sunk, m, [(15, 10, 25, 20)], emphasis=0.5, head_share=0.8)
    >>> round(float(np.median(lifted[10:20, 15:25])), 2)   # the head at 0.8 of its body's height
    0.8
    """
    height = np.asarray(height, np.float64)
    if emphasis <= 0 or not len(faces):
        return height
    rows, cols = height.shape
    y, x = np.arange(rows, dtype=np.float64), np.arange(cols, dtype=np.float64)
    mask = np.asarray(mask, bool)
    gains = _head_gains(height, mask, faces, emphasis, head_share, persons, y, x) if head_share > 0 \
        else [emphasis] * len(faces)
    weight = np.zeros((rows, cols))
    for (x0, y0, x1, y1), gain in zip(faces, gains):
        # The Gaussian is separable: the outer product of its two axes (no 2-D exponential).
        gy, gx = _face_gaussian(x0, y0, x1, y1, y, x)
        np.maximum(weight, gain * np.outer(gy, gx), out=weight)
    return np.where(mask, height * (1.0 + weight), 0.0)


def _face_gaussian(x0, y0, x1, y1, y: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`emphasise_faces`' head weight along the rows ``y`` and the columns ``x``."""
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    rx, ry = max(1.1 * (x1 - x0), 1.0), max(1.3 * (y1 - y0), 1.0)
    return np.exp(-2.0 * ((y - cy) / ry) ** 2), np.exp(-2.0 * ((x - cx) / rx) ** 2)


def _head_gains(height, mask, faces, emphasis, head_share, persons, y, x) -> list[float]:
    """Each face's emphasis for :func:`emphasise_faces`: ``emphasis``, or more up to
    ``MAX_FACE_EMPHASIS`` where its head stays under ``head_share`` of its person's 95th
    percentile; a face mostly off its person (a hand over it, a face box off the mask) keeps
    ``emphasis``."""
    rows, cols = height.shape
    references: dict[int, float] = {}
    gains = []
    for x0, y0, x1, y1 in faces:
        gains.append(emphasis)
        r0, r1 = int(np.clip(np.floor(y0), 0, rows)), int(np.clip(np.ceil(y1), 0, rows))
        c0, c1 = int(np.clip(np.floor(x0), 0, cols)), int(np.clip(np.ceil(x1), 0, cols))
        if r1 <= r0 or c1 <= c0:
            continue
        person = 0
        if persons is not None:
            person = int(persons[int(np.clip((y0 + y1) / 2, 0, rows - 1)), int(np.clip((x0 + x1) / 2, 0, cols - 1))])
        own = mask if persons is None or person == 0 else np.asarray(persons) == person
        on = own[r0:r1, c0:c1]
        if on.sum() < 0.3 * on.size:
            continue
        if person not in references:
            values = height[own]
            # A 12 MP person's percentile from a strided sample of its pixels (the same to a
            # few thousandths).
            references[person] = float(np.percentile(values[:: max(1, values.size // 1_000_000)], 95))
        gy, gx = _face_gaussian(x0, y0, x1, y1, y[r0:r1], x[c0:c1])
        head, weight = height[r0:r1, c0:c1][on], np.outer(gy, gx)[on]
        target = head_share * references[person]

        def median_at(gain: float) -> float:
            return float(np.median(head * (1.0 + gain * weight)))

        if median_at(emphasis) >= target or median_at(MAX_FACE_EMPHASIS) <= 0:
            continue
        low, high = emphasis, max(emphasis, MAX_FACE_EMPHASIS)
        if median_at(high) < target:
            gains[-1] = high
            continue
        for _ in range(30):  # the median grows with the gain: bisection to a thousandth of it
            middle = (low + high) / 2
            low, high = (middle, high) if median_at(middle) < target else (low, middle)
        gains[-1] = high
    return gains


# add_face_depth works on the faces at most this many pixels across: its features (eye
# sockets, the nose) are a fifth of a face, and at 256 it took 0.31 s on the example
# portrait's face against 0.05 s at 128, the relief differing by 0.6% of the features'
# height, rms (benchmarks/face_depth.py).
FACE_WORK_SIDE = 128
# The face canvas's slopes are compressed to about this (height per pixel): a face's sides,
# seen nearly edge-on, rise as walls in the canvas and were added as a rim around the face.
FACE_SLOPE_CAP = 0.3
# A face whose canvas tilts by more than the first slope (its best plane's, height per
# pixel) is turned from the camera, and its depth fades out until the second: in a three-
# quarter view the canvas is a wedge rising to the nose on the face's edge, which stuck on
# the head as a disc (scikit-image's cameraman: 0.72; frontal faces 0.1-0.3).
FACE_TURNED_SLOPES = (0.3, 0.6)
FACE_MIN_FEATURE = 0.005  # features lower than this share of a face side are none


def add_face_depth(height: np.ndarray, mask: np.ndarray, face_depth: np.ndarray, covered: np.ndarray, *,
                   amount: float, face_px: float, features=...) -> np.ndarray:
    """The face canvas's features added to the relief where it covers a person: its nose, eye
    sockets, lips and chin on the head the network made, not the face's own dome or tilt
    (the head has those already).

    Per face (a connected part of ``covered``), in the gradient domain as the relief itself:
    the canvas smoothed over 2% of a face side (its facets), less its best quadratic (the
    face's dome and tilt), its slopes compressed to about ``FACE_SLOPE_CAP``
    (:func:`relief.core.gradients.sigmoid_variant`'s shape), integrated back with 0 outside
    the face (:func:`relief.core.poisson.integrate_poisson_masked`), faded in over 15% of a
    face side from its edge, and weighted down for a face turned from the camera
    (``FACE_TURNED_SLOPES``). Scaled so that the highest point of the faces, unweighted,
    adds ``amount`` times the persons' 99th-percentile height.

    Args:
        height: ``(H, W)`` relief >= 0, 0 outside the mask.
        mask: ``(H, W)`` bool.
        face_depth: ``(H, W)`` the canvas's nearness in pixels (0 outside ``covered``).
        covered: ``(H, W)`` bool, where the canvas has a face.
        amount: 0 = none.
        face_px: a typical face side, pixels (the face boxes' median).
        features: :func:`face_features` of these arguments, worked out beforehand (they
            read no height: the photo job computes them on another thread); ``...`` computes
            them here.
    Returns:
        ``(H, W)`` float64, 0 outside the mask.

    >>> h = np.ones((40, 40)); m = h > 0
    >>> yy, xx = np.mgrid[:40, :40]; c = (yy - 20) ** 2 + (xx - 20) ** 2 < 100
    >>> d = np.where(c, 10.0 - np.sqrt((yy - 20) ** 2 + (xx - 20) ** 2), 0.0)
    >>> out = add_face_depth(h, m, d, c, amount=0.5, face_px=20)
    >>> round(float(out[20, 20]), 2) > 1.3, float(out[0, 0])
    (True, 1.0)
    """
    height = np.asarray(height, np.float64)
    if amount <= 0:
        return height
    if features is ...:
        features = face_features(mask, face_depth, covered, face_px=face_px)
    if features is None:
        return height
    scale = amount * float(np.percentile(height[mask], 99))
    # Below the outline's surface (eye sockets can be) the relief may sink, never below the base.
    return np.where(mask, np.maximum(height + scale * features, 0.0), 0.0)


def face_features(mask: np.ndarray, face_depth: np.ndarray, covered: np.ndarray, *, face_px: float
                  ) -> np.ndarray | None:
    """The features :func:`add_face_depth` adds (same arguments), before their scale: ``(H, W)``
    float64, 0 off the faces, the highest point of the faces (unweighted for turned faces) at
    1; None where there is none to add (no face on the mask, or a canvas all dome and tilt)."""
    import cv2
    from scipy import ndimage

    from relief.core.poisson import integrate_poisson_masked

    inside = covered & mask
    if not inside.any():
        return None
    # Worked out over the faces' box only, at most FACE_WORK_SIDE pixels across (the canvas
    # is smooth), and resampled: a 12 MP photo's face costs what a small one's does.
    rows_idx, cols_idx = np.nonzero(inside)
    margin = int(np.ceil(0.1 * face_px)) + 2
    y0, y1 = max(rows_idx.min() - margin, 0), min(rows_idx.max() + margin + 1, mask.shape[0])
    x0, x1 = max(cols_idx.min() - margin, 0), min(cols_idx.max() + margin + 1, mask.shape[1])
    box_inside = inside[y0:y1, x0:x1]
    box_depth = np.where(box_inside, np.asarray(face_depth, np.float64)[y0:y1, x0:x1], 0.0)
    factor = min(1.0, FACE_WORK_SIDE / max(box_inside.shape))
    small = (max(2, round(box_inside.shape[1] * factor)), max(2, round(box_inside.shape[0] * factor)))
    if factor < 1.0:
        depth_small = cv2.resize(box_depth.astype(np.float32), small, interpolation=cv2.INTER_AREA).astype(np.float64)
        inside_small = cv2.resize(box_inside.astype(np.float32), small, interpolation=cv2.INTER_AREA) > 0.5
    else:
        depth_small, inside_small = box_depth, box_inside
    face_small = face_px * factor
    sigma = max(0.02 * face_small, 0.5)
    # A normalised blur: the smoothing inside the face is not pulled down by the zeros outside.
    weight = ndimage.gaussian_filter(inside_small.astype(np.float64), sigma)
    smooth = ndimage.gaussian_filter(np.where(inside_small, depth_small, 0.0), sigma) / np.maximum(weight, 1e-6)
    face_ids, count = ndimage.label(inside_small)
    features = np.zeros_like(smooth)
    turned = np.ones(count + 1)  # each face's weight, by its id
    for k in range(1, count + 1):
        features_k, slope = _less_quadratic(smooth, face_ids == k)
        features += features_k
        # The canvas is in photo pixels, the work grid 1 / factor of them apart.
        low, high = FACE_TURNED_SLOPES
        turned[k] = float(np.clip((high - slope * factor) / (high - low), 0.0, 1.0))
    gx, gy = np.zeros_like(features), np.zeros_like(features)
    gx[:, :-1] = np.where(inside_small[:, :-1] & inside_small[:, 1:], np.diff(features, axis=1), 0.0)
    gy[:-1] = np.where(inside_small[:-1] & inside_small[1:], np.diff(features, axis=0), 0.0)
    cap = FACE_SLOPE_CAP / factor
    magnitude = np.hypot(gx, gy)
    gain = np.where(magnitude > 1e-12, cap * sigmoid_variant(magnitude / cap, 2.0) / np.maximum(magnitude, 1e-12), 1.0)
    integrated = integrate_poisson_masked(gx * gain, gy * gain, inside_small)
    fade = np.clip(ndimage.distance_transform_edt(inside_small) / max(0.15 * face_small, 1.0), 0.0, 1.0)
    fade = fade * fade * (3 - 2 * fade)
    added_small = np.where(inside_small, integrated * fade, 0.0)
    top = float(added_small.max())
    # A canvas that is all dome and tilt (a plane, a bowl) has no features to add: its
    # rounding noise is not scaled up to the relief's depth.
    if top <= FACE_MIN_FEATURE * face_px or not turned[1:].any():
        return None
    added_small = added_small * turned[face_ids]
    if factor < 1.0:
        added_box = cv2.resize(added_small.astype(np.float32), (box_inside.shape[1], box_inside.shape[0]),
                               interpolation=cv2.INTER_LINEAR).astype(np.float64)
    else:
        added_box = added_small
    added = np.zeros(mask.shape)
    added[y0:y1, x0:x1] = np.where(box_inside, added_box, 0.0) / top
    return added


def _less_quadratic(values: np.ndarray, region: np.ndarray) -> tuple[np.ndarray, float]:
    """``values`` less their least-squares quadratic over ``region`` (``(H, W)`` bool), 0
    outside it, and the slope of their best plane there (height per pixel).

    >>> yy, xx = np.mgrid[:8, :8].astype(float)
    >>> rest, slope = _less_quadratic(2 + 0.3 * xx + 0.4 * yy + 0.1 * (yy - 3.5) ** 2, np.ones((8, 8), bool))
    >>> float(np.abs(rest).max()) < 1e-9, round(slope, 2)
    (True, 0.5)
    """
    rows, cols = np.nonzero(region)
    side = float(max(np.ptp(rows), np.ptp(cols), 1))
    x, y = (cols - cols.mean()) / side, (rows - rows.mean()) / side
    basis = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
    target = values[rows, cols]
    coefficients, *_ = np.linalg.lstsq(basis, target, rcond=None)
    plane, *_ = np.linalg.lstsq(basis[:, :3], target, rcond=None)
    rest = np.zeros(values.shape)
    rest[rows, cols] = target - basis @ coefficients
    return rest, float(np.hypot(plane[1], plane[2]) / side)


def robust_level(height: np.ndarray, mask: np.ndarray, *, percentile: float = 99.0, knee: float = 0.8) -> np.ndarray:
    """Heights in units of a high percentile of the persons' heights, spikes compressed.

    With ``u = height / p`` (``p`` the ``percentile``-th percentile of the heights inside the
    mask), heights up to ``knee`` stay as they are and those above approach 1 along the
    paper's sigmoid S: ``knee + (1 - knee) S((u - knee) / (1 - knee), 2)``, which meets the
    straight part with the same slope. So the maximum is at most 1 whatever one point does,
    and the ``percentile``-th percentile lands at about 0.95 (for ``knee`` 0.8).

    Args:
        height: ``(H, W)`` relief >= 0, 0 outside the mask.
        mask: ``(H, W)`` bool.
        percentile: in (0, 100].
        knee: in (0, 1): where the compression begins, as a share of the percentile.
    Returns:
        ``(H, W)`` float64 in [0, 1]; all zero when the persons have no height.

    >>> h = np.zeros((40, 40)); h[2:38, 2:38] = 1.0; h[5, 5] = 50.0   # a plateau and a spike
    >>> level = robust_level(h, h > 0)
    >>> round(float(level[3, 3]), 3), float(level.max())
    (0.952, 1.0)
    """
    if not 0 < percentile <= 100:
        raise ValueError(f"percentile must be in (0, 100], got {percentile}")
    if not 0 < knee < 1:
        raise ValueError(f"knee must be in (0, 1), got {knee}")
    height = np.asarray(height, np.float64)
    inside = np.asarray(mask, bool) & (height > 0)
    if not inside.any():
        return np.zeros_like(height)
    level = float(np.percentile(height[inside], percentile))
    if level <= 0:
        return np.zeros_like(height)
    u = height / level
    above = u > knee  # the few heights the sigmoid compresses; the rest stay as they are
    u[above] = knee + (1.0 - knee) * sigmoid_variant((u[above] - knee) / (1.0 - knee), 2.0)
    return u


def draft_edges(height_mm: np.ndarray, mask: np.ndarray, *, pixel_mm: float, angle_deg: float,
                round_mm: float = 0.25, under_cone: float = DRAFT_UNDER_CONE) -> np.ndarray:
    """The silhouette's wall made a rounded edge with a draft angle.

    Each height is limited to what a cone rising at ``angle_deg`` from the outline reaches
    there (distance from the outline times ``tan(angle)``), with a smooth minimum over
    ``round_mm`` so the edge is rounded where the cone meets the relief. Inside, away from
    the outline, nothing changes.

    A figure (a connected part of the mask) so narrow for its height that the cone would
    cut more than ``1 - under_cone`` of it is first lowered as a whole, by the factor that
    leaves ``under_cone`` of its pixels below the cone: cut alone, a small figure's top
    would become two planes meeting on its medial axis (a tent), where a carver makes a
    distant figure lower and keeps its shape. Figures large for their height are not
    touched.

    Args:
        height_mm: ``(H, W)`` relief in millimetres, 0 outside the mask.
        mask: ``(H, W)`` bool.
        pixel_mm: the size of a pixel, millimetres.
        angle_deg: the steepest slope at the outline, degrees from the base, in (0, 90).
        round_mm: the rounding's scale, millimetres.
        under_cone: the share of each figure's pixels the lowering keeps below the cone, in
            [0, 1); 0 lowers nothing.
    Returns:
        ``(H, W)`` float64 millimetres, 0 outside the mask, never above ``height_mm``.

    >>> h = np.zeros((1, 12)); h[0, 2:10] = 4.0              # a 4 mm wall, 8 mm wide
    >>> cut = draft_edges(h, h > 0, pixel_mm=1.0, angle_deg=45.0, round_mm=0.01, under_cone=0)
    >>> [round(float(v), 2) for v in cut[0, :6]]                      # a tent
    [0.0, 0.0, 0.5, 1.5, 2.5, 3.5]
    >>> edged = draft_edges(h, h > 0, pixel_mm=1.0, angle_deg=45.0, round_mm=0.01)
    >>> [round(float(v), 2) for v in edged[0, :6]]                    # lowered, its top flat
    [0.0, 0.0, 0.5, 1.25, 1.25, 1.25]
    """
    if not 0 < angle_deg < 90:
        raise ValueError(f"draft angle must be between 0 and 90 degrees, got {angle_deg}")
    height_mm = np.asarray(height_mm, np.float64)
    mask = np.asarray(mask, bool)
    # Distance from the outline, the wall standing half a pixel outside the last pixel.
    distance_mm = (_distance_inside(mask) - 0.5) * pixel_mm
    cone = np.maximum(distance_mm, 0.0) * np.tan(np.radians(angle_deg))
    lowered = _lowered_under(height_mm, mask, cone, under_cone) if under_cone > 0 else height_mm
    k = max(round_mm, 1e-9)
    # Smooth minimum: -k log(exp(-a/k) + exp(-b/k)), computed around the smaller of the two;
    # where the two are more than 12 k apart it is the plain minimum (the difference there is
    # below 2e-6 k), so the relief away from its outline keeps its heights exactly. Only the
    # band where they are closer (near the outline) pays for the logarithm. Where the cone
    # stands 12 k or more above the relief nothing changes at all, and the work is done on
    # the other pixels only: the band along the outline (a fifth of a 12 MP portrait's).
    out = np.where(mask, lowered, np.minimum(lowered, 0.0))
    band = np.flatnonzero(mask & ((cone - lowered) / k < 12.0))
    height, reach = lowered.ravel()[band], cone.ravel()[band]
    soft = np.minimum(height, reach)
    apart = np.abs(height - reach) / k
    near = apart < 12.0
    soft[near] -= k * np.log1p(np.exp(-apart[near]))
    out.ravel()[band] = np.minimum(np.maximum(soft, 0.0), height)
    return out


def _lowered_under(height_mm: np.ndarray, mask: np.ndarray, cone: np.ndarray, share: float) -> np.ndarray:
    """``height_mm`` with each connected figure of ``mask`` (8-connected, where the height
    is above 0) scaled by ``min(1, q)``, ``q`` the ``1 - share`` quantile of
    ``cone / height`` over its pixels: afterwards ``share`` of them stand below the cone.
    Where the cone would cut the figure's part of the relief's highest tenth (its face, the
    top of a head) more than ``1 - DRAFT_TOP_UNDER_CONE`` of it and twice as much as the
    figure as a whole, ``q`` is also at most the quantile that leaves that share of it
    below. ``(H, W)`` float64, a copy."""
    import cv2

    if not 0 <= share < 1:
        raise ValueError(f"the share under the cone must be in [0, 1), got {share}")
    out = np.array(height_mm, np.float64)
    standing = np.asarray(mask, bool) & (out > 0)
    if not standing.any():
        return out
    count, labels, stats, _ = cv2.connectedComponentsWithStats(standing.astype(np.uint8), connectivity=8)
    # Only a figure the cone cuts over more than 1 - share of its pixels, or its top more
    # than the rest, has a quantile below 1: counting the cut pixels (a rim on a portrait)
    # spares the others the division and the quantiles (the labelling, the top's percentile
    # and these counts: 0.3-0.7 s on a 12 MP portrait, beside a build and a training).
    under = cone < out
    top = standing & (out >= np.percentile(out[standing], 90))
    area = np.maximum(stats[:, cv2.CC_STAT_AREA], 1)
    cut = np.bincount(labels[standing & under], minlength=count) / area
    tops = np.bincount(labels[top], minlength=count)
    top_cut = np.bincount(labels[top & under], minlength=count) / np.maximum(tops, 1)
    head_cut = (top_cut > 1.0 - DRAFT_TOP_UNDER_CONE) & (top_cut > 2.0 * cut)
    for index in np.flatnonzero((cut[1:] > 1.0 - share) | head_cut[1:]) + 1:
        x, y, w, h = stats[index, :4]
        box = np.s_[y:y + h, x:x + w]
        inside = labels[box] == index
        ratio = cone[box][inside] / out[box][inside]
        factor = float(np.quantile(ratio, 1.0 - share))
        if head_cut[index]:
            factor = min(factor, float(np.quantile(ratio[top[box][inside]], 1.0 - DRAFT_TOP_UNDER_CONE)))
        if factor < 1.0:
            out[box][inside] *= factor
    return out


def _distance_inside(region: np.ndarray) -> np.ndarray:
    """The exact Euclidean distance of each pixel of ``region`` to the nearest pixel outside
    it (0 outside), ``(H, W)`` float64: OpenCV's precise transform, the same as
    scipy.ndimage.distance_transform_edt to 1e-6 pixels and ten times faster (0.18 s
    against 1.8 s at 12 MP)."""
    import cv2

    return cv2.distanceTransform(np.asarray(region, np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64)

"""From a height or depth map to a bas-relief height field (Weyrich et al. 2007, with Phi1).

The classical path the paper builds on: take the gradient of the scene's height, compress
its magnitude with :func:`relief.core.gradients.phi1` (no silhouette threshold: a step of
any height becomes a step below one pixel unit), integrate the compressed field again, hold
the background at zero, and scale to the depth the user asked for.
"""

from __future__ import annotations

import numpy as np

from relief.core.gradients import gradient, phi1
from relief.core.poisson import integrate_poisson, integrate_poisson_masked


def depth_to_height(depth: np.ndarray, pixel_size: float) -> np.ndarray:
    """Turn a depth map (larger is farther) into a height in pixel units (larger is nearer).

    Args:
        depth: ``(H, W)`` depth in any length unit; non-finite values are background.
        pixel_size: the length one pixel spans, in the depth's unit (> 0).
    Returns:
        ``(H, W)`` float64 height ``(max_depth - depth) / pixel_size``; non-finite input
        pixels get height 0 (the far plane), so they carry no gradient of their own.

    >>> depth_to_height(np.array([[2.0, 1.0]]), 0.5).tolist()  # 1 unit nearer = 2 pixels higher
    [[0.0, 2.0]]
    """
    if not pixel_size > 0:
        raise ValueError(f"pixel_size must be positive, got {pixel_size}")
    depth = np.asarray(depth, dtype=np.float64)
    finite = np.isfinite(depth)
    if not finite.any():
        raise ValueError("depth map has no finite value")
    far = depth[finite].max()
    return np.where(finite, (far - depth) / pixel_size, 0.0)


def relief_from_height(height: np.ndarray, *, alpha: float, mask: np.ndarray | None = None) -> np.ndarray:
    """Bas-relief of a height field by gradient compression and Poisson integration.

    Args:
        height: ``(H, W)`` scene height in pixel units (a slope of 1 is 45 degrees).
        alpha: the compression strength of :func:`phi1` (> 0); small slopes are scaled by
            ``alpha / 2``, every slope ends below 1.
        mask: optional ``(H, W)`` bool, True on the subject. Outside it the relief is
            exactly 0 and gradients between two background pixels are ignored.
    Returns:
        ``(H, W)`` float64 relief in pixel units. With a mask the background is 0; without
        one the lowest point is 0.
    """
    height = np.asarray(height, dtype=np.float64)
    if height.ndim != 2:
        raise ValueError(f"height must be a 2-D array, got shape {height.shape}")
    gx, gy = phi1(*gradient(height), alpha)
    if mask is None:
        relief = integrate_poisson(gx, gy)
        return relief - relief.min()
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != height.shape:
        raise ValueError(f"mask shape {mask.shape} differs from height shape {height.shape}")
    if not mask.any():
        raise ValueError("mask is empty: no pixel is marked as subject")
    return integrate_poisson_masked(gx, gy, mask)


def scale_relief(relief: np.ndarray, depth: float) -> np.ndarray:
    """Scale a relief so that it spans ``depth`` from its lowest point (or 0) to its top.

    The background level 0 stays 0; a relief dipping below it keeps the dip, and the span
    from the dip to the top is ``depth``.

    Args:
        relief: ``(H, W)`` relief in any unit.
        depth: the wanted span, in the output unit (for example millimetres), > 0.
    Returns:
        ``(H, W)`` float64 relief in the output unit.

    >>> scale_relief(np.array([0.0, 1.0, 2.0]), 5.0).tolist()
    [0.0, 2.5, 5.0]
    """
    if not depth > 0:
        raise ValueError(f"relief depth must be positive, got {depth}")
    relief = np.asarray(relief, dtype=np.float64)
    span = relief.max() - min(relief.min(), 0.0)
    if span <= 0:
        return np.zeros_like(relief)
    return relief * (depth / span)


def stand_on_background(height: np.ndarray, mask: np.ndarray, *, rtol: float = 1e-4) -> np.ndarray:
    """The relief on a flat background: ``height``'s gradients, integrated with the background at 0.

    A predicted height has a free offset and an arbitrary background. The relief kept is the
    least-squares fit of its gradients on every edge that touches the subject (its inside
    and the steps across its outline, as the network was trained to predict them) with the
    background held at zero: exactly how the training target is built from the true
    gradients. Parts of the subject lower than its outline (a person behind another, a
    tilted prediction) keep their shape; only what would still sink below the background is
    cut at 0. (Leveling the prediction at its outline's median and cutting below, as before,
    flattened such parts into holes: legs and heads vanished from the reliefs.)

    Args:
        height: ``(H, W)`` heights in pixel units (any offset; outside the mask only the
            ring next to the outline matters).
        mask: ``(H, W)`` bool, True on the subject.
        rtol: the integration's relative residual (at least ``FLOAT32_MIN_RTOL``, 1e-5: it is
            solved in float32).
    Returns:
        ``(H, W)`` float64, 0 outside the mask and >= 0 inside; all zero for an empty mask.
    """
    height = np.asarray(height, dtype=np.float64)
    return stand_gradients_on_background(*gradient(height), mask, rtol=rtol)


def stand_gradients_on_background(gx: np.ndarray, gy: np.ndarray, mask: np.ndarray, *,
                                  rtol: float = 1e-4) -> np.ndarray:
    """:func:`stand_on_background` of a gradient field ``(gx, gy)`` (``(H, W)`` each, pixel
    units, the layout of :func:`relief.core.gradients.gradient`) instead of a height's."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return np.zeros(mask.shape)
    # In float32: 0.4x the time of float64 on the example portrait's structure, as close to
    # the exact solve (docs/benchmarks.md, the masked Poisson solve in float32).
    relief = integrate_poisson_masked(gx, gy, mask, rtol=rtol, dtype=np.float32)
    return np.where(mask, np.maximum(relief, 0.0), 0.0)

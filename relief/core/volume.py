"""The body canvas's volumes in a relief: the broad shapes from the fitted body, the details
from the network (plain functions on arrays).

The structure network sees the body canvas (:mod:`relief.canvas`) but, trained on renders,
follows it only weakly on real photos: torsos and arms come out flat, with the clothing's
print embossed on them, and a nearer arm does not stand above the body behind it. The body
fitted by detectors trained on real photos knows both. :func:`with_body_volume` swaps the
low frequencies of the relief's gradient field for the canvas's, where the canvas covers the
person: the canvas's gradients compressed as the training targets are (``Phi1``), both
fields smoothed by a Gaussian over the mask's inner edges only, the difference of the two
smooth fields added to the network's. What the network puts above that scale (a nose, folds,
hair) stays its own, and so do the silhouette's steps and everything the canvas does not
cover (hair, loose clothes, held objects).
"""

from __future__ import annotations

import numpy as np

from relief.core.gradients import gradient, phi1


def inner_edges(region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The forward-difference edges with both ends in ``region`` (``(H, W)`` bool), as
    ``(ex, ey)`` bool of its shape (the layout of :func:`relief.core.gradients.edge_domain`)."""
    region = np.asarray(region, bool)
    ex, ey = np.zeros(region.shape, bool), np.zeros(region.shape, bool)
    ex[:, :-1] = region[:, :-1] & region[:, 1:]
    ey[:-1, :] = region[:-1, :] & region[1:, :]
    return ex, ey


def smooth_on(values: np.ndarray, domain: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """A Gaussian average of ``values`` over ``domain`` only (normalised: what lies outside
    neither pulls it down nor leaks in), and the share of each pixel's Gaussian neighbourhood
    inside ``domain``; both ``(H, W)`` float64."""
    from scipy.ndimage import gaussian_filter

    inside = np.asarray(domain, np.float64)
    share = gaussian_filter(inside, sigma, mode="constant")
    total = gaussian_filter(np.where(domain, values, 0.0), sigma, mode="constant")
    return total / np.maximum(share, 1e-9), share


def with_body_volume(height: np.ndarray, body_depth: np.ndarray, body_covered: np.ndarray, mask: np.ndarray, *,
                     weight: float, sigma_px: float, alpha: float, keep: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The gradient field of ``height`` with its low frequencies taken from the body canvas.

    On each inner edge of the mask: ``g + w (G * Phi1(grad canvas) - G * g)``, with ``G *``
    the Gaussian of ``sigma_px`` over the edges where each field is defined (the canvas's:
    both ends covered), and ``w`` the ``weight`` times the share of the edge's neighbourhood
    the canvas covers. Elsewhere (the silhouette's steps, the background) ``g`` is kept.

    Args:
        height: ``(H, W)`` the network's height, pixel units.
        body_depth: ``(H, W)`` the canvas's nearness in the same pixels (larger is nearer).
        body_covered: ``(H, W)`` bool, where the canvas has a body.
        mask: ``(H, W)`` bool, the persons.
        weight: 0 keeps ``height``'s field, 1 takes the canvas's low frequencies wholly.
        sigma_px: the Gaussian's standard deviation, pixels: shapes broader than about this
            come from the canvas.
        alpha: ``Phi1``'s compression (the model's training ``alpha``), so the canvas's slopes
            are in the units the network predicts.
        keep: ``(H, W)`` bool, where the network's field stays whole (the faces, whose
            canvas of their own is finer than the body's head), faded over ``sigma_px``.
    Returns:
        ``(gx, gy)``, ``(H, W)`` float64 each, for :func:`relief.core.poisson.integrate_poisson_masked`.

    A flat network height on a dome-shaped canvas takes the dome's broad slope:

    >>> yy, xx = np.mgrid[:60, :60]
    >>> mask = (yy - 30) ** 2 + (xx - 30) ** 2 < 28 ** 2
    >>> dome = np.where(mask, np.sqrt(np.clip(28.0 ** 2 - (yy - 30) ** 2 - (xx - 30) ** 2, 0, None)), 0.0)
    >>> gx, gy = with_body_volume(np.zeros((60, 60)), dome, mask, mask, weight=1.0, sigma_px=3.0, alpha=4.0)
    >>> bool(gx[30, 10] > 0.3 and gx[30, 48] < -0.3), float(abs(gx[30, 30])) < 0.05
    (True, True)
    """
    height = np.asarray(height, np.float64)
    gx, gy = gradient(height)
    if weight <= 0 or not np.asarray(body_covered).any():
        return gx, gy
    mask = np.asarray(mask, bool)
    covered = np.asarray(body_covered, bool) & mask
    cx, cy = phi1(*gradient(np.asarray(body_depth, np.float64)), alpha)
    if keep is not None and np.asarray(keep).any():
        from scipy.ndimage import gaussian_filter

        kept = np.clip(gaussian_filter(np.asarray(keep, np.float64), sigma_px) * 2.0, 0.0, 1.0)
    else:
        kept = 0.0
    out = []
    for g, c, inner, on_body in zip((gx, gy), (cx, cy), inner_edges(mask), inner_edges(covered)):
        own, inner_share = smooth_on(g, inner, sigma_px)
        body, share = smooth_on(c, on_body, sigma_px)
        w = weight * np.clip(share / np.maximum(inner_share, 1e-9), 0.0, 1.0) * (1.0 - kept)
        out.append(np.where(inner, g + w * (body - own), g))
    return out[0], out[1]

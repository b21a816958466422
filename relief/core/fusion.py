"""Fusing the two scales: SNet's structure at low resolution with DNet's detail at full resolution.

The paper leaves the fusion open. DNet's output is, by its loss, the Laplacian of a detail
layer (``div Phi2(grad h)``), so we integrate it with the DCT Poisson solver (inside the
mask, with its mean there removed so that no bowl appears), keep only the frequencies that
the structure's coarser grid cannot hold (a high-pass at the scale factor between the two
resolutions), and add it to the upsampled structure:

    h = upsample(h_s) + weight * highpass(Poisson(mask * h_d))

Why: integrating globally cannot create seams or offsets between regions; the high-pass
leaves SNet's shape (its low frequencies) untouched, so DNet only adds the grain it was
trained for, and a small bias in DNet's output cannot tilt or bend the relief; the solve
costs tens of milliseconds at 2048x2048. Adding a detail *height* would need DNet to
predict absolute heights, which its loss does not define.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from relief.core.poisson import solve_neumann_poisson
from relief.core.resample import resize_image


def upsample_height(height: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resample a ``(h, w)`` height in pixel units to ``shape`` (bicubic), rescaling its units.

    Heights are in pixels of their own image, so a factor r in size multiplies them by r.

    >>> upsample_height(np.zeros((2, 3)), (4, 6)).shape
    (4, 6)
    """
    rows, cols = shape
    factor = cols / height.shape[1]
    return resize_image(height, (cols, rows), method="bicubic").astype(np.float64) * factor


def enlarge_relief(relief: np.ndarray, mask: np.ndarray, full_mask: np.ndarray) -> np.ndarray:
    """A relief worked out at a smaller size at the photo's size, its units unchanged.

    ``relief`` ``(h, w)``, 0 outside its ``mask``; ``full_mask`` ``(H, W)`` bool, the persons
    at the photo's size. The heights are first spread two pixels past the outline (a grey
    dilation), so that the bicubic enlarging does not pull the full-size outline's pixels
    towards the background's 0 (a groove along it), then cut by the full-size mask.
    Returns ``(H, W)`` float64 >= 0, 0 outside ``full_mask``.

    >>> small = np.zeros((4, 4)); small[1:3, 1:3] = 2.0
    >>> big = enlarge_relief(small, small > 0, np.pad(np.ones((4, 4), bool), 2))
    >>> big.shape, float(big[2:6, 2:6].min()), float(big[0, 0])
    ((8, 8), 2.0, 0.0)
    """
    import cv2

    from relief.core.resample import resize_image

    rows, cols = full_mask.shape
    grown = cv2.dilate(np.asarray(relief, np.float32), np.ones((3, 3), np.uint8), iterations=2)
    spread = np.where(mask, relief, grown)
    # Clipped and cut in float32, then widened once: the same values as on float64 copies,
    # in less time at 12 MP (benchmarks/enlarge_relief.py).
    enlarged = np.maximum(resize_image(spread, (cols, rows), method="bicubic"), 0.0)
    enlarged[~np.asarray(full_mask, bool)] = 0.0
    return enlarged.astype(np.float64)


def fuse_scales(structure: np.ndarray, detail: np.ndarray, *, mask: np.ndarray | None = None,
                detail_weight: float = 1.0) -> np.ndarray:
    """The fused relief at the detail's resolution.

    Args:
        structure: ``(h, w)`` SNet height in its own pixel units (any resolution).
        detail: ``(H, W)`` DNet output, the detail layer's Laplacian in pixel units.
        mask: optional ``(H, W)`` bool; detail is added only inside it.
        detail_weight: how much detail to add (1 = as predicted).
    Returns:
        ``(H, W)`` float64 height in full-resolution pixel units.
    """
    detail = np.asarray(detail, dtype=np.float64)
    base = upsample_height(structure, detail.shape)
    layer = detail_layer(detail, mask)
    if layer is None:
        return base
    return base + detail_weight * highpass(layer, detail.shape[1] / structure.shape[1])


def detail_layer(detail: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray | None:
    """DNet's ``(H, W)`` output integrated into a detail height (its mean inside ``mask``
    removed first, so that no bowl appears), pixel units; None when the mask is empty."""
    detail = np.asarray(detail, dtype=np.float64)
    inside = np.ones(detail.shape, bool) if mask is None else np.asarray(mask, bool)
    if not inside.any():
        return None
    return solve_neumann_poisson(np.where(inside, detail - detail[inside].mean(), 0.0))


def highpass(layer: np.ndarray, factor: float) -> np.ndarray:
    """What of a ``(H, W)`` detail height a structure ``factor`` times coarser cannot hold:
    the height less its Gaussian blur of ``factor`` pixels (nothing is removed at 1 or less)."""
    return layer - gaussian_filter(layer, sigma=factor, mode="nearest") if factor > 1 else layer

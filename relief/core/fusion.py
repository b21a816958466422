"""Fusing the two scales: SNet's structure at low resolution with DNet's detail at full resolution.

The paper leaves the fusion open. We fuse in the Laplacian domain, where DNet already works
(its target is ``div Phi2(grad h)``, the Laplacian of a detail layer):

    lap(h) = lap(upsample(h_s)) + weight * mask * h_d,    h = Neumann Poisson solve

and integrate with the DCT solver. Why: adding detail as a Laplacian cannot create seams or
offsets between regions (the integration is global and exact in the least-squares sense),
the structure's low frequencies are kept exactly where there is no detail, and the solve
costs tens of milliseconds at 2048x2048. Adding a detail *height* instead would need DNet
to predict absolute heights, which its loss does not define.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from relief.core.gradients import divergence, gradient
from relief.core.poisson import solve_neumann_poisson


def upsample_height(height: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resample a ``(h, w)`` height in pixel units to ``shape`` (bicubic), rescaling its units.

    Heights are in pixels of their own image, so a factor r in size multiplies them by r.
    """
    rows, cols = shape
    factor = cols / height.shape[1]
    resized = Image.fromarray(np.asarray(height, np.float32), mode="F").resize((cols, rows), Image.Resampling.BICUBIC)
    return np.asarray(resized, dtype=np.float64) * factor


def fuse_scales(structure: np.ndarray, detail: np.ndarray, *, mask: np.ndarray | None = None,
                detail_weight: float = 1.0) -> np.ndarray:
    """The fused relief at the detail's resolution.

    Args:
        structure: ``(h, w)`` SNet height in its own pixel units (any resolution).
        detail: ``(H, W)`` DNet output, the detail layer's Laplacian in pixel units.
        mask: optional ``(H, W)`` bool; detail is added only inside it.
        detail_weight: how much detail to add (1 = as predicted).
    Returns:
        ``(H, W)`` float64 height in full-resolution pixel units, with the structure's mean.
    """
    detail = np.asarray(detail, dtype=np.float64)
    base = upsample_height(structure, detail.shape)
    laplacian = divergence(*gradient(base))
    added = detail if mask is None else np.where(mask, detail, 0.0)
    fused = solve_neumann_poisson(laplacian + detail_weight * added)
    return fused + base.mean()

"""Colour conversions shared by the renderer's tone mapping, the baselines and the previews."""

from __future__ import annotations

import numpy as np

# Rec. 709 / sRGB primaries: the weights of R, G and B in luminance.
REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def luminance(rgb: np.ndarray) -> np.ndarray:
    """``(..., 3)`` RGB -> ``(...)`` Rec. 709 luminance, in the input's encoding (linear or sRGB).

    >>> luminance(np.array([[[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]])).round(6).tolist()
    [[1.0, 0.0]]
    """
    rgb = np.asarray(rgb)
    if rgb.shape[-1] != 3:
        raise ValueError(f"expected (..., 3) RGB, got shape {rgb.shape}")
    return rgb @ REC709_LUMINANCE

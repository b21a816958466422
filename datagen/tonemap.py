"""Linear renders to 8-bit photos: Reinhard et al. (2002) photographic tone reproduction.

A camera exposes for the scene's mean brightness; so do we: the log-average luminance is
mapped to ``key``, highlights roll off with the "burn-out" white point, and the result is
sRGB encoded. Pure numpy and deterministic.
"""

from __future__ import annotations

import numpy as np

from relief.core.colour import luminance as rec709_luminance

WHITE = 3.0  # scaled luminance that maps to white


def tonemap_photo(linear: np.ndarray, *, key: float = 0.18) -> np.ndarray:
    """``(H, W, 3)`` linear scene-referred RGB -> ``(H, W, 3)`` uint8 sRGB.

    Args:
        linear: non-negative linear RGB (Rec. 709 primaries, as Cycles renders).
        key: the grey level the log-average luminance is exposed to (0.18 is middle grey).
    """
    rgb = np.clip(np.nan_to_num(linear.astype(np.float64), nan=0.0, posinf=0.0), 0.0, None)
    luminance = rec709_luminance(rgb)
    log_average = float(np.exp(np.mean(np.log(1e-4 + luminance))))
    scaled = luminance * (key / log_average)
    mapped = scaled * (1.0 + scaled / WHITE**2) / (1.0 + scaled)
    ratio = np.where(luminance > 0, mapped / np.maximum(luminance, 1e-12), 0.0)
    return srgb_uint8(rgb * ratio[..., None])


def srgb_uint8(linear: np.ndarray) -> np.ndarray:
    """Linear display values (clipped to [0, 1]) -> 8-bit sRGB, the standard transfer curve."""
    display = np.clip(linear, 0.0, 1.0)
    encoded = np.where(display <= 0.0031308, 12.92 * display, 1.055 * display ** (1 / 2.4) - 0.055)
    return np.rint(encoded * 255.0).astype(np.uint8)
